"""Success within fixed CPU times (analysis.anytime) against a hand-computed Kaplan-Meier on a built trace."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from slambench.analysis.anytime import anytime_profile, fixed_time_table, log_time_grid, run_stops, stop_counts

NAN = np.nan
# run: (hit_cpu_s_success, stop, cpu_s)
TRACE = {
    "r1": (0.005, "finished", 0.01),  # succeeded early
    "r2": (0.05, "budget", 0.06),  # succeeded, then its budget ran out
    "r3": (NAN, "finished", 0.02),  # done without success: a failure at every t
    "r4": (NAN, "budget", 0.03),  # cut at 0.03 s without success: censored there
    "r5": (0.5, "time", 1.0),  # succeeded late
    "r6": (NAN, "failed", 0.0),  # failed: a failure at every t
}


def trace() -> pd.DataFrame:
    return pd.DataFrame(
        {
            "run_id": list(TRACE),
            "map": "real",
            "problem": "global",
            "algorithm": "m",
            "status": ["failed" if stop == "failed" else "ok" for _, stop, _ in TRACE.values()],
            "hit_cpu_s_success": [hit for hit, _, _ in TRACE.values()],
            "stop": [stop for _, stop, _ in TRACE.values()],
            "cpu_s": [cpu for _, _, cpu in TRACE.values()],
            "time_budget_s": NAN,
        }
    )


def test_success_within_each_time_counts_done_runs_as_failures_and_censors_cut_ones():
    table = fixed_time_table(trace(), times=(0.01, 0.1, 1.0)).set_index("t_s")
    # By hand, at 0.01: r1 succeeded, r6 failed (stopped), the other four still running.
    counts = ["successes", "stopped", "censored", "running"]
    assert table.loc[0.01, counts].tolist() == [1, 1, 0, 4]
    assert table.loc[0.01, ["success_low", "success_high", "success_km"]].tolist() == pytest.approx([1 / 6] * 3)
    # At 0.1: r2 succeeded too, r3 stopped by its own rule at 0.02, r4 cut by its budget at 0.03, r5 running.
    assert table.loc[0.1, counts].tolist() == [2, 2, 1, 1]
    assert table.loc[0.1, ["success_low", "success_high"]].tolist() == pytest.approx([2 / 6, 3 / 6])
    # A cap cuts the slow runs: censoring is informative, so no Kaplan-Meier where a run is censored before t
    # (its carried-forward survival, 1 - 5/6 x 3/4 = 0.375 here, would assume the cut run as likely as the rest).
    assert np.isnan(table.loc[0.1, "success_km"])
    assert table.loc[1.0, counts].tolist() == [3, 2, 1, 0]
    assert table.loc[1.0, ["success_low", "success_high"]].tolist() == pytest.approx([3 / 6, 4 / 6])
    assert np.isnan(table.loc[1.0, "success_km"])
    assert set(table["runs"]) == {6}


def test_a_cells_time_budget_is_one_more_time_and_its_last():
    runs = trace().assign(time_budget_s=2.0)
    assert fixed_time_table(runs, times=(0.1,))["t_s"].tolist() == [0.1, 2.0]
    # Beyond the budget every run is cut: nothing is known, no row.
    within = fixed_time_table(trace().assign(time_budget_s=0.5), times=(0.01, 0.1, 1.0))
    assert within["t_s"].tolist() == [0.01, 0.1, 0.5]


def test_rows_without_a_stop_have_it_inferred_from_their_limits():
    rows = pd.DataFrame(
        {
            "status": ["failed", "failed", "ok", "ok", "ok", "ok"],
            "message": ["timed out after 5 s", "RuntimeError: x", "", "", "", ""],
            "budget": [NAN, NAN, 100, NAN, NAN, 100],
            "evaluations": [0, 0, 100, 50, 60, 40],
            "time_budget_s": [NAN, NAN, NAN, 1.0, NAN, NAN],
            "cpu_s": [0, 0, 0.5, 1.2, 0.3, 0.1],
            "generations": [10, 10, 4, NAN, 10, 4],
            "generations_run": [0, 0, 4, 7, 10, 2],
        }
    )
    assert run_stops(rows).tolist() == ["timeout", "failed", "budget", "time", "generations", "finished"]
    stored = rows.assign(stop=[None, None, None, None, None, "stalled"])
    assert run_stops(stored).tolist()[-1] == "stalled"


def test_stop_counts_say_how_many_runs_each_rule_applies_to():
    counts = stop_counts(trace()).set_index("algorithm")
    assert counts.loc["m", ["budget", "failed", "finished", "time"]].tolist() == [2, 1, 2, 1]


def test_log_time_grid_runs_from_a_millisecond_to_the_end():
    assert log_time_grid(1.0) == pytest.approx([10 ** (k / 4 - 3) for k in range(13)])
    assert log_time_grid(0.02, per_decade=1) == pytest.approx([0.001, 0.01, 0.02])
    assert log_time_grid(0.0005) == [0.001]


def test_anytime_profile_bounds_each_target_reached_by_t():
    runs = trace().assign(instance="q00", optimum_error=10.0, hit_cpu_s_e_1pct=[0.002, NAN, NAN, NAN, 0.9, NAN])
    profile = anytime_profile(runs, per_decade=1)
    success = profile[profile["target"] == "success"].set_index("t_s")
    # the cell's longest run is r5's 1.0 s: t = 1 ms, 10 ms, 100 ms, 1 s
    assert success.index.tolist() == pytest.approx([0.001, 0.01, 0.1, 1.0])
    assert success["reached"].tolist() == [0, 1, 2, 3]
    assert success["censored"].tolist() == [0, 0, 1, 1]  # r4, cut at 0.03 s
    assert success.loc[0.1, ["reached_low", "reached_high"]].tolist() == pytest.approx([2 / 6, 3 / 6])
    tight = profile[profile["target"] == "E <= E* (1 + 0.01)"].set_index("t_s")
    assert tight["reached"].tolist() == [0, 1, 1, 2]
    assert tight["censored"].tolist() == [0, 0, 2, 2]  # r2 (cut at 0.06 s) and r4, neither near E*
    assert set(profile["target"]) == {"success", "E <= E* (1 + 1)", "E <= E* (1 + 0.1)", "E <= E* (1 + 0.01)"}


def test_anytime_profile_has_no_e_targets_without_a_known_optimum_and_ends_at_the_time_budget():
    runs = trace().assign(instance="q00", optimum_error=NAN, time_budget_s=2.0)
    profile = anytime_profile(runs, per_decade=1)
    assert set(profile["target"]) == {"success"}
    assert profile["t_s"].tolist() == pytest.approx([0.001, 0.01, 0.1, 1.0, 2.0])
