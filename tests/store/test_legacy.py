"""store.legacy's target columns of runs stored without them, computed from their generation rows."""

from __future__ import annotations

import math

import pyarrow as pa
import pyarrow.compute as pc
import pytest

from slambench.errors import ResultsError
from slambench.store.legacy import lacking_target_columns, require_cpu_s, with_target_columns
from slambench.store.targets import DEFAULT_SUCCESS, PoseTarget

DEG = math.pi / 180.0


def _runs(**columns) -> pa.Table:
    return pa.table({"run_id": ["a", "b", "f"], "status": ["ok", "ok", "failed"], **columns})


# a: two generations, stored out of order, the second meets 0.2 m, 2 deg; b: one generation, never near
GENERATIONS = pa.table(
    {
        "run_id": ["a", "a", "b"],
        "generation": [2, 1, 1],
        "evaluations": [60, 30, 30],
        "cpu_s": [0.75, 0.25, 1.5],
        "translation_error_m": [0.1, 3.0, 5.0],
        "rotation_error_rad": [0.5 * DEG, 20 * DEG, 40 * DEG],
        "best_so_far_error": [1.0, 2.0, 9.0],
    }
)


def test_the_ok_runs_are_judged_from_their_generations_in_generation_order():
    filled = with_target_columns(_runs(cpu_s=[None, 2.0, None], optimum_error=[1.0, None, None]), GENERATIONS,
                                 DEFAULT_SUCCESS)  # fmt: skip
    assert filled.column("hit_generation_success").to_pylist() == [2, None, None]
    assert filled.column("hit_evaluations_100cm_10deg").to_pylist() == [60, None, None]
    assert filled.column("hit_generation_e_1pct").to_pylist() == [2, None, None]  # b has no E*: never
    assert filled.column("success_at_100_evaluations").to_pylist() == [True, False, None]
    assert filled.column("success_translation_m").to_pylist() == [0.2, 0.2, None]  # a failed run is not judged
    assert filled.column("cpu_s").to_pylist() == [0.75, 2.0, None]  # a null cpu_s: the last generation's
    assert not lacking_target_columns(filled, DEFAULT_SUCCESS).any()
    assert list(lacking_target_columns(filled, PoseTarget(0.3, 3.0))) == [True, True, False]


def test_rows_judged_by_the_same_thresholds_are_kept_and_without_generations_nothing_is_computed():
    judged = with_target_columns(_runs(), GENERATIONS, DEFAULT_SUCCESS)
    assert with_target_columns(judged, GENERATIONS.slice(0, 0), DEFAULT_SUCCESS) is judged
    runs = _runs()
    assert with_target_columns(runs, GENERATIONS.slice(0, 0), DEFAULT_SUCCESS) is runs  # the report: no hitting times


def test_an_ok_run_without_generations_while_others_have_some_is_a_damaged_store(tmp_path):
    only_a = GENERATIONS.filter(pc.equal(GENERATIONS["run_id"], "a"))
    with pytest.raises(ResultsError, match=r"damaged store: 1 ok run\(s\) have no generation rows .*\(e\.g\. b\)"):
        with_target_columns(_runs(), only_a, DEFAULT_SUCCESS, source=tmp_path)


def test_seconds_are_required_of_every_run():
    require_cpu_s([0.5, 1.0])
    for seconds in (None, [0.5, float("nan")]):
        with pytest.raises(ResultsError, match="stored before CPU time was recorded"):
            require_cpu_s(seconds)
