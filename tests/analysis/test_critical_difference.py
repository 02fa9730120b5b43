"""Demšar's comparison over instances, against hand-computed values and his table of q_alpha."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from slambench.analysis.critical_difference import critical_differences, nemenyi_q

# Demšar 2006, Table 5(a): two-tailed Nemenyi q_0.05 for k = 2 .. 10.
DEMSAR_Q05 = (1.960, 2.343, 2.569, 2.728, 2.850, 2.949, 3.031, 3.102, 3.164)


def runs(rates: dict[str, list[float]], errors: dict[str, list[float]] | None = None, seeds: int = 4) -> pd.DataFrame:
    """Runs of one cell: per algorithm and instance, round(rate * seeds) successes out of `seeds` ok runs."""
    rows = []
    for algorithm, per_instance in rates.items():
        for instance, rate in enumerate(per_instance):
            for seed in range(seeds):
                error = errors[algorithm][instance] if errors else 1.0
                rows.append(
                    {"map": "m", "problem": "global", "instance": f"i{instance}", "algorithm": algorithm, "seed": seed,
                     "status": "ok", "success": seed < round(rate * seeds), "exact_best_error": error}
                )  # fmt: skip
    return pd.DataFrame(rows)


@pytest.mark.parametrize("k", range(2, 11))
def test_nemenyi_q_is_demsars_table(k):
    assert nemenyi_q(k) == pytest.approx(DEMSAR_Q05[k - 2], abs=1e-3)  # his table rounds down in the third decimal


def test_three_methods_in_a_fixed_order_on_four_instances():
    result = critical_differences(runs({"a": [1, 1, 1, 1], "b": [0.5] * 4, "c": [0, 0, 0, 0]}))[0]
    assert result.algorithms == ("a", "b", "c") and result.average_ranks == (1.0, 2.0, 3.0)
    # chi2_F = 12 N / (k (k + 1)) (sum R_j^2 - k (k + 1)^2 / 4) = 4 (14 - 12) = 8, with k - 1 = 2 degrees.
    assert result.friedman_statistic == pytest.approx(8.0)
    assert result.friedman_p == pytest.approx(math.exp(-4.0))
    assert result.critical_difference == pytest.approx(2.343 * math.sqrt(3 * 4 / 24), abs=1e-3)
    assert result.groups() == [(0, 1), (1, 2)]  # a-b and b-c differ by 1 < CD = 1.657; a-c by 2 does not
    pairs = result.pairs.set_index(["algorithm_a", "algorithm_b"])
    z_ac = 2.0 / math.sqrt(0.5)
    assert pairs.loc[("a", "c"), "p"] == pytest.approx(2 * stats.norm.sf(z_ac))
    assert pairs.loc[("a", "c"), "p_holm"] == pytest.approx(3 * 2 * stats.norm.sf(z_ac))
    p_near = 2 * stats.norm.sf(1.0 / math.sqrt(0.5))
    assert pairs.loc[("a", "b"), "p_holm"] == pytest.approx(2 * p_near)
    assert pairs.loc[("b", "c"), "p_holm"] == pytest.approx(2 * p_near)
    assert list(pairs["nemenyi_significant"]) == [False, True, False]


def test_equal_success_is_told_apart_by_the_final_error_and_full_ties_share_their_rank():
    rates = {"a": [0, 0, 0], "b": [0, 0, 0], "c": [0, 0, 0]}
    errors = {"a": [1.0, 1.0, 1.0], "b": [2.0, 2.0, 2.0], "c": [2.0, 2.0, 2.0]}
    result = critical_differences(runs(rates, errors))[0]
    assert dict(zip(result.algorithms, result.average_ranks, strict=True)) == {"a": 1.0, "b": 2.5, "c": 2.5}
    tied = critical_differences(runs(rates))[0]
    assert tied.average_ranks == (2.0, 2.0, 2.0) and tied.friedman_p == 1.0
    assert tied.groups() == [(0, 2)]


def test_failed_runs_count_as_unsuccessful_and_cells_too_small_are_skipped():
    frame = runs({"a": [1, 1], "b": [1, 1], "c": [0, 0]}).astype({"success": object})
    frame.loc[(frame["algorithm"] == "b") & (frame["seed"] < 3), ["status", "success"]] = ["failed", None]
    result = critical_differences(frame)[0]
    assert result.algorithms == ("a", "b", "c") and result.average_ranks == (1.0, 2.0, 3.0)
    assert critical_differences(runs({"a": [1, 0], "b": [0, 1]})) == []  # two methods: no Friedman test
    assert critical_differences(runs({"a": [1], "b": [0], "c": [0]})) == []  # one instance


def test_the_friedman_statistic_is_scipys_on_random_scores():
    rng = np.random.default_rng(3)
    rates = {name: list(rng.integers(0, 5, size=6) / 4) for name in "abcd"}
    errors = {name: list(rng.uniform(size=6)) for name in "abcd"}
    result = critical_differences(runs(rates, errors))[0]
    table = pd.DataFrame({name: [(-r, e) for r, e in zip(rates[name], errors[name], strict=True)] for name in "abcd"})
    keys = sorted(set(table.to_numpy().ravel()))
    dense = table.map(keys.index).to_numpy()
    assert result.friedman_statistic == pytest.approx(stats.friedmanchisquare(*dense.T).statistic)
    average = {n: r for n, r in zip("abcd", np.vstack([stats.rankdata(row) for row in dense]).mean(0), strict=True)}
    assert dict(zip(result.algorithms, result.average_ranks, strict=True)) == pytest.approx(average)
