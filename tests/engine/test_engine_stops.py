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
