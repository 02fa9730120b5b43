"""The segment store: a kill at each instruction that matters, then a rerun, gives the uninterrupted folder.

Each kill is os._exit inside the real `slambench run` (a subprocess), injected right after the file operation
named by the test: the generations segment published but not its runs segment, the runs segment published but the
pending files not yet removed, half of a segment written, a segment rewritten without a retried run but not yet
its generations, the per-run files of an older folder half moved. After each: pandas sees no run twice, and a
rerun stores exactly the uninterrupted result.
"""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from support.engine import cli_env, comparable, write_older_layout

from slambench.store import schema
from slambench.store.folder import ResultsFolder

GRID = {"seeds": 4, "generations": 3}  # 16 runs of engine-walk (two labels): a segment every 3 runs -> 6 segments
ALGORITHMS_WITH_FAILURES = {"algorithms": ["engine-walk", "engine-fail"]}

KILLER = """
import os, re, sys
from pathlib import Path
from slambench.engine import runner
from slambench.store import segments
runner.SEGMENT_EVERY_RUNS = 3
operation, pattern, nth = sys.argv[1], re.compile(sys.argv[2]), int(sys.argv[3])
seen = 0

def counted(target):
    global seen
    if pattern.search(str(target)):
        seen += 1
        if seen == nth:
            os._exit(9)

if operation == "replace":
    real_replace = os.replace
    def replace(source, target, *args, **kwargs):
        real_replace(source, target, *args, **kwargs)
        counted(target)
    os.replace = replace
elif operation == "unlink":
    real_unlink = Path.unlink
    def unlink(self, *args, **kwargs):
        real_unlink(self, *args, **kwargs)
        counted(self)
    Path.unlink = unlink
elif operation == "write":  # half a segment written under its temporary name, then the kill
    real_write_table = segments.pq.write_table
    def write_table(table, where, **kwargs):
        if pattern.search(str(where)):
            Path(where).write_bytes(b"PAR1" + b"half a segment")
            os._exit(9)
        real_write_table(table, where, **kwargs)
    segments.pq.write_table = write_table
sys.argv = ["slambench", *sys.argv[4:]]
from slambench.cli import entry_point
entry_point()
"""


def run_cli(*args: str, kill: tuple[str, str, int] | None = None) -> subprocess.CompletedProcess:
    operation, pattern, nth = kill or ("none", "^$", 0)
    command = [sys.executable, "-c", KILLER, operation, pattern, str(nth), *args]
    return subprocess.run(command, env=cli_env(), capture_output=True, text=True, timeout=300)


def tables(folder) -> tuple[pd.DataFrame, pd.DataFrame]:
    return pd.read_parquet(folder / "runs"), pd.read_parquet(folder / "generations")


def assert_same_folder(folder, reference) -> None:
    (runs, generations), (clean_runs, clean_generations) = tables(folder), tables(reference)
    assert runs["run_id"].is_unique and not generations.duplicated(["run_id", "generation"]).any()
    pd.testing.assert_frame_equal(comparable(runs, ["run_id"]), comparable(clean_runs, ["run_id"]))
    keys = ["run_id", "generation"]
    pd.testing.assert_frame_equal(comparable(generations, keys), comparable(clean_generations, keys))
    assert not list((folder / schema.PENDING_DIR).rglob("*.parquet")), "everything is compacted at the end"
    assert not [path for path in folder.rglob(".*.tmp")]


def assert_nothing_twice(folder) -> None:
    """What pandas sees right after the kill: each run at most once, and no generation row twice."""
    if (folder / "runs").is_dir() and any((folder / "runs").glob("*.parquet")):
        assert pd.read_parquet(folder / "runs")["run_id"].is_unique
    if (folder / "generations").is_dir() and any((folder / "generations").glob("*.parquet")):
        assert not pd.read_parquet(folder / "generations").duplicated(["run_id", "generation"]).any()


@pytest.fixture
def reference(make_grid, room):
    grid = make_grid(**GRID)
    completed = run_cli("run", str(grid), "--out", str(room / "clean"), "--workers", "1")
    assert completed.returncode == 0, completed.stderr
    assert len(ResultsFolder(room / "clean").segment_paths()) == 6
    return grid, room / "clean"


KILL_POINTS = {
    "generations segment published, not its runs segment": ("replace", r"/generations/segment-", 2),
    "runs segment published, pending files not removed": ("replace", r"/runs/segment-", 2),
    "pending files half removed": ("unlink", r"\.pending/runs/", 4),
    "half a segment written": ("write", r"runs/\.segment-", 2),
    "half a generations segment written": ("write", r"generations/\.segment-", 3),
}


@pytest.mark.parametrize("kill", KILL_POINTS.values(), ids=KILL_POINTS.keys())
def test_a_kill_while_compacting_then_a_rerun_gives_the_uninterrupted_folder(reference, room, kill):
    grid, clean = reference
    killed = room / "killed"
    assert run_cli("run", str(grid), "--out", str(killed), "--workers", "1", kill=kill).returncode == 9
    assert_nothing_twice(killed)
    stored = len(ResultsFolder(killed).run_statuses())
    assert 3 <= stored < 16
    again = run_cli("run", str(grid), "--out", str(killed), "--workers", "1")
    assert again.returncode == 0, again.stderr
    assert f"{16 - stored} runs done, {stored} skipped" in again.stdout
    assert_same_folder(killed, clean)


def test_a_kill_while_rewriting_a_segment_without_retried_runs(make_grid, room):
    grid = make_grid(**GRID, **ALGORITHMS_WITH_FAILURES)  # the failed runs are retried, each segment rewritten
    clean, killed = room / "clean", room / "killed"
    for folder in (clean, killed):
        assert run_cli("run", str(grid), "--out", str(folder), "--workers", "1").returncode == 1
    assert run_cli("run", str(grid), "--out", str(clean), "--workers", "1").returncode == 1
    # The second segment's runs file is replaced without its failed runs; the kill comes before its generations.
    killed_run = run_cli(
        "run", str(grid), "--out", str(killed), "--workers", "1", kill=("replace", r"/runs/segment-", 2)
    )
    assert killed_run.returncode == 9
    assert_nothing_twice(killed)
    assert run_cli("run", str(grid), "--out", str(killed), "--workers", "1").returncode == 1
    assert_same_folder(killed, clean)


def test_an_older_folder_is_read_then_compacted_even_when_killed_while_moving(reference, room):
    grid, clean = reference
    older = room / "older"
    assert run_cli("run", str(grid), "--out", str(older), "--workers", "1").returncode == 0
    write_older_layout(older)
    assert len(list((older / "runs").glob("*.parquet"))) == 16 and not ResultsFolder(older).segment_paths()
    status = run_cli("status", str(older))
    assert status.returncode == 0 and "16 runs: 16 done" in status.stdout
    killed = run_cli("run", str(grid), "--out", str(older), "--workers", "1", kill=("replace", r"\.pending/runs/", 5))
    assert killed.returncode == 9
    assert_nothing_twice(older)
    assert len(ResultsFolder(older).run_statuses()) == 16  # moved or not, every run is still stored
    again = run_cli("run", str(grid), "--out", str(older), "--workers", "1")
    assert again.returncode == 0 and "0 runs done, 16 skipped" in again.stdout, again.stdout + again.stderr
    assert "compacted the per-run files of an older slambench" in again.stdout
    assert [path.name for path in (older / "runs").iterdir()] == ["segment-999999999999.parquet"]
    assert_same_folder(older, clean)


def test_removing_runs_rewrites_only_the_segments_that_hold_them(reference, room):
    _, clean = reference
    folder = ResultsFolder(clean)
    before = {path: path.stat().st_mtime_ns for path in folder.segment_paths()}
    runs = folder.read_runs(["run_id"]).column("run_id").to_pylist()
    oldest = folder.segment_paths()[-1]  # of 3 runs (the newest holds the 16th alone)
    first = pd.read_parquet(oldest)["run_id"].tolist()
    folder.remove_runs(first[:1])
    assert [path for path in before if path.stat().st_mtime_ns != before[path]] == [oldest]
    assert set(pd.read_parquet(clean / "runs")["run_id"]) == set(runs) - set(first[:1])
    assert first[0] not in set(pd.read_parquet(clean / "generations")["run_id"])
    folder.remove_runs(first[1:])  # the whole segment: both files go
    assert len(folder.segment_paths()) == len(folder.segment_paths("generations")) == 5


def test_a_segment_missing_a_newer_column_reads_it_as_null(tmp_path):
    # Columns are only added to the schema: an older segment, without one, sorts after the newer and reads null.
    row = dict.fromkeys(schema.RUN_SCHEMA.names) | {"run_id": "new", "status": "ok", "outcome": "solved"}
    newest, no_generations = (
        pa.Table.from_pylist([row], schema=schema.RUN_SCHEMA),
        schema.GENERATION_SCHEMA.empty_table(),
    )
    folder = ResultsFolder(tmp_path)
    folder.add_segment(newest.set_column(0, "run_id", pa.array(["old"])), no_generations)
    (older,) = folder.segment_paths()
    pq.write_table(pq.read_table(older).drop_columns(["outcome"]), older)  # as a slambench before `outcome` wrote it
    folder.add_segment(newest, no_generations)
    readers = (
        pd.read_parquet(tmp_path / "runs"),
        folder.read_runs().to_pandas(),
        duckdb_table(tmp_path, "runs"),
    )
    for frame in readers:
        outcome = frame.set_index("run_id")["outcome"]
        assert outcome["new"] == "solved" and pd.isna(outcome["old"])


def duckdb_table(folder, table: str) -> pd.DataFrame:
    """The table as the README tells a DuckDB user to read it: a glob over the segments, union_by_name."""
    import duckdb

    glob = str(folder / table / "*.parquet")
    return duckdb.sql(f"SELECT * FROM read_parquet('{glob}', union_by_name = true)").df()


def test_duckdb_reads_the_runs_and_generations_with_a_glob_as_pandas_does(reference):
    _, folder = reference
    runs, generations = tables(folder)
    for table, frame, keys in (("runs", runs, ["run_id"]), ("generations", generations, ["run_id", "generation"])):
        seen = duckdb_table(folder, table)
        assert len(seen) == len(frame) and not seen.duplicated(keys).any()
        assert sorted(seen["run_id"]) == sorted(frame["run_id"])
    best = duckdb_table(folder, "runs").set_index("run_id")["best_error"].sort_index()
    pd.testing.assert_series_equal(best, runs.set_index("run_id")["best_error"].sort_index(), check_dtype=False)
