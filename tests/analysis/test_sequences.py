"""The numbers of a sequential folder (analysis.sequences) against a runs table built by hand: success k/n with the
project's Wilson interval, medians over all runs with never-localised (and failed) runs as +inf, ATE and RPE over
the localised runs, the success-first ranking, the pooled table, the ECDF data and the worst-solved window."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from slambench.analysis.sequences import (
    TABLE_COLUMNS,
    fraction_localised_by,
    is_sequential_grid,
    localise_ecdf,
    natural_key,
    pooled_table,
    sequence_table,
    summary_table,
    worst_windows,
)
from slambench.analysis.stats import wilson_interval

INF = math.inf
SCANS = 20


def run(algorithm, seed, *, map_name="m", problem="tracking", instance="seq-1", status="ok", success=False,
        distance=None, cpu=None, scans_to=None, ate=None, rpe=None, fraction=0.0, lost=0):  # fmt: skip
    """One run row; `distance` None: never localised; status failed: every figure null, as the engine stores it."""
    if status == "failed":
        return {"run_id": f"{map_name}-{problem}-{instance}-{algorithm}-{seed}", "map": map_name, "problem": problem,
                "instance": instance, "algorithm": algorithm, "seed": seed, "status": "failed", "success": None,
                "localised": None, "localise_distance_m": np.nan, "localise_cpu_s": np.nan, "localise_scans": None,
                "sequence_scans": None, "localised_fraction": np.nan, "lost_events": None, "ate_m": np.nan,
                "rpe_m": np.nan}  # fmt: skip
    localised = distance is not None
    return {
        "run_id": f"{map_name}-{problem}-{instance}-{algorithm}-{seed}",
        "map": map_name,
        "problem": problem,
        "instance": instance,
        "algorithm": algorithm,
        "seed": seed,
        "status": status,
        "success": success,
        "localised": localised,
        "localise_distance_m": distance if localised else np.nan,
        "localise_cpu_s": cpu if localised else np.nan,
        "localise_scans": (scans_to if scans_to is not None else 3) if localised else None,
        "sequence_scans": SCANS,
        "localised_fraction": fraction,
        "lost_events": lost,
        "ate_m": ate if localised and ate is not None else np.nan,
        "rpe_m": rpe if localised and rpe is not None else np.nan,
    }


def hand_runs() -> pd.DataFrame:
    rows = [
        # a: 3 of 4 successes, all localised
        run("a", 0, success=True, distance=0.0, cpu=0.1, ate=0.1, rpe=0.01, fraction=1.0),
        run("a", 1, success=True, distance=1.0, cpu=0.2, ate=0.2, rpe=0.02, fraction=0.9),
        run("a", 2, success=True, distance=2.0, cpu=0.3, ate=0.3, rpe=0.03, fraction=0.8),
        run("a", 3, success=False, distance=3.0, cpu=0.4, ate=0.4, rpe=0.04, fraction=0.5, lost=1),
        # b: a failed run, one that never localised, two that did (one with a NaN ATE: an estimate was NaN)
        run("b", 0, status="failed"),
        run("b", 1, fraction=0.1),
        run("b", 2, success=True, distance=4.0, cpu=1.0, ate=0.5, rpe=0.05, fraction=0.7, lost=2),
        run("b", 3, success=True, distance=6.0, cpu=2.0, ate=np.nan, rpe=0.06, fraction=0.6),
        # c and d alike: 2 of 4, three localised (one at its last scan: no ATE), one never
        *[
            entry
            for label in ("c", "d")
            for entry in (
                run(label, 0, success=True, distance=0.0, cpu=0.5, ate=1.0, rpe=0.1, fraction=0.9),
                run(label, 1, success=True, distance=0.0, cpu=0.5, ate=3.0, rpe=0.3, fraction=0.8),
                run(label, 2, distance=2.0, cpu=0.6, scans_to=SCANS, fraction=0.05),
                run(label, 3, fraction=0.0),
            )
        ],
    ]
    return pd.DataFrame(rows)


def test_success_counts_and_wilson_bounds_are_the_projects():
    table = sequence_table(hand_runs()).set_index("algorithm")
    assert list(table.columns) == [c for c in TABLE_COLUMNS if c != "algorithm"]
    for algorithm, (successes, runs, failed) in {"a": (3, 4, 0), "b": (2, 4, 1), "c": (2, 4, 0)}.items():
        row = table.loc[algorithm]
        assert (row.successes, row.runs, row.runs_failed) == (successes, runs, failed)
        assert row.success_rate == successes / runs
        assert (row.success_low, row.success_high) == pytest.approx(wilson_interval(successes, runs), abs=1e-12)


def test_medians_count_never_localised_and_failed_runs_as_infinite():
    table = sequence_table(hand_runs()).set_index("algorithm")
    assert table.loc["a", "localise_distance_median_m"] == pytest.approx(1.5)
    assert table.loc["a", "localise_cpu_median_s"] == pytest.approx(0.25)
    # b: [inf (failed), inf (never), 4, 6]: half localised, the median lies between 4 and inf
    assert table.loc["b", "localise_distance_median_m"] == INF and table.loc["b", "localise_cpu_median_s"] == INF
    assert table.loc["b", "localised"] == 2 and table.loc["b", "localised_rate"] == 0.5
    # c: [0, 0, 2, inf] -> 1.0; [0.5, 0.5, 0.6, inf] -> 0.55
    assert table.loc["c", "localise_distance_median_m"] == pytest.approx(1.0)
    assert table.loc["c", "localise_cpu_median_s"] == pytest.approx(0.55)


def test_ate_and_rpe_are_over_the_localised_runs_a_nan_figure_as_infinite_and_the_last_scan_left_out():
    table = sequence_table(hand_runs()).set_index("algorithm")
    assert table.loc["a", "ate_median_m"] == pytest.approx(0.25) and table.loc["a", "rpe_median_m"] == pytest.approx(
        0.025
    )
    assert table.loc["b", "tracked_runs"] == 2 and table.loc["b", "ate_median_m"] == INF  # [0.5, inf]
    assert table.loc["b", "rpe_median_m"] == pytest.approx(0.055)
    assert table.loc["c", "tracked_runs"] == 2 and table.loc["c", "ate_median_m"] == pytest.approx(2.0)


def test_localised_fraction_counts_a_failed_run_as_zero_and_lost_events_sum():
    table = sequence_table(hand_runs()).set_index("algorithm")
    assert table.loc["a", "localised_fraction_mean"] == pytest.approx((1.0 + 0.9 + 0.8 + 0.5) / 4)
    assert table.loc["b", "localised_fraction_mean"] == pytest.approx((0.0 + 0.1 + 0.7 + 0.6) / 4)
    assert table.loc["a", "lost_events"] == 1 and table.loc["b", "lost_events"] == 2


def test_rank_is_success_first_then_cpu_to_localise_with_infinity_last_and_ties_shared():
    table = sequence_table(hand_runs())
    assert list(table["algorithm"]) == ["a", "c", "d", "b"]
    assert table["rank"].tolist() == [1, 2, 2, 4]
    assert table["rank_tied"].tolist() == [False, True, True, False]


def test_an_algorithm_all_of_whose_runs_failed_ranks_last_and_never_localised():
    runs = pd.DataFrame([*hand_runs().to_dict("records"), run("e", 0, status="failed"), run("e", 1, status="failed")])
    row = sequence_table(runs).iloc[-1]
    assert row.algorithm == "e" and row["rank"] == 5 and row.localised == 0 and row.runs_failed == 2
    assert row.localise_cpu_median_s == INF and np.isnan(row.ate_median_m)


def test_pooled_table_sums_the_maps_of_each_problem():
    other = [run("a", seed, map_name="n", instance="seq-9", success=False, fraction=0.0) for seed in range(2)]
    runs = pd.DataFrame([*hand_runs().to_dict("records"), *other])
    pooled = pooled_table(runs).set_index("algorithm")
    assert set(pooled["map"]) == {"all"} and set(pooled["scope"]) == {"pooled"}
    assert pooled.loc["a", "runs"] == 6 and pooled.loc["a", "successes"] == 3 and pooled.loc["a", "windows"] == 2
    # a over both maps: [0, 1, 2, 3, inf, inf] -> 2.5
    assert pooled.loc["a", "localise_distance_median_m"] == pytest.approx(2.5)
    summary = summary_table(runs)
    assert list(summary["scope"]).count("map") == 5 and list(summary["scope"]).count("pooled") == 4


def test_ecdf_points_are_the_fractions_of_all_runs_localised_by_each_distance_and_cpu():
    runs = hand_runs()
    points = localise_ecdf(runs, "distance")
    a = points[points["algorithm"] == "a"]
    assert a["x"].tolist() == [0.0, 1.0, 2.0, 3.0] and a["fraction"].tolist() == [0.25, 0.5, 0.75, 1.0]
    b = points[points["algorithm"] == "b"]
    assert b["x"].tolist() == [4.0, 6.0] and b["fraction"].tolist() == [0.25, 0.5] and set(b["runs"]) == {4}
    cpu = localise_ecdf(runs, "cpu")
    assert cpu.loc[cpu["algorithm"] == "c", "x"].tolist() == [0.5, 0.5, 0.6]
    b_runs = runs[runs["algorithm"] == "b"]
    assert fraction_localised_by(b_runs, np.array([3.9, 4.0, 10.0])).tolist() == [0.0, 0.25, 0.5]
    assert fraction_localised_by(b_runs, np.array([1.5]), "cpu").tolist() == [0.25]
    never = localise_ecdf(pd.DataFrame([run("z", 0), run("z", 1, status="failed")]), "distance")
    assert len(never) == 1 and np.isnan(never["x"].iloc[0]) and never["fraction"].iloc[0] == 0.0
    with pytest.raises(ValueError, match="axis"):
        localise_ecdf(runs, "seconds")


def test_the_worst_solved_window_is_the_lowest_success_then_localised_fraction_then_id():
    rows = []
    for instance, successes, fraction in (
        ("seq-53", 1, 0.5),
        ("seq-118", 0, 0.4),
        ("seq-7", 0, 0.4),
        ("seq-9", 0, 0.9),
    ):
        for seed in range(2):
            rows.append(run("a", seed, instance=instance, success=seed < successes, fraction=fraction))
    rows.append(run("b", 0, instance="seq-7", status="failed"))  # failed: unsuccessful, fraction 0 -> seq-7 worse
    worst = worst_windows(pd.DataFrame(rows))
    assert worst["instance"].tolist() == ["seq-7"]
    rows = rows[:-1]  # without it seq-7 and seq-118 tie in both: the lower id (natural order) wins
    assert worst_windows(pd.DataFrame(rows))["instance"].tolist() == ["seq-7"]
    assert sorted(["seq-118", "seq-53", "seq-7"], key=natural_key) == ["seq-7", "seq-53", "seq-118"]
    rows = [r for r in rows if r["instance"] != "seq-7"]
    worst = worst_windows(pd.DataFrame(rows))
    assert worst["instance"].tolist() == ["seq-118"] and worst["success_share"].tolist() == [0.0]


def test_a_grid_is_sequential_when_its_problems_are_tracking_or_kidnapped():
    assert is_sequential_grid({"problems": ["tracking", "kidnapped"]}) and is_sequential_grid(
        {"problems": ["kidnapped"]}
    )
    assert not is_sequential_grid({"problems": ["local", "global"]}) and not is_sequential_grid(None)
