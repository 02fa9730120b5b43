"""The report's fixed-target and fixed-budget tables from the target columns the worker stores (store.targets)
equal those from the columns the store computes from the generation rows of runs stored without them
(store.legacy), and the worker's columns by hand."""

from __future__ import annotations

import math

import pandas as pd
import pytest
from support.results import write_fixture_results
from support.target_columns import assert_same_tables, rewritten

from slambench.analysis.tables import build_report
from slambench.engine.one_run import Generation
from slambench.store.folder import ResultsFolder
from slambench.store.hitting import target_columns
from slambench.store.schema import TARGET_COLUMNS
from slambench.store.targets import DEFAULT_SUCCESS, PoseTarget


@pytest.mark.parametrize("fixture", ["pristine_results", "pristine_suite"])
def test_the_tables_from_run_rows_equal_those_from_generations(fixture, request, tmp_path):
    folder = request.getfixturevalue(fixture)
    with_columns = rewritten(folder, tmp_path / "rows", success=DEFAULT_SUCCESS)
    without = rewritten(folder, tmp_path / "old", success=None)
    from_rows, from_generations = build_report(with_columns), build_report(without)
    assert from_rows.results.generations.empty and from_generations.results.generations.empty  # one row per run
    assert from_rows.hits["kind"].eq("E").any() == (fixture == "pristine_suite")
    assert_same_tables(from_rows, from_generations)
    # the store's columns of the older folder are the worker's, column by column (the folder itself unchanged)
    stored, computed = (ResultsFolder(path).read_runs(success=DEFAULT_SUCCESS) for path in (with_columns, without))
    pd.testing.assert_frame_equal(
        computed.select(TARGET_COLUMNS).to_pandas(), stored.select(TARGET_COLUMNS).to_pandas()
    )
    assert ResultsFolder(without).read_runs(TARGET_COLUMNS).to_pandas().isna().all().all()


def test_runs_without_generation_rows_keep_their_null_columns_and_the_report_has_no_hitting_times(tmp_path):
    folder = ResultsFolder(rewritten(write_fixture_results(tmp_path / "f"), tmp_path / "old", success=None))
    runs = folder.read_runs()
    (folder.path / "generations").rename(folder.path / "lost")
    report = build_report(folder.path)
    assert report.hits.empty and report.erts.empty and report.budgets.empty and len(report.ranking)
    unchanged = folder.read_runs(success=DEFAULT_SUCCESS).select(TARGET_COLUMNS).to_pandas()
    pd.testing.assert_frame_equal(unchanged, runs.select(TARGET_COLUMNS).to_pandas())


def test_a_success_target_of_its_own_is_read_from_the_success_columns(tmp_path):
    grid = "success:\n  translation_m: 0.3\n  rotation_deg: 3\n"
    folder = write_fixture_results(tmp_path / "own", grid_extra=grid)
    from_rows = build_report(rewritten(folder, tmp_path / "rows", success=PoseTarget(0.3, 3.0)))
    assert from_rows.results.generations.empty and "0.3 m, 3 deg" in set(from_rows.hits["target"])
    assert_same_tables(from_rows, build_report(folder))


def test_rows_judged_by_other_thresholds_than_the_grids_are_judged_again_from_their_generations(tmp_path):
    folder = write_fixture_results(tmp_path / "own", grid_extra="success:\n  translation_m: 0.3\n  rotation_deg: 3\n")
    stale = build_report(rewritten(folder, tmp_path / "rows", success=DEFAULT_SUCCESS))
    assert set(stale.results.runs.loc[stale.results.runs["status"] == "ok", "success_translation_m"]) == {0.3}
    assert_same_tables(stale, build_report(folder))


def _row(generation, evaluations, translation, rotation, error, cpu_s):
    return Generation(generation, evaluations, error, error, error, translation, rotation, 0.0, cpu_s, 0, 0, 0)


def test_the_worker_columns_by_hand():
    rows = [
        _row(1, 50, 2.0, 0.5, 10.0, 0.1),  # no pose target; E <= 2 E* (E* = 5)
        _row(2, 100, 0.6, 0.05, 6.0, 0.2),  # 1 m 10 deg; E <= 1.1 E* weakly not (6 > 5.5)
        _row(3, 150, 0.1, 0.01, 5.2, 0.3),  # 0.5 m 5 deg, 0.2 m 2 deg (the success target), E <= 1.1 E*
        _row(4, 1200, 0.1, 0.01, 5.2, 0.4),
    ]
    columns = target_columns(rows, DEFAULT_SUCCESS, 5.0)
    assert (columns["success_translation_m"], columns["success_rotation_deg"]) == (0.2, 2.0)
    assert [columns[f"hit_generation_{k}"] for k in ("100cm_10deg", "50cm_5deg", "20cm_2deg", "5cm_1deg")] == [
        2, 3, 3, None,
    ]  # fmt: skip
    assert (columns["hit_evaluations_success"], columns["hit_cpu_s_success"]) == (150, 0.3)
    assert [columns[f"hit_evaluations_e_{k}"] for k in ("100pct", "10pct", "1pct")] == [50, 150, None]
    assert columns["hit_cpu_s_5cm_1deg"] is None
    # at 100 evaluations: generation 2's pose (0.6 m), no success; at 1000: generation 3's
    assert (columns["success_at_100_evaluations"], columns["translation_error_m_at_100_evaluations"]) == (False, 0.6)
    assert (columns["success_at_1000_evaluations"], columns["translation_error_m_at_1000_evaluations"]) == (True, 0.1)


def test_without_e_star_or_evaluations_no_e_target_and_no_budget_is_met():
    rows = [_row(1, None, 0.1, 0.01, 1.0, 0.5)]
    columns = target_columns(rows, DEFAULT_SUCCESS, None)
    assert columns["hit_generation_success"] == 1 and columns["hit_evaluations_success"] is None
    assert all(columns[f"hit_generation_e_{k}"] is None for k in ("100pct", "10pct", "1pct"))
    assert columns["success_at_100_evaluations"] is None and columns["translation_error_m_at_1000_evaluations"] is None
    assert math.isclose(columns["hit_cpu_s_success"], 0.5)


def test_the_column_names_are_the_documented_ones():
    from slambench.store.schema import RUN_SCHEMA, TARGET_COLUMNS

    assert set(TARGET_COLUMNS) <= set(RUN_SCHEMA.names) and len(TARGET_COLUMNS) == 2 + 8 * 3 + 2 * 2
    assert "hit_evaluations_e_1pct" in TARGET_COLUMNS and "hit_cpu_s_5cm_1deg" in TARGET_COLUMNS
    assert all(name.isidentifier() for name in TARGET_COLUMNS)  # DuckDB and pandas need no quoting
