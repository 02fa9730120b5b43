"""A missing, empty or foreign results folder is one clear ResultsError line naming the folder (exit code 2)."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from slambench.analysis.load import load_results
from slambench.errors import ResultsError
from slambench.report.plots import plot_folder
from slambench.report.summary import report_folder


def _assert_one_clear_line(raised: pytest.ExceptionInfo, folder, words: str) -> None:
    message = str(raised.value)
    assert "\n" not in message and str(folder) in message and words in message
    assert raised.value.exit_code == 2


@pytest.mark.parametrize("action", [report_folder, plot_folder, load_results])
def test_missing_folder(tmp_path, action):
    folder = tmp_path / "nowhere"
    with pytest.raises(ResultsError) as raised:
        action(folder)
    _assert_one_clear_line(raised, folder, "no such results folder")


@pytest.mark.parametrize("action", [report_folder, plot_folder])
def test_folder_that_is_not_a_results_folder(tmp_path, action):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ResultsError) as raised:
        action(tmp_path)
    _assert_one_clear_line(raised, tmp_path, "not a slambench results folder")
    assert not (tmp_path / "summary.md").exists() and not (tmp_path / "plots").exists()


def test_empty_runs_folder(tmp_path):
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / ".half-written.parquet.tmp").write_bytes(b"")  # temporary files do not count
    with pytest.raises(ResultsError) as raised:
        report_folder(tmp_path)
    _assert_one_clear_line(raised, tmp_path, "no runs stored yet")


def test_foreign_parquet_files(tmp_path):
    (tmp_path / "runs").mkdir()
    pq.write_table(pa.table({"a": [1, 2], "b": ["x", "y"]}), tmp_path / "runs" / "other.parquet")
    with pytest.raises(ResultsError) as raised:
        report_folder(tmp_path)
    _assert_one_clear_line(raised, tmp_path, "lacks columns run_id")


def test_corrupt_parquet_file(results_folder):
    (results_folder / "runs" / "broken.parquet").write_bytes(b"not parquet at all")
    with pytest.raises(ResultsError) as raised:
        report_folder(results_folder)
    _assert_one_clear_line(raised, results_folder, "unreadable Parquet file broken.parquet")


def test_plot_needs_generation_rows(results_folder):
    for path in (results_folder / "generations").iterdir():
        path.unlink()
    with pytest.raises(ResultsError) as raised:
        plot_folder(results_folder)
    _assert_one_clear_line(raised, results_folder, "no generation rows")
    report_folder(results_folder)  # the report needs only the runs table


def test_generation_rows_of_unfinished_runs_are_ignored(results_folder):
    orphan = pq.read_table(next((results_folder / "generations").glob("*.parquet")))
    orphan = orphan.set_column(0, "run_id", pa.array(["interrupted"] * orphan.num_rows))
    pq.write_table(orphan, results_folder / "generations" / "interrupted.parquet")
    results = load_results(results_folder)
    assert "interrupted" not in set(results.generations["run_id"])
    assert set(results.generations["run_id"]) == set(results.ok_runs["run_id"])
