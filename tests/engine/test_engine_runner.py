"""run_one (pure, one run) and run_grid (resume, retries, the folder's grid policy, the stored columns)."""

from __future__ import annotations

import pandas as pd
import pyarrow.parquet as pq
import pytest
from support.engine import comparable

from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.one_run import run_one
from slambench.engine.runner import run_grid
from slambench.errors import ResultsError
from slambench.store import schema
from slambench.store.folder import ResultsFolder


def specs_of(make_grid, **overrides):
    return expand(load_grid(make_grid(**overrides)))


def test_run_one_records_every_generation(make_grid, doubles):
    spec = specs_of(make_grid, generations=5)[0]
    result = run_one(spec)
    assert result.ok and result.run["generations_run"] == 5
    rows = result.generations.to_pandas()
    assert list(rows["generation"]) == [1, 2, 3, 4, 5]
    assert list(rows["evaluations"]) == [6, 12, 18, 24, 30]  # cumulative, population 6
    assert rows["best_so_far_error"].is_monotonic_decreasing
    assert (rows["best_error"] >= rows["best_so_far_error"]).all()
    assert (rows["mean_error"] >= rows["best_error"]).all()
    assert rows["elapsed_s"].is_monotonic_increasing
    run = result.run
    assert run["best_error"] == rows["best_so_far_error"].iloc[-1] and run["evaluations"] == 30
    assert run["exact_best_error"] == pytest.approx(run["best_error"])  # the grid's objective is exact here
    assert run["truth_error"] < 1e-12  # the scan was taken from the ground truth
    assert run["success"] == (run["translation_error_m"] <= 0.2 and run["rotation_error_rad"] <= 0.0349066)


def test_run_one_is_a_pure_function_of_the_spec(make_grid, doubles):
    spec = specs_of(make_grid)[3]
    first, second = run_one(spec), run_one(spec)
    assert comparable(first.generations.to_pandas(), ["generation"]).equals(
        comparable(second.generations.to_pandas(), ["generation"])
    )
    assert {k: v for k, v in first.run.items() if k not in schema.TIMING_COLUMNS} == {
        k: v for k, v in second.run.items() if k not in schema.TIMING_COLUMNS
    }


def test_more_generations_extend_a_run_exactly(make_grid, doubles):
    short = run_one(specs_of(make_grid, generations=3)[0]).generations.to_pandas()
    long = run_one(specs_of(make_grid, generations=6)[0]).generations.to_pandas()
    assert comparable(long.head(3).drop(columns="run_id"), ["generation"]).equals(
        comparable(short.drop(columns="run_id"), ["generation"])
    )


def test_an_exception_becomes_a_failed_row(make_grid, doubles):
    spec = specs_of(make_grid, algorithms=["engine-fail"])[0]
    result = run_one(spec)
    assert not result.ok and result.generations.num_rows == 0
    assert result.run["message"] == "RuntimeError: deliberate failure of the test double"
    assert result.run["status"] == "failed" and result.run["success"] is False


def test_icp_stops_early_with_fewer_generation_rows(make_grid):
    spec = specs_of(make_grid, algorithms=["icp"], problems=["local"], generations=130)[0]
    result = run_one(spec)
    assert result.ok and result.run["generations_run"] == len(result.generations) < 130


def test_stored_columns_are_the_schema_and_load_in_one_call(make_grid, doubles, tmp_path):
    grid = load_grid(make_grid(algorithms=["engine-walk", "engine-fail"]))
    outcome = run_grid(grid, tmp_path / "out", workers=1)
    assert outcome.ok == 4 and len(outcome.failed) == 4 and outcome.exit_code == 1
    runs = pd.read_parquet(tmp_path / "out" / "runs")
    generations = pd.read_parquet(tmp_path / "out" / "generations")
    assert list(runs.columns) == schema.RUN_SCHEMA.names
    assert list(generations.columns) == schema.GENERATION_SCHEMA.names
    assert len(runs) == 8 and len(generations) == 4 * 4  # failed runs have no generations
    assert str(runs["created_at"].dtype) == "datetime64[us, UTC]" and runs["success"].dtype == bool
    for name in ("runs", "generations"):
        files = list((tmp_path / "out" / name).glob("*.parquet"))
        assert files
        for path in files:
            assert pq.read_schema(path).names == getattr(schema, f"{name[:-1].upper()}_SCHEMA").names
    stored = pd.read_parquet(tmp_path / "out" / "runs").set_index("run_id")
    assert set(stored.loc[stored.status == "failed", "algorithm"]) == {"engine-fail"}
    assert load_grid(tmp_path / "out" / "grid.yaml").resolved() == grid.resolved()  # grid.yaml is a grid file


def test_rerun_skips_done_retries_failed_and_force_reruns(make_grid, doubles, tmp_path):
    grid = load_grid(make_grid(algorithms=["engine-walk", "engine-fail"]))
    out = tmp_path / "out"
    run_grid(grid, out, workers=1)
    again = run_grid(grid, out, workers=1)
    assert (again.skipped, again.ok, len(again.failed)) == (4, 0, 4)
    forced = run_grid(grid, out, workers=1, force=True)
    assert (forced.skipped, forced.ok, len(forced.failed)) == (0, 4, 4)
    assert len(pd.read_parquet(out / "runs")) == 8


def test_a_grid_that_extends_the_folder_runs_only_the_new_runs(make_grid, doubles, tmp_path):
    out = tmp_path / "out"
    run_grid(load_grid(make_grid(seeds=1)), out, workers=1)
    extended = run_grid(load_grid(make_grid(seeds=2)), out, workers=1)
    assert (extended.skipped, extended.ok) == (4, 4)
    assert ResultsFolder(out).read_grid()["seeds"] == [0, 1]


def test_another_grid_is_refused_untouched_unless_forced(make_grid, doubles, tmp_path):
    out = tmp_path / "out"
    run_grid(load_grid(make_grid(seeds=2)), out, workers=1)
    before = {path: path.stat().st_mtime_ns for path in out.rglob("*")}
    for other in (make_grid(seeds=1), make_grid(name="other"), make_grid(generations=5)):
        with pytest.raises(ResultsError, match="another grid"):
            run_grid(load_grid(other), out, workers=1)
    assert {path: path.stat().st_mtime_ns for path in out.rglob("*")} == before
    replaced = run_grid(load_grid(make_grid(seeds=1)), out, workers=1, force=True)
    assert replaced.ok == 4 and replaced.notes == ["removed 4 runs of the previous grid (--force)"]
    assert sorted(pd.read_parquet(out / "runs")["seed"]) == [0, 0, 0, 0]
    assert sorted(pd.read_parquet(out / "generations")["seed"].unique()) == [0]


def test_a_second_writer_is_refused_while_the_lock_is_held(make_grid, doubles, tmp_path):
    out = tmp_path / "out"
    with ResultsFolder(out).lock(), pytest.raises(ResultsError, match=r"in use by another slambench run \(pid \d+"):
        run_grid(load_grid(make_grid()), out, workers=1)
    assert not (out / schema.GRID_FILE).exists()
    assert run_grid(load_grid(make_grid()), out, workers=1).ok == 8  # released: usable again
