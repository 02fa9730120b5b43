"""`slambench run --scheduler`: the grid on a Dask cluster (a LocalCluster of 2 processes started here)."""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
from pathlib import Path

import pandas as pd
import pytest
from support.engine import TESTS, comparable, slambench, wait_for
from typer.testing import CliRunner

from slambench.cli import app
from slambench.engine.executors.dask import CONNECT_TIMEOUT_S
from slambench.engine.grid_file import load_grid
from slambench.engine.runner import run_grid
from slambench.store.folder import ResultsFolder

distributed = pytest.importorskip("distributed")

SLOW_WALK = {"name": "engine-walk", "label": "walk-slow", "params": {"delay_s": 0.02}}
SLOWER_WALK = {"name": "engine-walk", "label": "walk-slower", "params": {"delay_s": 0.03}}


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 worker processes (one thread each) that can import the test doubles, and a client."""
    with pytest.MonkeyPatch.context() as patch:  # the workers are spawned: they see PYTHONPATH, not our sys.path
        patch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")])))
        local = distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=":0", silence_logs=logging.ERROR
        )
    client = distributed.Client(local, set_as_default=False)
    yield local, client
    client.close()
    local.close()


def tables(folder: Path) -> dict[str, pd.DataFrame]:
    keys = {"runs": ["run_id"], "generations": ["run_id", "generation"]}
    return {name: comparable(pd.read_parquet(folder / name), key) for name, key in keys.items()}


def assert_same_tables(one: Path, two: Path) -> None:
    for name, table in tables(one).items():
        assert len(table) > 0
        pd.testing.assert_frame_equal(table, tables(two)[name])


def test_a_grid_on_dask_equals_the_pool(cluster, make_grid, doubles, tmp_path):
    grid = load_grid(make_grid(seeds=3, algorithms=["engine-walk", SLOW_WALK, "engine-fail"]))
    on_dask = run_grid(grid, tmp_path / "dask", scheduler=cluster[0].scheduler_address)
    assert (on_dask.ok, len(on_dask.failed), on_dask.lost, on_dask.exit_code) == (12, 6, [], 1)
    pooled = run_grid(grid, tmp_path / "pool", workers=2)
    assert (pooled.ok, len(pooled.failed)) == (12, 6)
    assert_same_tables(tmp_path / "dask", tmp_path / "pool")
    again = run_grid(grid, tmp_path / "dask", scheduler=cluster[0].scheduler_address)  # resume: failed ones retried
    assert (again.skipped, again.ok, len(again.failed)) == (12, 0, 6)


class KillAWorker:
    """A progress display that kills one worker process of the cluster when the first result is stored."""

    def __init__(self, client) -> None:
        self.client = client
        self.killed: int | None = None
        self.stored: list[str] = []

    def start(self, total: int, skipped: int) -> None:
        pass

    def advance(self, spec, run) -> None:
        self.stored.append(spec.run_id)
        if self.killed is None:
            self.killed = sorted(self.client.run(os.getpid).values())[0]
            os.kill(self.killed, signal.SIGKILL)

    def stop(self) -> None:
        pass


def test_a_worker_killed_mid_grid_and_the_grid_completes_each_run_stored_once(cluster, make_grid, doubles, tmp_path):
    local, client = cluster
    grid = load_grid(make_grid(seeds=5, algorithms=[SLOW_WALK, SLOWER_WALK]))
    killer = KillAWorker(client)
    outcome = run_grid(grid, tmp_path / "out", scheduler=local.scheduler_address, progress=killer)
    assert killer.killed is not None, "no worker was killed"
    assert (outcome.ok, outcome.failed, outcome.lost) == (20, [], []), outcome.lost_reason
    assert len(killer.stored) == 20 and len(set(killer.stored)) == 20  # each run stored once
    runs = pd.read_parquet(tmp_path / "out" / "runs")
    assert len(runs) == 20 and runs["run_id"].is_unique and set(runs["status"]) == {"ok"}
    client.wait_for_workers(2, timeout=120)  # the nanny restarted it, for the next tests (a hang guard)
    assert killer.killed not in client.run(os.getpid).values()
    run_grid(grid, tmp_path / "pool", workers=2)
    assert_same_tables(tmp_path / "out", tmp_path / "pool")


def test_the_client_killed_mid_grid_then_a_rerun_completes_it(cluster, make_grid, room):
    total = 1 * 2 * 2 * 4
    grid = str(make_grid(seeds=4, generations=10, algorithms=[SLOW_WALK, SLOWER_WALK]))
    killed, clean = room / "killed", room / "clean"
    process = slambench("run", grid, "--out", str(killed), "--scheduler", cluster[0].scheduler_address)
    wait_for(lambda: len(ResultsFolder(killed).run_statuses()) >= 2 or process.poll() is not None)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    interrupted = len(ResultsFolder(killed).run_statuses())
    assert 2 <= interrupted < total, "the run finished before it could be killed"
    resumed = slambench("run", grid, "--out", str(killed), "--scheduler", cluster[0].scheduler_address)
    stdout, stderr = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, stderr
    assert f"{total - interrupted} runs done, {interrupted} skipped" in stdout
    assert slambench("run", grid, "--out", str(clean), "--workers", "1").wait(timeout=120) == 0
    assert_same_tables(killed, clean)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_a_scheduler_that_does_not_answer_is_one_line_exit_2_in_bounded_time(make_grid, room):
    address = f"tcp://127.0.0.1:{free_port()}"
    process = slambench("run", str(make_grid()), "--out", str(room / "out"), "--scheduler", address)
    # It gives up after its connect timeout (a few seconds); the bound here only catches one that never does.
    stdout, stderr = process.communicate(timeout=300)
    assert process.returncode == 2 and stdout == ""
    assert stderr.count("\n") == 1 and stderr.startswith(f"slambench: error: --scheduler {address}: no Dask scheduler")
    assert f"answered within {CONNECT_TIMEOUT_S} s" in stderr
    assert not (room / "out").exists()


def test_local_n_starts_and_stops_its_own_cluster_quietly(make_grid, room):
    process = slambench("run", str(make_grid()), "--out", str(room / "out"), "--scheduler", "local:2", "--quiet")
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    assert stdout == f"{room / 'out'}: 8 runs done, 0 skipped (already stored), 0 failed of 8\n" and stderr == ""
    assert len(pd.read_parquet(room / "out" / "runs")) == 8


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--scheduler", "local:0"], "--scheduler local:0: local:N needs a number of worker processes N >= 1"),
        (["--scheduler", "local:two"], "--scheduler local:two: local:N needs a number"),
        (["--scheduler", "local:2", "--workers", "2"], "give --workers (local processes) or --scheduler"),
        (["--scheduler", "host"], "--scheduler host: not a Dask scheduler address such as tcp://host:8786, or local:N"),
    ],
)
def test_bad_scheduler_options_are_one_line_exit_2(args, message, make_grid, room, doubles):
    result = CliRunner().invoke(app, ["run", str(make_grid()), "--out", str(room / "out"), *args])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1 and message in result.stderr
    assert not (room / "out").exists()


def test_without_dask_installed_scheduler_says_what_to_install(make_grid, room, doubles, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` now raises ImportError
    monkeypatch.delitem(sys.modules, "slambench.engine.executors.dask", raising=False)
    result = CliRunner().invoke(app, ["run", str(make_grid()), "--out", str(room / "out"), "--scheduler", "local:2"])
    assert result.exit_code == 2 and result.stderr.count("\n") == 1
    assert 'pip install "slambench[dask]"' in result.stderr and "distributed" in result.stderr
    assert not (room / "out").exists()


def test_timeout_on_dask_stops_the_run_between_steps(cluster, make_grid, doubles, tmp_path):
    # The plain runs' 20 cheap generations end well inside the limit at any load; the crawl's 20 steps of 0.25 s
    # cannot: it is stopped after the step that crosses 1 s, long before the 5 s its steps sleep in all.
    delay_s, generations = 0.25, 20
    crawl = {"name": "engine-walk", "label": "crawl", "params": {"delay_s": delay_s}}
    grid = load_grid(
        make_grid(timeout_s=1.0, generations=generations, problems=["local"], algorithms=["engine-walk", crawl])
    )
    outcome = run_grid(grid, tmp_path / "out", scheduler=cluster[0].scheduler_address)
    assert (outcome.ok, len(outcome.failed)) == (2, 2)
    runs = pd.read_parquet(tmp_path / "out" / "runs").set_index("algorithm")
    assert set(runs.loc["crawl", "message"]) == {"timed out after 1 s"}
    assert set(runs.loc["engine-walk", "status"]) == {"ok"}
    assert ((runs.loc["crawl", "elapsed_s"] > 1.0) & (runs.loc["crawl", "elapsed_s"] < generations * delay_s)).all()
