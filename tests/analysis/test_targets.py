"""Hitting times, ERT and fixed budgets against a table computed by hand, and ERT against a brute-force count.

The runs are given as generation rows; their run rows' target columns are computed from them as the store does
for runs stored without them (store.legacy.with_target_columns), and the analysis reads those rows."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import norm

from slambench.analysis import stats
from slambench.analysis.stats import ert_interval, expected_running_time
from slambench.analysis.targets import (
    ERROR_TARGETS,
    POSE_TARGETS,
    ErrorTarget,
    PoseTarget,
    all_targets,
    ert_table,
    fixed_budget_table,
    hitting_times,
)
from slambench.store.legacy import with_target_columns
from slambench.store.targets import DEFAULT_SUCCESS, FIXED_BUDGETS

DEG = math.pi / 180.0
# Three runs of one (map, problem, algorithm); rows are (evaluations, translation m, rotation rad, best-so-far E).
#   A (instance i1, E* = 2.8):  (10, 2.0, 1 deg, 9)  (20, 0.4, 1 deg, 5)  (30, 0.1, 1 deg, 3)
#   B (instance i1, E* = 2.8):  (10, 3.0, 30 deg, 9) (20, 0.15, 30 deg, 8)        rotation never within 10 deg
#   C (instance i2, E* unknown): (5, 0.45, 4 deg, 7) (10, 0.3, 4 deg, 6) (15, 0.3, 1 deg, 6) (20, 0.3, 1 deg, 6)
# Hitting times by hand (evaluations; "-" none, the run's end in brackets):
#   target          A    B        C      ERT = (sum of hit-or-end) / hits
#   1 m, 10 deg     20   - (20)   5      (20 + 20 + 5) / 2  = 22.5
#   0.5 m, 5 deg    20   - (20)   5      (20 + 20 + 5) / 2  = 22.5
#   0.2 m, 2 deg    30   - (20)   - (20) (30 + 20 + 20) / 1 = 70
#   0.05 m, 1 deg   -    -        -      inf
#   E <= 2 E*       20   - (20)   n/a    (5.6:  A's 5 at 20; B's 8 > 5.6) (20 + 20) / 1 = 40
#   E <= 1.1 E*     30   -        n/a    (3.08: A's 3 at 30)              (30 + 20) / 1 = 50
#   E <= 1.01 E*    -    -        n/a    (2.828)                          inf
RUNS = {
    "A": ("i1", 2.8, [(10, 2.0, 1, 9.0), (20, 0.4, 1, 5.0), (30, 0.1, 1, 3.0)]),
    "B": ("i1", 2.8, [(10, 3.0, 30, 9.0), (20, 0.15, 30, 8.0)]),
    "C": ("i2", None, [(5, 0.45, 4, 7.0), (10, 0.3, 4, 6.0), (15, 0.3, 1, 6.0), (20, 0.3, 1, 6.0)]),
}
EXPECTED_HITS = {  # target name -> {run: hitting evaluations or None}
    "1 m, 10 deg": {"A": 20, "B": None, "C": 5},
    "0.5 m, 5 deg": {"A": 20, "B": None, "C": 5},
    "0.2 m, 2 deg": {"A": 30, "B": None, "C": None},
    "0.05 m, 1 deg": {"A": None, "B": None, "C": None},
    "E <= E* (1 + 1)": {"A": 20, "B": None},
    "E <= E* (1 + 0.1)": {"A": 30, "B": None},
    "E <= E* (1 + 0.01)": {"A": None, "B": None},
}
EXPECTED_ERT = {
    "1 m, 10 deg": 22.5, "0.5 m, 5 deg": 22.5, "0.2 m, 2 deg": 70.0, "0.05 m, 1 deg": math.inf,
    "E <= E* (1 + 1)": 40.0, "E <= E* (1 + 0.1)": 50.0, "E <= E* (1 + 0.01)": math.inf,
}  # fmt: skip


def _tables(spec=RUNS, algorithm="alg"):
    """The runs' rows (their own pose and evaluations their last generation's, as the worker stores them) and
    their generation rows."""
    runs, generations = [], []
    for seed, (run_id, (instance, optimum, rows)) in enumerate(spec.items()):
        last_evaluations, last_translation, last_rotation_deg, _ = rows[-1]
        runs.append({"run_id": run_id, "map": "m", "problem": "p", "algorithm": algorithm, "instance": instance,
                     "seed": seed, "optimum_error": np.nan if optimum is None else optimum, "status": "ok",
                     "success": False, "budget": np.nan, "evaluations": last_evaluations,
                     "translation_error_m": last_translation,
                     "rotation_error_rad": last_rotation_deg * DEG})  # fmt: skip
        for generation, (evaluations, translation, rotation_deg, error) in enumerate(rows, 1):
            generations.append({"run_id": run_id, "map": "m", "problem": "p", "algorithm": algorithm,
                                "generation": generation, "evaluations": evaluations,
                                "translation_error_m": translation, "rotation_error_rad": rotation_deg * DEG,
                                "best_so_far_error": error})  # fmt: skip
    return pd.DataFrame(runs), pd.DataFrame(generations)


def _judged(runs, generations, success=DEFAULT_SUCCESS, budgets=FIXED_BUDGETS):
    """The run rows with their target columns, computed from the generation rows by the store."""
    table = pa.Table.from_pandas(runs, preserve_index=False)
    filled = with_target_columns(
        table, pa.Table.from_pandas(generations, preserve_index=False), success, budgets=budgets
    )
    return filled.to_pandas()


def test_hitting_times_and_ert_equal_the_hand_computed_table():
    runs, generations = _tables()
    targets = (*POSE_TARGETS, *ERROR_TARGETS)
    hits = hitting_times(_judged(runs, generations), targets)
    for target, expected in EXPECTED_HITS.items():
        rows = hits[hits["target"] == target].set_index("run_id")
        assert set(rows.index) == set(expected), target  # E targets: only the runs whose E* is known
        for run_id, hit in expected.items():
            actual = rows.loc[run_id, "hitting_evaluations"]
            assert np.isnan(actual) if hit is None else actual == hit, (target, run_id)
    table = ert_table(hits, targets).set_index("target")
    assert list(table.index) == [t.name for t in targets]  # in the targets' order
    for target, ert in EXPECTED_ERT.items():
        assert table.loc[target, "ert"] == ert, target
    assert table.loc["E <= E* (1 + 0.1)", "runs"] == 2 and table.loc["0.2 m, 2 deg", "hits"] == 1


def test_a_failed_run_is_an_unsuccessful_run_that_spent_the_budget_and_misses_are_censored_at_it():
    # The table above with a grid budget of 40 and a fourth run F that failed (on i1, whose E* is known through
    # A and B; a failed row stores 0 evaluations and no E*). ERT to (0.2 m, 2 deg): (30 + 20 + 20 + 40) / 1 = 110;
    # to 1 m, 10 deg: (20 + 20 + 5 + 40) / 2 = 42.5; to E <= 2 E*: (20 + 20 + 40) / 1 = 80.
    runs, generations = _tables()
    runs["budget"] = 40.0
    failed = {
        "run_id": "F",
        "map": "m",
        "problem": "p",
        "algorithm": "alg",
        "instance": "i1",
        "seed": 3,
        "optimum_error": np.nan,
        "status": "failed",
        "success": False,
        "budget": 40.0,
        "evaluations": 0,
    }
    runs = pd.concat([runs, pd.DataFrame([failed])], ignore_index=True)  # fmt: skip
    targets = (*POSE_TARGETS, *ERROR_TARGETS)
    hits = hitting_times(_judged(runs, generations), targets)
    rows = hits[hits["run_id"] == "F"]
    assert len(rows) == len(targets)  # every pose target, and the E targets: its instance's E* is known
    assert rows["failed"].all() and not rows["hit"].any() and set(rows["spent"]) == {40.0}
    assert set(rows["logrank_evaluations"]) == {40.0}
    success = hits[hits["target"] == "0.2 m, 2 deg"].set_index("run_id")["logrank_evaluations"]
    assert success.to_dict() == {"A": 30.0, "B": 40.0, "C": 40.0, "F": 40.0}  # a miss is censored at the budget
    table = ert_table(hits, targets).set_index("target")
    assert table.loc["0.2 m, 2 deg", "ert"] == 110.0 and table.loc["0.2 m, 2 deg", "runs"] == 4
    assert table.loc["1 m, 10 deg", "ert"] == 42.5 and table.loc["E <= E* (1 + 1)", "ert"] == 80.0
    budgets = fixed_budget_table(_judged(runs, generations, PoseTarget(0.5, 5.0)), PoseTarget(0.5, 5.0), budgets=())
    assert budgets[["runs", "successes", "evaluations"]].values.tolist() == [[4, 2, 30.0]]  # at what was spent


def test_fixed_budget_values_equal_the_hand_computed_table():
    # Target (0.5 m, 5 deg). At 12 evaluations each run's last generation within it is the one at 10: A 2.0 m,
    # B 3.0 m, C 0.3 m and 4 deg (the one success); median 2.0 m. At 4: no run has a pose yet. Full budget (30,
    # the longest run): A 0.1 m (success), B 0.15 m at 30 deg (no), C 0.3 m at 1 deg (success); median 0.15 m.
    runs, generations = _tables()
    runs["budget"] = np.nan
    success = PoseTarget(0.5, 5.0)
    table = fixed_budget_table(_judged(runs, generations, success, budgets=(12, 4)), success, budgets=(12, 4))
    rows = table.set_index("budget")
    assert list(rows.index) == ["12", "4", "full"]
    assert rows.loc["12", "successes"] == 1 and rows.loc["12", "translation_error_median_m"] == 2.0
    assert rows.loc["4", "successes"] == 0 and np.isnan(rows.loc["4", "translation_error_median_m"])  # no pose yet
    assert rows.loc["full", "evaluations"] == 30 and rows.loc["full", "successes"] == 2  # A and C
    assert rows.loc["full", "translation_error_median_m"] == 0.15 and rows.loc["full", "runs"] == 3


def test_the_success_target_is_among_the_targets_once():
    assert [t.name for t in all_targets(PoseTarget(0.2, 2.0))].count("0.2 m, 2 deg") == 1
    assert all_targets(PoseTarget(0.3, 3.0))[2] == PoseTarget(0.3, 3.0)  # sorted loosest first


run_strategy = st.lists(
    st.tuples(st.integers(1, 50), st.floats(0.0, 2.0), st.floats(0.0, 20.0)), min_size=1, max_size=8
)  # per generation: evaluations spent, translation m, rotation deg


@settings(max_examples=60, deadline=None)
@given(st.lists(run_strategy, min_size=1, max_size=6), st.sampled_from(POSE_TARGETS))
def test_ert_equals_a_brute_force_count(run_specs, target):
    spec = {}
    for index, rows in enumerate(run_specs):
        evaluations = np.cumsum([spent for spent, _, _ in rows])
        spec[f"r{index}"] = ("i", None, [(int(e), t, r, 1.0) for e, (_, t, r) in zip(evaluations, rows, strict=True)])
    runs, generations = _tables(spec)
    table = ert_table(hitting_times(_judged(runs, generations), (target,)), (target,))
    # Brute force: walk every run's generations in order, counting evaluations until the first that meets it.
    total, hits = 0, 0
    for _, _, rows in spec.values():
        spent = rows[-1][0]
        for evaluations, translation, rotation_deg, _ in rows:
            if translation <= target.translation_m and rotation_deg * DEG <= math.radians(target.rotation_deg):
                spent, hits = evaluations, hits + 1
                break
        total += spent
    assert table["ert"].item() == (total / hits if hits else math.inf)
    assert table["hits"].item() == hits and table["runs"].item() == len(spec)


def test_ert_and_its_interval_edge_cases():
    assert expected_running_time(np.array([5.0]), np.array([False])) == math.inf
    assert np.isnan(expected_running_time(np.array([]), np.array([], dtype=bool)))
    # No hit in 2 runs: the Wilson upper bound of 0/2 is z^2 / (2 + z^2) (its closed form at k = 0), and the lower
    # end is the mean spend (15) times (1 - p_u) / p_u = 15 * 2 / z^2.
    z = norm.ppf(0.975)
    low, high = ert_interval(np.array([10.0, 20.0]), np.array([False, False]))
    assert low == pytest.approx(15.0 * 2.0 / z**2, rel=1e-12) and high == math.inf
    assert all(np.isnan(ert_interval(np.array([10.0]), np.array([False]))))  # one run: no interval
    assert ert_interval(np.array([10.0, 10.0]), np.array([True, True])) == (10.0, 10.0)
    spent, hit = np.array([10.0, 40.0, 40.0, 25.0]), np.array([True, False, False, True])
    low, high = ert_interval(spent, hit)
    assert low <= expected_running_time(spent, hit) <= high and high == math.inf  # resamples without a hit
    assert ert_interval(spent, hit) == (low, high)  # fixed seed: deterministic


@pytest.mark.parametrize("success", [0.8, 0.5, 0.05])
def test_large_groups_get_the_delta_method_interval_which_the_bootstrap_agrees_with(success):
    # Runs like a benchmark cell's: an unsuccessful run spends the whole budget, a successful one part of it.
    rng = np.random.default_rng(3)
    runs = stats.ERT_BOOTSTRAP_RUNS
    hit = rng.random(runs + 1) < success
    spent = np.where(hit, rng.integers(30, 3900, runs + 1), 3900).astype(float)
    bootstrap = ert_interval(spent[:runs], hit[:runs])  # at the threshold: still the bootstrap
    delta = stats.ert_delta_interval(spent[:runs], hit[:runs])
    assert delta == pytest.approx(bootstrap, rel=0.01)
    assert ert_interval(spent, hit) == stats.ert_delta_interval(spent, hit)  # above it: the delta method
    low, high = ert_interval(spent, hit)
    assert low < expected_running_time(spent, hit) < high


@pytest.mark.parametrize("eps", [1.0, 0.1, 0.01])
def test_error_targets_compare_against_e_star_times_one_plus_eps(eps):
    target = ErrorTarget(eps)
    optimum = np.array([2.0, 2.0, np.nan])
    error = np.array([2.0 * (1 + eps), 2.0 * (1 + eps) * 1.0001, 1.0])
    assert list(target.met(None, None, error, optimum)) == [True, False, False]


# The same three runs with the CPU seconds of their search at each generation (in the order of RUNS' rows):
#   A: 0.1 0.3 0.6    B: 0.2 0.5    C: 0.05 0.1 0.2 0.4
# ERT in seconds by hand (each run's seconds at its hit, or at its end in brackets), and the hits' median:
#   target          A    B       C        ert_s                         hit_median_s
#   1 m, 10 deg     0.3  - (0.5) 0.05     (0.3 + 0.5 + 0.05) / 2 = 0.425 median(0.3, 0.05) = 0.175
#   0.5 m, 5 deg    0.3  - (0.5) 0.05     0.425                          0.175
#   0.2 m, 2 deg    0.6  - (0.5) - (0.4)  (0.6 + 0.5 + 0.4) / 1 = 1.5     0.6
#   0.05 m, 1 deg   -    -       -        inf                            NaN
#   E <= 2 E*       0.3  - (0.5) n/a      (0.3 + 0.5) / 1 = 0.8           0.3
#   E <= 1.1 E*     0.6  - (0.5) n/a      (0.6 + 0.5) / 1 = 1.1           0.6
#   E <= 1.01 E*    -    -       n/a      inf                            NaN
CPU_S = {"A": [0.1, 0.3, 0.6], "B": [0.2, 0.5], "C": [0.05, 0.1, 0.2, 0.4]}
EXPECTED_ERT_S = {
    "1 m, 10 deg": (0.425, 0.175), "0.5 m, 5 deg": (0.425, 0.175), "0.2 m, 2 deg": (1.5, 0.6),
    "0.05 m, 1 deg": (math.inf, math.nan), "E <= E* (1 + 1)": (0.8, 0.3), "E <= E* (1 + 0.1)": (1.1, 0.6),
    "E <= E* (1 + 0.01)": (math.inf, math.nan),
}  # fmt: skip


def test_ert_in_seconds_equals_the_hand_computed_table():
    runs, generations = _tables()
    generations["cpu_s"] = [seconds for run in RUNS for seconds in CPU_S[run]]
    targets = (*POSE_TARGETS, *ERROR_TARGETS)
    table = ert_table(hitting_times(_judged(runs, generations), targets), targets).set_index("target")
    for target, (ert_s, median_s) in EXPECTED_ERT_S.items():
        assert table.loc[target, "ert_s"] == pytest.approx(ert_s), target
        assert np.isnan(median_s) or table.loc[target, "hit_median_s"] == pytest.approx(median_s), target
        assert not np.isnan(median_s) or np.isnan(table.loc[target, "hit_median_s"]), target
        assert table.loc[target, "ert"] == EXPECTED_ERT[target]  # the evaluations' ERT is unchanged
    low, high = table.loc["1 m, 10 deg", ["ert_s_low", "ert_s_high"]]
    assert low <= 0.425 <= high


def test_ert_in_seconds_is_nan_for_runs_stored_without_cpu_s():
    runs, generations = _tables()  # no cpu_s column: a folder of an earlier version
    targets = (*POSE_TARGETS, *ERROR_TARGETS)
    hits = hitting_times(_judged(runs, generations), targets)
    assert hits["spent_s"].isna().all() and hits["hitting_cpu_s"].isna().all()
    table = ert_table(hits, targets)
    assert table[["ert_s", "ert_s_low", "ert_s_high", "hit_median_s"]].isna().all().all()
    assert table.set_index("target").loc["0.2 m, 2 deg", "ert"] == 70.0
