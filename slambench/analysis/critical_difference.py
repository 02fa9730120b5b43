"""Methods compared over instances (Demšar 2006, "Statistical comparisons of classifiers over multiple data sets"):
per (map, problem) cell, the Friedman test of the methods' ranks on each instance, their average ranks, the
Nemenyi critical difference, and Holm's step-down post-hoc test of every pair.

An instance plays the part of Demšar's data set. A method's score on an instance is its success rate over all
its runs there (a failed run counts as unsuccessful), then, to tell apart methods with the same rate, the median
exact final E of its ok runs (lower first): success first, like the ranking, and the objective after it. Methods
equal on both share the average of their ranks. Only instances on which every method of the cell ran enter the
test (the test needs a complete block design).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from slambench.analysis.load import CELL, run_succeeded
from slambench.analysis.stats import holm

ALPHA = 0.05


@dataclass(frozen=True)
class CriticalDifference:
    """The comparison of one (map, problem) cell's methods over its instances."""

    map: str
    problem: str
    algorithms: tuple[str, ...]  # by average rank, best (lowest) first
    average_ranks: tuple[float, ...]
    instances: int
    friedman_statistic: float  # chi-square, tie-corrected (scipy)
    friedman_p: float
    critical_difference: float  # Nemenyi, at ALPHA
    pairs: pd.DataFrame  # algorithm_a, algorithm_b, rank_difference, z, p, p_holm, nemenyi_significant

    def groups(self) -> list[tuple[int, int]]:
        """Maximal runs [i, j] of methods (indices into `algorithms`) whose average ranks differ by less than the
        critical difference: the bars of Demšar's diagram, joining methods the Nemenyi test cannot tell apart."""
        ranks, runs = self.average_ranks, []
        for i in range(len(ranks)):
            j = i
            while j + 1 < len(ranks) and ranks[j + 1] - ranks[i] < self.critical_difference:
                j += 1
            if j > i and not (runs and runs[-1][1] >= j):
                runs.append((i, j))
        return runs


def nemenyi_q(k: int, alpha: float = ALPHA) -> float:
    """Demšar's q_alpha: the studentized range quantile over sqrt(2) (1.960 for k = 2, 2.343 for k = 3 at 0.05)."""
    return float(stats.studentized_range.ppf(1.0 - alpha, k, np.inf) / math.sqrt(2.0))


def instance_scores(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (map, problem, instance, algorithm): success rate over all runs, median exact final E of the ok runs."""
    frame = runs.assign(
        _success=run_succeeded(runs),
        _error=runs["exact_best_error"].where(runs["status"] == "ok") if "exact_best_error" in runs else np.nan,
    )
    grouped = frame.groupby([*CELL, "instance", "algorithm"], sort=True)
    return grouped.agg(success_rate=("_success", "mean"), median_error=("_error", "median")).reset_index()


def critical_differences(runs: pd.DataFrame, alpha: float = ALPHA) -> list[CriticalDifference]:
    """One CriticalDifference per cell with at least 3 methods and 2 instances that every method ran."""
    scores = instance_scores(runs)
    results = []
    for (map_name, problem), cell in scores.groupby(CELL, sort=True):
        result = _cell(str(map_name), str(problem), cell, alpha)
        if result is not None:
            results.append(result)
    return results


def _cell(map_name: str, problem: str, cell: pd.DataFrame, alpha: float) -> CriticalDifference | None:
    rate = cell.pivot(index="instance", columns="algorithm", values="success_rate").dropna()
    error = cell.pivot(index="instance", columns="algorithm", values="median_error").reindex_like(rate)
    n, k = rate.shape
    if k < 3 or n < 2:
        return None
    # Per instance, a dense rank of the (rate descending, error ascending) pairs: equal pairs tie, and scipy's
    # rankdata then gives tied methods the average of their ranks.
    dense = np.empty((n, k))
    for row in range(n):
        keys = list(zip(-rate.iloc[row].to_numpy(), error.iloc[row].fillna(np.inf).to_numpy(), strict=True))
        order = {key: position for position, key in enumerate(sorted(set(keys)))}
        dense[row] = [order[key] for key in keys]
    ranks = np.vstack([stats.rankdata(row, method="average") for row in dense])
    average = ranks.mean(axis=0)
    if np.all(dense == dense[:, :1]):
        statistic, p_value = 0.0, 1.0  # every method ties on every instance: nothing to tell apart
    else:
        statistic, p_value = stats.friedmanchisquare(*dense.T)
    q = nemenyi_q(k, alpha)
    scale = math.sqrt(k * (k + 1) / (6.0 * n))
    order = np.argsort(average, kind="stable")
    algorithms = tuple(str(rate.columns[i]) for i in order)
    sorted_ranks = tuple(float(average[i]) for i in order)
    pairs = []
    for i in range(k):
        for j in range(i + 1, k):
            difference = sorted_ranks[j] - sorted_ranks[i]
            z = difference / scale
            pairs.append(
                {
                    "algorithm_a": algorithms[i], "algorithm_b": algorithms[j], "rank_difference": difference,
                    "z": z, "p": float(2.0 * stats.norm.sf(abs(z))), "nemenyi_significant": difference >= q * scale,
                }
            )  # fmt: skip
    frame = pd.DataFrame(pairs)
    frame.insert(5, "p_holm", holm(frame["p"].to_numpy()))
    return CriticalDifference(
        map=map_name, problem=problem, algorithms=algorithms, average_ranks=sorted_ranks, instances=n,
        friedman_statistic=float(statistic), friedman_p=float(p_value), critical_difference=q * scale, pairs=frame,
    )  # fmt: skip
