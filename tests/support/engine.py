"""The engine tests' small room, grid files and test-double plugin, and their fixtures (room, make_grid, doubles).

Runs fill results folders in the engine, store, answers and report tests alike, so the helpers and fixtures live
here, named in tests/conftest.py's pytest_plugins; subprocesses find the doubles through cli_env's PYTHONPATH.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

TESTS = Path(__file__).resolve().parents[1]  # the folder that holds the support package: on every test's path


PLUGIN = "support.engine_doubles"


DOUBLES = (
    "engine-walk",
    "engine-fail",
    "engine-gate",
    "engine-crash",
    "prior-centre",
    "truth-reader",
)  # engine_doubles registers them


TRUTH = np.array([3.0, 2.5, 0.4])


def write_room(folder: Path) -> tuple[Path, Path]:
    """A 10 x 8 m room with a wall in the middle (points), and a scan of it from TRUTH (paper text format)."""
    t = np.linspace(0.0, 1.0, 60)
    walls = np.concatenate(
        [
            np.c_[10 * t, 0 * t],
            np.c_[10 * t, 0 * t + 8],
            np.c_[0 * t, 8 * t],
            np.c_[0 * t + 10, 8 * t],
            np.c_[4 + 2 * t, 0 * t + 4],
        ]
    )
    map_path, scan_path = folder / "room.txt", folder / "room-scan.txt"
    np.savetxt(map_path, walls, delimiter=", ")
    c, s = np.cos(TRUTH[2]), np.sin(TRUTH[2])
    scan = (walls[::3] - TRUTH[:2]) @ np.array([[c, -s], [s, c]])  # R(alpha)^T (p - t): the robot frame
    lines = [f"{TRUTH[0]}, {TRUTH[1]}, {TRUTH[2]}", str(len(scan))] + [f"{x!r}, {y!r}" for x, y in scan.tolist()]
    scan_path.write_text("\n".join(lines) + "\n")
    return map_path, scan_path


def grid_data(**overrides) -> dict:
    """A small valid grid on the room (paths relative to the grid file), with `overrides` applied."""
    data = {
        "name": "room",
        "seeds": 2,
        "generations": 4,
        "population": 6,
        "objective": "exact",
        "maps": [{"name": "room", "map": "room.txt", "scan": "room-scan.txt"}],
        "problems": ["local", "global"],
        "algorithms": ["engine-walk", {"name": "engine-walk", "label": "walk-slow", "params": {"delay_s": 0.0001}}],
    }
    data.update(overrides)
    return data


def cli_env() -> dict[str, str]:
    """The environment of a `python -m slambench.cli` subprocess that can import the doubles."""
    env = dict(os.environ)
    env["SLAMBENCH_PLUGINS"] = PLUGIN
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS), env.get("PYTHONPATH")]))
    return env


def slambench(*args: str, cwd: Path | None = None, **popen) -> subprocess.Popen:
    """Start `python -m slambench.cli ARGS` (the real entry point, in a new session so it can be killed whole)."""
    return subprocess.Popen(
        [sys.executable, "-m", "slambench.cli", *args],
        cwd=cwd,
        env=cli_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        **popen,
    )


def comparable(frame, keys):
    """A table without its timing columns, sorted, for equality between runs of the same grid."""
    from slambench.store.schema import TIMING_COLUMNS

    return frame.drop(columns=[c for c in TIMING_COLUMNS if c in frame]).sort_values(keys).reset_index(drop=True)


def wait_for(condition, timeout: float = 60.0) -> None:
    """Poll `condition` until it holds; fail the test after `timeout` seconds."""
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def write_older_layout(folder: Path) -> None:
    """Turn a results folder into the layout of slambench before segments: one file per run in runs/ and one per
    ok run in generations/ (encoded as that version did), no segments, nothing pending."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from slambench.store import schema
    from slambench.store.folder import ResultsFolder

    results = ResultsFolder(folder)
    runs, generations = results.read_runs(), results.read_generations()
    for path in [*results.segment_paths(schema.RUNS_DIR), *results.segment_paths(schema.GENERATIONS_DIR)]:
        path.unlink()
    options = {"use_dictionary": False, "write_statistics": False}
    for index in range(runs.num_rows):
        row = runs.slice(index, 1)
        run_id = row.column("run_id")[0].as_py()
        pq.write_table(row, folder / schema.RUNS_DIR / f"{run_id}.parquet", **options)
        own = generations.filter(pc.equal(generations.column("run_id"), run_id))
        if own.num_rows:
            pq.write_table(own, folder / schema.GENERATIONS_DIR / f"{run_id}.parquet", **options)


@pytest.fixture
def room(tmp_path: Path) -> Path:
    """tmp_path with the room's map and scan in it."""
    write_room(tmp_path)
    return tmp_path


@pytest.fixture
def make_grid(room: Path):
    """make_grid(**overrides) -> path of a grid file beside the room's files."""

    def make(filename: str = "grid.yaml", **overrides) -> Path:
        path = room / filename
        path.write_text(yaml.safe_dump(grid_data(**overrides), sort_keys=False))
        return path

    return make


@pytest.fixture
def doubles(monkeypatch: pytest.MonkeyPatch):
    """The test doubles registered here and, through SLAMBENCH_PLUGINS, in every worker; removed afterwards."""
    from slambench.algorithms import base

    monkeypatch.setenv("SLAMBENCH_PLUGINS", PLUGIN)
    monkeypatch.syspath_prepend(str(TESTS))
    yield
    for name in DOUBLES:
        base.unregister(name)
    sys.modules.pop(PLUGIN, None)


class FakeClock:
    """A CPU clock that advances `tick` seconds every time it is read: a step (read at its start and end)
    costs one tick, and so does setup."""

    def __init__(self, tick: float) -> None:
        self.now, self.tick = 0.0, tick

    def __call__(self) -> float:
        self.now += self.tick
        return self.now


@pytest.fixture
def fake_clock(monkeypatch):
    """The runs' CPU clock replaced by a FakeClock of 0.25 s a reading."""
    from slambench.engine import cpu_time

    clock = FakeClock(0.25)
    monkeypatch.setattr(cpu_time, "cpu_clock", lambda: clock)
    return clock
