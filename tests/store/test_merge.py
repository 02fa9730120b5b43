"""`slambench merge`: parts of one grid run in different places make the folder of the whole grid; conflicts are
refused in one line, exit code 2, with nothing written."""

from __future__ import annotations

import pandas as pd
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
from support.engine import comparable
from typer.testing import CliRunner

from slambench.cli import app
from slambench.store.folder import ResultsFolder

GRID = {"generations": 3}


def invoke(*args):
    return CliRunner().invoke(app, [str(arg) for arg in args])


@pytest.fixture
def parts(make_grid, room, doubles):
    """The whole grid (seeds 0-3) run in one place, and in two parts (seeds 0-1 and 2-3)."""
    for name, seeds in (("whole", [0, 1, 2, 3]), ("a", [0, 1]), ("b", [2, 3])):
        grid = make_grid(f"{name}.yaml", seeds=seeds, **GRID)
        assert invoke("run", grid, "--out", room / name, "--workers", "1").exit_code == 0
    return room


def tables(folder):
    return pd.read_parquet(folder / "runs"), pd.read_parquet(folder / "generations")


def test_merged_parts_are_the_folder_of_the_whole_grid(parts, make_grid):
    result = invoke("merge", parts / "a", parts / "b", parts / "a", "--out", parts / "merged")  # a twice: once
    assert result.exit_code == 0, result.output
    assert "16 runs merged from 3 folders" in result.stdout
    (runs, generations), (whole_runs, whole_generations) = tables(parts / "merged"), tables(parts / "whole")
    pd.testing.assert_frame_equal(comparable(runs, ["run_id"]), comparable(whole_runs, ["run_id"]))
    keys = ["run_id", "generation"]
    pd.testing.assert_frame_equal(comparable(generations, keys), comparable(whole_generations, keys))
    status = invoke("status", parts / "merged")
    assert status.exit_code == 0 and "16 runs: 16 done, 0 failed, 0 missing" in status.stdout
    again = invoke("run", parts / "whole.yaml", "--out", parts / "merged", "--workers", "1")
    assert again.exit_code == 0 and "0 runs done, 16 skipped" in again.stdout  # the whole grid's own folder


def test_the_same_run_computed_twice_merges(parts):
    invoke("run", parts / "a.yaml", "--out", parts / "a-again", "--workers", "1")  # other timings, same rows
    result = invoke("merge", parts / "a", parts / "a-again", "--out", parts / "merged")
    assert result.exit_code == 0 and "8 runs merged" in result.stdout


def one_error_line(result) -> str:
    assert result.exit_code == 2 and result.stdout == "", result.output
    assert result.stderr.count("\n") == 1
    return result.stderr


def test_a_run_with_other_rows_under_the_same_id_is_refused(parts):
    (segment,) = ResultsFolder(parts / "b").segment_paths()
    table = pq.read_table(segment)
    changed = table.set_column(table.schema.get_field_index("best_error"), "best_error",
                               pc.add(table.column("best_error"), 1.0))  # fmt: skip
    pq.write_table(changed.replace_schema_metadata(table.schema.metadata), segment)
    line = one_error_line(invoke("merge", parts / "whole", parts / "b", "--out", parts / "merged"))
    assert str(parts / "b") in line and f"is stored in {parts / 'whole'} too" in line and "best_error" in line
    assert not (parts / "merged").exists()


def test_grids_that_differ_but_in_their_runs_are_refused(parts, make_grid):
    grid = make_grid("other.yaml", seeds=[4], generations=4)
    assert invoke("run", grid, "--out", parts / "other", "--workers", "1").exit_code == 0
    line = one_error_line(invoke("merge", parts / "a", parts / "other", "--out", parts / "merged"))
    assert "differs from" in line and "'generations'" in line and str(parts / "other") in line
    assert not (parts / "merged").exists()


def test_an_out_folder_holding_results_is_refused(parts):
    line = one_error_line(invoke("merge", parts / "a", parts / "b", "--out", parts / "whole"))
    assert "already holds results" in line
    line = one_error_line(invoke("merge", parts / "a", parts / "nowhere", "--out", parts / "merged"))
    assert "nowhere: no such results folder" in line
