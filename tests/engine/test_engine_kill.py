"""Crash safety and concurrency of `slambench run`, with the real entry point in subprocesses."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from pathlib import Path

import pandas as pd
import pytest
from support.engine import comparable, slambench, wait_for

from slambench.store import atomic, schema
from slambench.store.folder import ResultsFolder

KILL_GRID = {"seeds": 4, "generations": 5, "algorithms": [{"name": "engine-walk", "params": {"delay_s": 0.02}}, "pso"]}
TOTAL = 1 * 2 * 2 * 4


def stored_count(folder: Path) -> int:
    return len(ResultsFolder(folder).run_statuses())


def tables(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    return pd.read_parquet(folder / "runs"), pd.read_parquet(folder / "generations")


def test_sigkill_then_rerun_gives_the_uninterrupted_results(make_grid, room):
    grid = str(make_grid(**KILL_GRID))
    killed, clean = room / "killed", room / "clean"
    process = slambench("run", grid, "--out", str(killed), "--workers", "2")
    wait_for(lambda: stored_count(killed) >= 3 or process.poll() is not None)
    os.killpg(process.pid, signal.SIGKILL)  # the parent and its workers, with no chance to clean up
    process.wait(timeout=30)
    interrupted = stored_count(killed)
    assert 3 <= interrupted < TOTAL, "the run finished before it could be killed"

    resumed = slambench("run", grid, "--out", str(killed), "--workers", "2")
    stdout, stderr = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, stderr
    assert f"{TOTAL - interrupted} runs done, {interrupted} skipped" in stdout
    reference = slambench("run", grid, "--out", str(clean), "--workers", "1")
    assert reference.wait(timeout=120) == 0

    (runs, generations), (clean_runs, clean_generations) = tables(killed), tables(clean)
    assert len(runs) == TOTAL and runs["run_id"].is_unique
    assert not generations.duplicated(["run_id", "generation"]).any()
    assert len(generations) == len(clean_generations) == TOTAL * 5
    pd.testing.assert_frame_equal(comparable(runs, ["run_id"]), comparable(clean_runs, ["run_id"]))
    pd.testing.assert_frame_equal(
        comparable(generations, ["run_id", "generation"]), comparable(clean_generations, ["run_id", "generation"])
    )
    assert [path for path in killed.rglob("*") if path.name.endswith(atomic.TEMPORARY_SUFFIX)] == []


def test_a_second_run_on_a_busy_folder_exits_2_naming_the_holder(make_grid, room):
    gate = room / "gate"
    grid = str(
        make_grid(seeds=2, problems=["local"], algorithms=[{"name": "engine-gate", "params": {"gate": str(gate)}}])
    )
    out = room / "out"
    first = slambench("run", grid, "--out", str(out))
    try:
        wait_for(lambda: (out / schema.GRID_FILE).is_file())  # written under the lock
        snapshot = {path: path.stat().st_mtime_ns for path in out.rglob("*")}
        second = slambench("run", grid, "--out", str(out))
        stdout, stderr = second.communicate(timeout=60)
        assert second.returncode == 2 and stdout == ""
        assert stderr.count("\n") == 1 and "in use by another slambench run" in stderr
        assert f"pid {first.pid} on " in stderr
        assert {path: path.stat().st_mtime_ns for path in out.rglob("*")} == snapshot
        status = slambench("status", str(out))
        assert f"pid {first.pid}" in status.communicate(timeout=60)[0]
    finally:
        gate.touch()
    assert first.wait(timeout=60) == 0
    assert len(pd.read_parquet(out / "runs")) == 2


def test_a_worker_that_dies_loses_its_runs_not_the_stored_ones(make_grid, room):
    grid = str(make_grid(seeds=2, problems=["local"], algorithms=["engine-walk", "engine-crash"]))
    out = room / "out"
    process = slambench("run", grid, "--out", str(out), "--workers", "2")
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 1, stderr
    assert "did not finish (BrokenProcessPool" in stdout and "rerun to complete them" in stdout
    runs = pd.read_parquet(out / "runs") if stored_count(out) else pd.DataFrame(columns=["algorithm", "status"])
    assert set(runs["status"]) <= {"ok"} and "engine-crash" not in set(runs["algorithm"])  # no made-up rows


def children(pid: int) -> list[int]:
    """The live child processes of `pid` (Linux /proc)."""
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        with contextlib.suppress(OSError):
            found += [int(child) for child in (task / "children").read_text().split()]
    return found


def alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="worker processes are found in /proc")
def test_workers_exit_when_their_parent_alone_is_killed(make_grid, room):
    # `kill -9 PID` or the out-of-memory killer hits the parent only; its workers must not live on as orphans.
    gate = room / "gate"  # never opened: the workers stay busy until they are stopped
    grid = str(make_grid(seeds=4, algorithms=[{"name": "engine-gate", "params": {"gate": str(gate)}}]))
    process = slambench("run", grid, "--out", str(room / "out"), "--workers", "2")
    workers: list[int] = []
    try:
        wait_for(lambda: len(children(process.pid)) == 2)
        workers = children(process.pid)
        os.kill(process.pid, signal.SIGKILL)
        process.wait(timeout=30)
        wait_for(lambda: not any(alive(worker) for worker in workers), timeout=30)
        assert len(workers) == 2 and not any(alive(worker) for worker in workers)
    finally:
        gate.touch()
        for worker in workers:
            with contextlib.suppress(ProcessLookupError):
                os.kill(worker, signal.SIGKILL)
