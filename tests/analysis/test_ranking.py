"""The ranking (success first, then ERT), the Wilson interval and the pairwise tests over all pairs."""

from __future__ import annotations

import math
from itertools import combinations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import fisher_exact, norm

from slambench.analysis.ranking import pairwise_tests, ranking_table
from slambench.analysis.stats import wilson_interval
from slambench.analysis.tables import build_report


@pytest.mark.parametrize(("k", "n"), [(0, 10), (1, 10), (5, 10), (10, 10), (3, 7), (0, 1)])
def test_wilson_interval_equals_the_closed_form(k, n):
    z = norm.ppf(0.975)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    assert wilson_interval(k, n) == pytest.approx((max(0.0, centre - half), min(1.0, centre + half)), abs=1e-12)
    assert all(np.isnan(wilson_interval(0, 0)))


def _runs(spec):
    """spec: algorithm -> (successes, runs, final E): ok runs of one cell."""
    rows = []
    for algorithm, (successes, count, error) in spec.items():
        for seed in range(count):
            rows.append(
                {
                    "run_id": f"{algorithm}-{seed}",
                    "map": "m",
                    "problem": "p",
                    "algorithm": algorithm,
                    "seed": seed,
                    "instance": "m",
                    "status": "ok",
                    "success": seed < successes,
                    "best_error": error,
                    "translation_error_m": 0.1 if seed < successes else 5.0,
                    "rotation_error_rad": 0.01,
                    "evaluations": 100,
                    "elapsed_s": 1.0,
                    "outcome": None,
                }
            )
    return pd.DataFrame(rows)


def _erts(algorithms, ert):
    return pd.DataFrame([{"map": "m", "problem": "p", "algorithm": a, "runs": 10, "ert": ert.get(a, np.inf),
                          "ert_low": np.nan, "ert_high": np.nan} for a in algorithms])  # fmt: skip


def test_five_in_ten_ranks_above_one_in_ten_whatever_its_error():
    runs = _runs({"accurate-but-lost": (1, 10, 0.001), "localises": (5, 10, 900.0)})
    table = ranking_table(runs, _erts(["accurate-but-lost", "localises"], {"accurate-but-lost": 10.0}))
    assert list(table["algorithm"]) == ["localises", "accurate-but-lost"] and list(table["rank"]) == [1, 2]
    assert table["success_rate"].tolist() == [0.5, 0.1]


def test_equal_success_is_broken_by_ert_and_an_algorithm_whose_runs_all_failed_ranks_as_unsuccessful():
    runs = _runs({"slow": (5, 10, 1.0), "fast": (5, 10, 2.0), "never-ran": (0, 0, 0.0)})
    failed = pd.DataFrame([{"run_id": "x", "map": "m", "problem": "p", "algorithm": "never-ran", "seed": 0,
                            "instance": "m", "status": "failed", "success": None, "best_error": np.nan,
                            "translation_error_m": np.nan, "rotation_error_rad": np.nan, "evaluations": np.nan,
                            "elapsed_s": np.nan, "outcome": None}])  # fmt: skip
    table = ranking_table(pd.concat([runs, failed]), _erts(["slow", "fast", "never-ran"], {"slow": 300, "fast": 30}))
    assert list(table["algorithm"]) == ["fast", "slow", "never-ran"]
    assert table["rank"].tolist() == [1, 2, 3] and table["runs_failed"].tolist() == [0, 0, 1]
    assert table["success_rate"].tolist() == [0.5, 0.5, 0.0]


def test_pairwise_p_values_are_holm_adjusted_over_all_pairs():
    runs = _runs({"a": (9, 10, 1.0), "b": (5, 10, 1.0), "c": (1, 10, 1.0), "d": (0, 10, 1.0)})
    ranking = ranking_table(runs, _erts("abcd", {}))
    hits = pd.DataFrame(columns=["map", "problem", "algorithm", "logrank_evaluations", "hit"])
    pairs = pairwise_tests(ranking, hits)
    assert len(pairs) == 6  # every pair, not only against the best
    counts = {"a": 9, "b": 5, "c": 1, "d": 0}
    raw = [fisher_exact([[counts[x], 10 - counts[x]], [counts[y], 10 - counts[y]]]).pvalue
           for x, y in combinations("abcd", 2)]  # fmt: skip
    # Holm by its definition: the i-th smallest times (m - i), made monotone, capped at 1.
    order = sorted(range(6), key=lambda i: raw[i])
    adjusted, running = [0.0] * 6, 0.0
    for step, index in enumerate(order):
        running = max(running, min(1.0, (6 - step) * raw[index]))
        adjusted[index] = running
    actual = pairs.set_index(["algorithm_a", "algorithm_b"]).loc[list(combinations("abcd", 2))]
    assert actual["p_success"].to_numpy() == pytest.approx(raw, rel=1e-12)
    assert actual["p_success_holm"].to_numpy() == pytest.approx(adjusted, rel=1e-12)
    assert actual["p_hitting"].isna().all()  # no hitting times given: nothing to compare


def test_suite_report_counts_outcomes_and_ranks_on_the_suite(suite_folder):
    report = build_report(suite_folder)
    runs = pd.read_parquet(suite_folder / "runs")
    ok = runs[runs["status"] == "ok"]
    for _, row in report.ranking.iterrows():
        mine = ok[(ok["map"] == row["map"]) & (ok["problem"] == row["problem"]) & (ok["algorithm"] == row["algorithm"])]
        assert row["outcome_known"] == mine["outcome"].notna().sum()
        assert row["outcome_optimum_elsewhere"] == (mine["outcome"] == "optimum-elsewhere").sum()
        assert (
            row["outcome_solved"]
            == (mine["outcome"] == "solved").sum()
            == mine.loc[mine["outcome"].notna(), "success"].sum()
        )
    # E targets exist only for runs on instances with a known E*, pose targets for every ok run.
    e_rows = report.hits[report.hits["kind"] == "E"]
    assert set(e_rows["instance"]) == {"q0", "q1"}
    assert len(report.hits[report.hits["target"] == report.success.name]) == len(runs)  # failed runs too
    assert report.suites() == {"artificial", "real"}
    assert set(report.instances["instance"]) == {"q0", "q1", "q2"}


def test_a_time_first_cell_ranks_by_success_within_its_budget_then_seconds():
    """karto's case: 3 of 3 final poses right, but only 1 reached within the 0.3 s budget (its step overran it);
    fast: 2 of 3 within it. Under the time budget fast ranks first; its ERT in seconds is by hand (0.1 + 0.2 +
    0.3 capped) / 2 hits = 0.3 s, the overrunning one's (0.1 + 0.3 + 0.3) / 1 = 0.7 s."""
    runs = _runs({"overruns": (3, 3, 1.0), "fast": (2, 3, 1.0)}).assign(time_budget_s=0.3)
    runs["hit_cpu_s_success"] = [0.1, 0.5, 0.9, 0.1, 0.2, np.nan]
    runs["cpu_s"] = [0.6, 0.6, 0.95, 0.15, 0.25, 0.31]
    table = ranking_table(runs, _erts(["overruns", "fast"], {"overruns": 50.0, "fast": 80.0})).set_index("algorithm")
    assert table.loc["fast", "rank"] == 1 and table.loc["overruns", "rank"] == 2
    assert table["successes"].to_dict() == {"fast": 2, "overruns": 1}
    assert table["successes_final"].to_dict() == {"fast": 2, "overruns": 3}
    assert table.loc["fast", "ert_s"] == pytest.approx(0.3) and table.loc["overruns", "ert_s"] == pytest.approx(0.7)
    assert set(table["ranked_by"]) == {"time"}
    # The same runs without a time budget: the final poses decide, as under the paper's currency.
    plain = ranking_table(runs.drop(columns=["time_budget_s"]), _erts(["overruns", "fast"], {}))
    assert list(plain["algorithm"]) == ["overruns", "fast"] and set(plain["ranked_by"]) == {"evaluations"}
