"""Why each run ended, in its row's `stop`: the method's own end, each of the grid's limits, or a failure."""

from __future__ import annotations

import pytest

from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.one_run import run_one
from slambench.store.schema import STOPS


def stop_of(make_grid, **grid) -> str:
    (spec, *_) = expand(load_grid(make_grid(problems=["local"], **grid)))
    stop = run_one(spec).run["stop"]
    assert stop in STOPS
    return stop


@pytest.mark.parametrize(
    ("grid", "expected"),
    [
        ({"algorithms": ["engine-walk"], "generations": 3}, "generations"),
        ({"algorithms": ["engine-walk"], "generations": None, "budget": 12}, "budget"),
        ({"algorithms": ["icp"], "generations": 1000}, "finished"),  # ICP converges long before
        ({"algorithms": ["engine-fail"], "generations": 3}, "failed"),
    ],
    ids=["generations", "budget", "finished", "failed"],
)
def test_each_end_is_named(make_grid, doubles, grid, expected):
    assert stop_of(make_grid, **grid) == expected


def test_a_time_budget_is_named(make_grid, doubles, fake_clock):
    assert stop_of(make_grid, algorithms=["engine-walk"], generations=None, time_budget_s=1.1) == "time"


@pytest.mark.parametrize(
    ("algorithm", "budget"),
    [("de", 150), ("csm", 150), ({"name": "bnb", "seeds": [0]}, 150), ("icp", 3000), ("engine-walk", 12)],
    ids=["de", "csm", "bnb", "icp", "walk"],
)
def test_a_run_ended_by_its_budget_says_so_and_the_inference_agrees(make_grid, doubles, algorithm, budget):
    """de plans its iterations from the budget and csm and bnb stop when the next step would overrun it: their
    ends coincide with the grid's limit, so the run is cut there (`budget`, censored), not done; ICP converges
    long before. The stop inferred from a row without one (analysis.anytime.run_stops) is the stored one."""
    import pandas as pd

    from slambench.analysis.anytime import run_stops

    grid = load_grid(make_grid(problems=["local", "global"], algorithms=[algorithm], generations=None, budget=budget))
    rows = pd.DataFrame([run_one(spec).run for spec in expand(grid)[:4]])
    stored = rows["stop"]
    assert set(stored) <= {"budget", "finished"}
    assert (stored == "budget").equals(rows["evaluations"] >= rows["budget"]) or algorithm != "icp"
    if algorithm == "icp":
        assert set(stored) == {"finished"}
    else:
        assert set(stored) == {"budget"}, rows[["problem", "evaluations", "stop"]]
    inferred = run_stops(rows.drop(columns=["stop"]))
    assert list(inferred) == list(stored)
