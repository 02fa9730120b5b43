"""timeout_s: a run past it is stored as failed "timed out after N s", and the grid goes on, wherever it runs."""

from __future__ import annotations

import threading
import time

import pandas as pd
import pytest

from slambench.engine.config import expand, load_grid
from slambench.engine.one_run import run_one
from slambench.engine.runner import run_grid

STUCK = {"name": "engine-walk", "label": "stuck", "params": {"delay_s": 30.0}}  # one step that does not return soon
CRAWL = {"name": "engine-walk", "label": "crawl", "params": {"delay_s": 0.1}}  # steps that return, 5 s in all


def timed_grid(make_grid, algorithm):
    return load_grid(
        make_grid(timeout_s=0.3, generations=50, problems=["local"], algorithms=["engine-walk", algorithm])
    )


def assert_timed_out_and_the_rest_ok(folder, label: str) -> None:
    runs = pd.read_parquet(folder / "runs").set_index("algorithm")
    assert set(runs.loc[label, "status"]) == {"failed"}
    assert set(runs.loc[label, "message"]) == {"timed out after 0.3 s"}
    assert set(runs.loc["engine-walk", "status"]) == {"ok"}


@pytest.mark.parametrize("workers", [1, 2], ids=["in-process", "pool"])
def test_a_step_that_never_returns_is_stopped_at_the_deadline(make_grid, doubles, tmp_path, workers):
    started = time.monotonic()
    outcome = run_grid(timed_grid(make_grid, STUCK), tmp_path / "out", workers=workers)
    assert time.monotonic() - started < 10  # not 2 x 30 s: the alarm interrupted the sleeping step
    assert (outcome.ok, len(outcome.failed), outcome.exit_code) == (2, 2, 1)
    assert_timed_out_and_the_rest_ok(tmp_path / "out", "stuck")


def test_outside_the_main_thread_the_deadline_is_checked_between_steps(make_grid, doubles):
    spec = next(spec for spec in expand(timed_grid(make_grid, CRAWL)) if spec.label == "crawl")
    results = []
    worker = threading.Thread(target=lambda: results.append(run_one(spec)))  # no signals here: as on Dask
    worker.start()
    worker.join(timeout=10)
    (result,) = results
    assert result.run["status"] == "failed" and result.run["message"] == "timed out after 0.3 s"
    assert 0.3 < result.run["elapsed_s"] < 1.0  # stopped after the step that crossed the deadline


def test_a_run_within_its_timeout_is_unchanged(make_grid, doubles):
    (spec, *_) = expand(load_grid(make_grid(timeout_s=60, problems=["local"], algorithms=["engine-walk"])))
    (plain, *_) = expand(load_grid(make_grid(problems=["local"], algorithms=["engine-walk"])))
    timed, untimed = run_one(spec), run_one(plain)
    assert timed.ok and timed.generations.drop_columns(["run_id", "elapsed_s", "cpu_s"]).equals(
        untimed.generations.drop_columns(["run_id", "elapsed_s", "cpu_s"])
    )
