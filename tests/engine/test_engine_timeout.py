"""timeout_s: a run past it is stored as failed "timed out after N s", and the grid goes on, wherever it runs.

No assertion bounds how long the machine took: a run that is stopped is told by its status and message, and
by a run row's elapsed_s against the least a run that ignored the deadline would have spent (its steps sleep).
The deadline between steps is checked on a fake wall clock that only a step's sleep advances.
"""

from __future__ import annotations

import math
import sys
import threading
from types import SimpleNamespace

import pandas as pd
import pytest

from slambench.engine import one_run
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.one_run import run_one
from slambench.engine.runner import run_grid

STUCK_S = 30.0  # one step of the stuck method: far past the deadline, so a run that is not interrupted shows it
STUCK = {"name": "engine-walk", "label": "stuck", "params": {"delay_s": STUCK_S}}


def assert_timed_out_and_the_rest_ok(folder, label: str, timeout_s: float) -> pd.DataFrame:
    runs = pd.read_parquet(folder / "runs").set_index("algorithm")
    assert set(runs.loc[label, "status"]) == {"failed"}
    assert set(runs.loc[label, "message"]) == {f"timed out after {timeout_s:g} s"}
    assert set(runs.loc[label, "stop"]) == {"timeout"}
    assert set(runs.loc["engine-walk", "status"]) == {"ok"}
    return runs.loc[label]


@pytest.mark.parametrize("workers", [1, 2], ids=["in-process", "pool"])
def test_a_step_that_never_returns_is_stopped_at_the_deadline(make_grid, doubles, tmp_path, workers):
    # Two cheap generations for the plain runs: at any load they end well inside the half second the limit gives them.
    grid = make_grid(timeout_s=0.5, generations=2, problems=["local"], algorithms=["engine-walk", STUCK])
    outcome = run_grid(load_grid(grid), tmp_path / "out", workers=workers)
    assert (outcome.ok, len(outcome.failed), outcome.exit_code) == (2, 2, 1)
    stuck = assert_timed_out_and_the_rest_ok(tmp_path / "out", "stuck", 0.5)
    # The alarm interrupted the sleeping step: past the deadline, short of the step's own end.
    assert ((stuck["elapsed_s"] >= 0.5) & (stuck["elapsed_s"] < STUCK_S)).all()


class FakeWallClock:
    """Wall time for one_run and the test doubles: it stands still but for the doubles' sleeps, which it skips."""

    def __init__(self) -> None:
        self.now = 0.0

    def sleep(self, seconds: float) -> None:
        self.now += seconds

    def time_module(self) -> SimpleNamespace:
        return SimpleNamespace(perf_counter=lambda: self.now, monotonic=lambda: self.now, sleep=self.sleep)


def test_outside_the_main_thread_the_deadline_is_checked_between_steps(make_grid, doubles, monkeypatch):
    crawl = {"name": "engine-walk", "label": "crawl", "params": {"delay_s": 0.125}}  # exact in binary
    grid = make_grid(timeout_s=0.3, generations=50, problems=["local"], algorithms=[crawl])
    (spec, *_) = expand(load_grid(grid))  # imports the doubles' plugin
    clock = FakeWallClock()
    monkeypatch.setattr(one_run, "time", clock.time_module())
    monkeypatch.setattr(sys.modules["support.engine_doubles"], "time", clock.time_module())
    results = []
    worker = threading.Thread(target=lambda: results.append(run_one(spec)))  # no signals here: as on Dask
    worker.start()
    worker.join()
    (result,) = results
    assert result.run["status"] == "failed" and result.run["message"] == "timed out after 0.3 s"
    # Steps end at 0.125, 0.25, 0.375 s: stopped after the third, the first to cross the deadline.
    assert result.run["elapsed_s"] == 0.375
    # Its three generations are kept, and what they reached: the run row's hits come from them.
    generations = result.generations.to_pandas()
    assert generations["generation"].tolist() == [1, 2, 3] and result.run["generations_run"] == 3
    assert result.run["evaluations"] == generations["evaluations"].iloc[-1] and result.run["success"] is False
    from slambench.store.targets import hit_columns

    column = hit_columns("success").evaluations
    met = generations[
        (generations["translation_error_m"] <= 0.2) & (generations["rotation_error_rad"] <= math.radians(2))
    ]
    expected = None if met.empty else int(met["evaluations"].iloc[0])
    assert result.run[column] == expected


def test_a_run_within_its_timeout_is_unchanged(make_grid, doubles):
    (spec, *_) = expand(load_grid(make_grid(timeout_s=60, problems=["local"], algorithms=["engine-walk"])))
    (plain, *_) = expand(load_grid(make_grid(problems=["local"], algorithms=["engine-walk"])))
    timed, untimed = run_one(spec), run_one(plain)
    assert timed.ok and timed.generations.drop_columns(["run_id", "elapsed_s", "cpu_s"]).equals(
        untimed.generations.drop_columns(["run_id", "elapsed_s", "cpu_s"])
    )
