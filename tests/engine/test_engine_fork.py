"""Workers forked by `slambench run` share nothing with the folder's lock (Linux: they are forked)."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from pathlib import Path

import pytest
from support.engine import slambench, wait_for

from slambench.store import lock, schema

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")


def children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue  # exited meanwhile
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def open_files(pid: int) -> set[str]:
    folder = Path(f"/proc/{pid}/fd")
    names = set()
    for fd in folder.iterdir():
        try:
            names.add(os.readlink(fd))
        except OSError:
            continue
    return names


def test_forked_workers_never_hold_the_lock_and_it_dies_with_the_parent(make_grid, room):
    gate = room / "gate"
    grid = make_grid(seeds=4, problems=["local"], algorithms=[{"name": "engine-gate", "params": {"gate": str(gate)}}])
    out = room / "out"
    parent = slambench("run", str(grid), "--out", str(out), "--workers", "2")
    try:
        wait_for(lambda: (out / schema.GRID_FILE).is_file() and len(children(parent.pid)) >= 2)
        workers = children(parent.pid)
        assert len(workers) >= 2
        lock_path = str((out / schema.LOCK_FILE).resolve())
        assert lock_path in open_files(parent.pid)
        # A child is in /proc a moment before its at-fork handler has closed the inherited descriptor.
        wait_for(lambda: all(lock_path not in open_files(worker) for worker in workers))
        assert all(lock_path not in open_files(worker) for worker in workers)
        assert lock.FolderLock(out).is_held()

        # The parent alone: the lock is released at once, whatever its workers do (they are told to stop too).
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=30)
        assert not lock.FolderLock(out).is_held()
        with lock.FolderLock(out):  # a new run could take the folder over at once
            pass
    finally:
        gate.touch()
        with contextlib.suppress(ProcessLookupError):  # the workers may be gone already
            os.killpg(parent.pid, signal.SIGKILL)
        parent.communicate(timeout=30)


@pytest.mark.parametrize("method", ["forkserver", "spawn"])
def test_clean_workers_import_the_plugins_and_give_the_same_tables(make_grid, doubles, tmp_path, monkeypatch, method):
    import multiprocessing

    import pandas as pd
    from support.engine import comparable

    from slambench.engine import runner
    from slambench.engine.executors import pool
    from slambench.engine.grid_file import load_grid

    grid = load_grid(make_grid(problems=["local"], algorithms=["engine-walk", "engine-fail"]))
    runner.run_grid(grid, tmp_path / "one", workers=1)
    monkeypatch.setattr(pool, "pool_context", lambda: multiprocessing.get_context(method))
    outcome = runner.run_grid(grid, tmp_path / "two", workers=2)
    assert (outcome.ok, len(outcome.failed), outcome.lost) == (2, 2, [])  # engine-* exist only through the plugin
    for name, keys in (("runs", ["run_id"]), ("generations", ["run_id", "generation"])):
        pd.testing.assert_frame_equal(
            comparable(pd.read_parquet(tmp_path / "one" / name), keys),
            comparable(pd.read_parquet(tmp_path / "two" / name), keys),
        )


@pytest.mark.parametrize(("count", "workers"), [(1, 2), (7, 2), (200, 2), (1000, 2), (50, 3)])
def test_batches_cover_the_runs_in_order_and_shrink_to_single_runs(count, workers):
    from slambench.engine.executors.pool import MAX_BATCH, batches

    specs = list(range(count))
    split = batches(specs, workers)
    assert [spec for batch in split for spec in batch] == specs
    sizes = [len(batch) for batch in split]
    assert max(sizes) <= MAX_BATCH and sizes == sorted(sizes, reverse=True) and sizes[-1] == 1


def test_beyond_preload_keys_the_workers_prepare_the_problems_with_the_same_tables(
    make_grid, doubles, room, tmp_path, monkeypatch
):
    import multiprocessing

    import pandas as pd
    from support.engine import comparable

    from slambench.engine import runner
    from slambench.engine.executors import pool
    from slambench.engine.grid_file import load_grid

    maps = [{"name": f"room{i}", "map": "room.txt", "scan": "room-scan.txt", "start": [3.0, 2.5 + i / 10, 0.4]}
            for i in range(3)]  # fmt: skip
    grid = load_grid(make_grid(maps=maps, seeds=1))
    from slambench.search.problem import PROBLEMS

    monkeypatch.setattr(pool, "PRELOAD_KEYS", 2)  # 6 (map, problem) pairs: the parent loads one, the workers five
    # Forked even if an earlier test left an idle thread behind (distributed's offload thread does).
    monkeypatch.setattr(pool, "pool_context", lambda: multiprocessing.get_context("fork"))
    PROBLEMS.clear()
    outcome = runner.run_grid(grid, tmp_path / "pool", workers=2)
    assert outcome.ok == 12 and len(PROBLEMS) == 1
    runner.run_grid(grid, tmp_path / "one", workers=1)
    for name, keys in (("runs", ["run_id"]), ("generations", ["run_id", "generation"])):
        pd.testing.assert_frame_equal(
            comparable(pd.read_parquet(tmp_path / "one" / name), keys),
            comparable(pd.read_parquet(tmp_path / "pool" / name), keys),
        )
