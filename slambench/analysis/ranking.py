"""The benchmark ranking of a (map, problem) cell: success first, then the ERT to the success target, with
pairwise tests over all pairs of the cell.

rank: by success rate (highest first), then by ERT to the success target (lowest first, inf last), then by
label; algorithms without an ok run are listed last, unranked. The success rate carries a Wilson 95% interval.
Shown, not ranked by: ert_s, the ERT in CPU seconds, success_median_s, the median CPU seconds of the search
at which the runs that hit the success target hit it, and the median CPU seconds of the search and of the
setup (a method's per-map precomputation, which a robot pays once).
Pairwise, for every pair of ranked algorithms of the cell: Fisher's exact test of the success counts, and the
log-rank test of the hitting times of the success target (right-censored at the run's end where a run never
hit it), each Holm-corrected over all pairs of the cell.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd

from slambench.analysis.load import CELL, GROUP, OUTCOMES
from slambench.analysis.stats import fisher_p, holm, logrank_p, wilson_interval
from slambench.analysis.targets import SECONDS_COLUMNS

OUTCOME_COLUMNS = {outcome: "outcome_" + outcome.replace("-", "_") for outcome in OUTCOMES}


def ranking_table(runs: pd.DataFrame, success_ert: pd.DataFrame) -> pd.DataFrame:
    """One row per (map, problem, algorithm) of `runs` (all stored runs, optional columns filled), sorted by cell
    and rank. `success_ert`: the targets.ert_table rows of the success target."""
    rows = []
    for key, group in runs.groupby(GROUP, sort=True):
        done = group[group["status"] == "ok"]
        successful = done[done["success"].astype(bool)]
        successes, trials = len(successful), len(done)
        low, high = wilson_interval(successes, trials)
        known = done["outcome"].dropna()
        row = dict(zip(GROUP, key, strict=True)) | {
            "runs_ok": trials,
            "runs_failed": len(group) - trials,
            "successes": successes,
            "success_rate": successes / trials if trials else np.nan,
            "success_low": low,
            "success_high": high,
            "outcome_known": len(known),
            **{column: int((known == outcome).sum()) for outcome, column in OUTCOME_COLUMNS.items()},
            "success_translation_median_m": successful["translation_error_m"].median(),
            "success_rotation_median_deg": np.degrees(successful["rotation_error_rad"].astype(float)).median(),
            "evaluations_median": done["evaluations"].astype(float).median(),
            "elapsed_median_s": done["elapsed_s"].astype(float).median(),
            # NaN for runs stored without CPU times
            "cpu_median_s": done.get("cpu_s", pd.Series(dtype=float)).astype(float).median(),
            "setup_median_s": done.get("setup_s", pd.Series(dtype=float)).astype(float).median(),
        }
        rows.append(row)
    table = pd.DataFrame(rows)
    # reindex: the seconds columns are NaN where `success_ert` has none
    ert = success_ert.set_index(GROUP).reindex(columns=["ert", "ert_low", "ert_high", *SECONDS_COLUMNS])
    table = table.join(ert.rename(columns={"hit_median_s": "success_median_s"}), on=GROUP)
    table["ert"] = table["ert"].where(table["runs_ok"] > 0)
    table["ert_s"] = table["ert_s"].where(table["runs_ok"] > 0)
    cells = [_rank(cell) for _, cell in table.groupby(CELL, sort=True)]
    return pd.concat(cells, ignore_index=True)


def _rank(cell: pd.DataFrame) -> pd.DataFrame:
    ranked = cell["runs_ok"] > 0
    order = cell.assign(
        _rate=-cell["success_rate"].fillna(-1.0), _ert=cell["ert"].fillna(np.inf), _unranked=~ranked
    ).sort_values(["_unranked", "_rate", "_ert", "algorithm"], kind="stable")
    cell = cell.loc[order.index]
    rank = pd.Series(np.arange(1, len(cell) + 1), index=cell.index)
    return cell.assign(rank=rank.where(cell["runs_ok"] > 0).astype("Int64"))


def pairwise_tests(ranking: pd.DataFrame, success_hits: pd.DataFrame) -> pd.DataFrame:
    """Every pair (a, b) of ranked algorithms within each cell, a ranked above b: successes, Fisher's exact
    p-value and its Holm adjustment over the cell's pairs, log-rank p-value of the success target's hitting
    times and its Holm adjustment (a family of its own)."""
    rows = []
    for (map_name, problem), cell in ranking.groupby(CELL, sort=False):
        cell = cell[cell["rank"].notna()].sort_values("rank")
        hits = success_hits[(success_hits["map"] == map_name) & (success_hits["problem"] == problem)]
        by_algorithm = {algorithm: group for algorithm, group in hits.groupby("algorithm")}
        empty = hits.iloc[:0]
        pairs = []
        for (_, a), (_, b) in combinations(cell.iterrows(), 2):
            ha, hb = by_algorithm.get(a["algorithm"], empty), by_algorithm.get(b["algorithm"], empty)
            pairs.append(
                {
                    "map": map_name, "problem": problem, "algorithm_a": a["algorithm"], "algorithm_b": b["algorithm"],
                    "success_a": f"{a['successes']}/{a['runs_ok']}", "success_b": f"{b['successes']}/{b['runs_ok']}",
                    "p_success": fisher_p(a["successes"], a["runs_ok"], b["successes"], b["runs_ok"]),
                    "p_hitting": logrank_p(
                        ha["spent"].to_numpy(), ha["hit"].to_numpy(), hb["spent"].to_numpy(), hb["hit"].to_numpy()
                    ),
                }
            )  # fmt: skip
        if pairs:
            frame = pd.DataFrame(pairs)
            frame["p_success_holm"] = holm(frame["p_success"].to_numpy())
            frame["p_hitting_holm"] = holm(frame["p_hitting"].to_numpy())
            rows.append(frame)
    columns = [
        "map", "problem", "algorithm_a", "algorithm_b", "success_a", "success_b", "p_success", "p_success_holm",
        "p_hitting", "p_hitting_holm",
    ]  # fmt: skip
    return pd.concat(rows, ignore_index=True)[columns] if rows else pd.DataFrame(columns=columns)


def instance_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (map, problem, instance, algorithm): degeneracy (the instance's, where known), successes, ok runs."""
    ok = runs[runs["status"] == "ok"]
    table = ok.groupby([*CELL, "instance", "algorithm"], sort=True).agg(
        degeneracy=("degeneracy", "first"),
        successes=("success", lambda s: int(s.astype(bool).sum())),
        runs_ok=("success", "size"),
    )
    return table.reset_index()
