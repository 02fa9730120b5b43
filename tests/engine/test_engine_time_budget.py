"""Time as a budget: cpu_s and setup_s in the rows, `time_budget_s` in a grid, the clock of each executor.

No timed assertions: the stopping rule is tested on a fake CPU clock that advances a fixed step per reading.
"""

from __future__ import annotations

import re
import threading
import time

import numpy as np
import pytest
from support.engine import FakeClock

from slambench.engine.cpu_time import SearchClock, cpu_clock
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.one_run import run_one
from slambench.engine.runner import long_step_notes
from slambench.errors import InputError


def test_the_clock_is_the_processs_in_the_main_thread_and_the_threads_elsewhere():
    assert cpu_clock() is time.process_time  # a pool worker or --workers 1: one run per process
    found = []
    worker = threading.Thread(target=lambda: found.append(cpu_clock()))  # a Dask worker thread
    worker.start()
    worker.join()
    assert found == [time.thread_time]


def test_search_clock_counts_setup_and_steps_apart():
    clock = SearchClock(FakeClock(0.5))
    with clock.setup():
        pass
    for _ in range(3):
        with clock.step():
            pass
    assert (clock.setup_s, clock.search_s) == (0.5, 1.5)


def test_rows_carry_cpu_s_and_setup_s(make_grid, doubles, fake_clock):
    (spec, *_) = expand(load_grid(make_grid(problems=["local"], algorithms=["engine-walk"], generations=3)))
    result = run_one(spec)
    assert result.ok
    assert result.generations.column("cpu_s").to_pylist() == [0.25, 0.5, 0.75]  # cumulative, one tick a step
    assert (result.run["cpu_s"], result.run["setup_s"], result.run["time_budget_s"]) == (0.75, 0.25, None)


def test_a_time_budget_stops_after_the_generation_that_crosses_it(make_grid, doubles, fake_clock):
    grid = load_grid(make_grid(generations=None, time_budget_s=1.1, problems=["local"], algorithms=["engine-walk"]))
    (spec, *_) = expand(grid)
    assert (spec.generations, spec.budget, spec.time_budget_s) == (None, None, 1.1)
    result = run_one(spec)
    assert result.ok and result.run["time_budget_s"] == 1.1
    # 4 steps reach 1.0 s, the 5th crosses 1.1 s: the run stops after it, setup's tick not counted.
    assert result.generations.column("cpu_s").to_pylist() == [0.25, 0.5, 0.75, 1.0, 1.25]
    assert (result.run["generations_run"], result.run["cpu_s"], result.run["setup_s"]) == (5, 1.25, 0.25)
    assert result.run["generations"] is None


@pytest.mark.parametrize(("length", "runs"), [({"generations": 3}, 3), ({"budget": 12}, 2)])
def test_with_generations_or_a_budget_the_first_limit_reached_ends_the_run(
    make_grid, doubles, fake_clock, length, runs
):
    overrides = {"generations": None, **length, "population": 6, "problems": ["local"], "algorithms": ["engine-walk"]}
    (limited, *_) = expand(load_grid(make_grid(time_budget_s=100.0, **overrides)))
    assert run_one(limited).run["generations_run"] == runs  # the time budget is far
    (timed, *_) = expand(load_grid(make_grid(time_budget_s=0.5, **overrides)))
    assert run_one(timed).run["generations_run"] == 2  # 0.5 s: two steps, whatever the length allows


def test_a_time_budgeted_run_is_a_prefix_of_the_run_without_it(make_grid, doubles):
    """The real clock: wherever the budget stops it, the run is the same computation (same stream)."""
    common = {"problems": ["local"], "algorithms": ["engine-walk"]}
    (timed, *_) = expand(load_grid(make_grid(generations=40, time_budget_s=1e-9, **common)))
    (plain, *_) = expand(load_grid(make_grid(generations=40, **common)))
    assert timed.stream_key == plain.stream_key and timed.run_id != plain.run_id
    first, whole = run_one(timed), run_one(plain)
    cpu = first.generations.column("cpu_s").to_pylist()
    assert cpu[-1] >= 1e-9 and all(value < 1e-9 for value in cpu[:-1])  # stopped at the crossing step
    count = first.generations.num_rows
    drop = ["run_id", "elapsed_s", "cpu_s"]
    assert first.generations.drop_columns(drop).equals(whole.generations.drop_columns(drop).slice(0, count))


def test_time_budget_enters_the_run_id_only_when_set(make_grid, doubles, room):
    plain = expand(load_grid(make_grid()))
    again = load_grid(make_grid())
    assert "time_budget_s" not in again.resolved()  # grid.yaml of grids without it is as before
    timed = expand(load_grid(make_grid(time_budget_s=2.0)))
    other = expand(load_grid(make_grid(time_budget_s=3.0)))
    assert [s.stream_key for s in timed] == [s.stream_key for s in plain]  # no method plans with it
    assert {s.run_id for s in timed}.isdisjoint(s.run_id for s in plain)
    assert {s.run_id for s in timed}.isdisjoint(s.run_id for s in other)
    # Its grid.yaml (time budget alone) loads again as the same runs.
    alone = load_grid(make_grid(generations=None, time_budget_s=2.0))
    stored = room / "stored.yaml"
    stored.write_text(alone.to_yaml())
    assert [s.run_id for s in expand(load_grid(stored))] == [s.run_id for s in expand(alone)]


@pytest.mark.parametrize("value", [0, -1.5, ".inf", "soon"])
def test_a_bad_time_budget_is_one_line_naming_the_file_and_key(make_grid, doubles, value):
    path = make_grid(time_budget_s=float("inf") if value == ".inf" else value)
    with pytest.raises(InputError) as caught:
        load_grid(path)
    assert caught.value.key == "time_budget_s" and str(caught.value.source) == str(path)
    assert caught.value.exit_code == 2 and "\n" not in str(caught.value)
    assert re.match(rf"{re.escape(str(path))}:\d+: time_budget_s: ", str(caught.value))


def test_no_length_at_all_names_the_three_keys(make_grid, doubles):
    with pytest.raises(InputError, match="time_budget_s") as caught:
        load_grid(make_grid(generations=None))
    assert caught.value.key == "generations"


def test_a_long_step_method_is_named_in_a_note_under_a_time_budget(make_grid, doubles, monkeypatch):
    from slambench.algorithms.base import algorithm_class

    load_grid(make_grid())  # imports the doubles
    monkeypatch.setattr(algorithm_class("engine-walk"), "long_steps", True, raising=False)
    assert long_step_notes(load_grid(make_grid())) == []
    (note,) = long_step_notes(load_grid(make_grid(time_budget_s=2.0)))
    assert "engine-walk" in note and "2 s" in note


def test_the_stored_run_reads_back_with_its_times(make_grid, doubles, tmp_path, fake_clock):
    from slambench.analysis.load import load_results
    from slambench.engine.runner import run_grid

    grid = load_grid(make_grid(problems=["local"], algorithms=["engine-walk"], seeds=1, time_budget_s=0.6))
    run_grid(grid, tmp_path / "out", workers=1)
    results = load_results(tmp_path / "out")
    assert results.runs["time_budget_s"].tolist() == [0.6]
    assert np.allclose(results.generations["cpu_s"], [0.25, 0.5, 0.75])
    from slambench.analysis.tables import build_report

    (row,) = build_report(tmp_path / "out").ranking.to_dict("records")
    assert (row["cpu_median_s"], row["setup_median_s"]) == (0.75, 0.25)  # the ranking reports both, apart
