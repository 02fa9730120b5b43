"""CMA-ES through pycma: the grid's population first, IPOP restarts that double it, the budget spent exactly."""

from __future__ import annotations

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.engine.loop import iterate
from slambench.errors import SlambenchError


def run_cmaes(problem, seed, budget, params=None, population=30):
    algorithm = create("cmaes", params or {})
    rng = np.random.default_rng(seed)
    reports = list(iterate(algorithm, problem, rng, population=population, generations=1, budget=budget))
    return algorithm, reports


def test_defaults_are_a_quarter_of_the_box_and_ipop_doubling():
    config = create("cmaes").config
    assert (config.sigma0, config.popsize_factor) == (0.25, 2.0)


def test_restarts_happen_and_the_population_doubles(small_problem):
    algorithm, reports = run_cmaes(small_problem("local"), 0, 6000)
    assert len(algorithm.popsizes) >= 3
    assert algorithm.popsizes == [30 * 2**k for k in range(len(algorithm.popsizes))]
    spent = np.diff([0] + [r.evaluations for r in reports])
    # Every generation is one population of the start it belongs to (the last one may be cut to the budget).
    assert set(spent[:-1]) <= set(algorithm.popsizes) and spent[0] == 30


def test_the_budget_is_spent_exactly_once_restarts_have_grown(centred_small_problem):
    problem = centred_small_problem.fresh()  # the run whose last restart's population is cut to what is left
    algorithm, reports = run_cmaes(problem, 0, 6001)
    assert algorithm.popsizes[-1] > 30
    assert reports[-1].evaluations == problem.evaluations == 6001


def test_a_restart_begins_where_pycma_stops(small_problem):
    problem = small_problem("local")
    algorithm = create("cmaes")
    algorithm.setup(problem, np.random.default_rng(1), population=30, budget=10**6)
    first = algorithm.strategy
    while algorithm.strategy is first:
        stopped = bool(first.stop())
        algorithm.step()
    assert stopped and len(algorithm.popsizes) == 2  # restarted on the step after pycma said stop


def test_it_locates_the_small_room_from_the_global_box(small_problem):
    found = 0
    for seed in range(5):
        _, reports = run_cmaes(small_problem("global"), seed, 3000)
        found += np.hypot(*(reports[-1].best_so_far_pose[:2] - [4.0, 3.0])) < 0.05
    assert found >= 3


def test_runs_do_not_share_random_state(small_problem, trace):
    """Two runs stepped in turn give the traces each gives alone: pycma samples only from the run's seed."""
    alone = trace(run_cmaes(small_problem("global"), 4, 900)[1])
    first, second = create("cmaes"), create("cmaes")
    first_problem, second_problem = small_problem("global"), small_problem("global")
    first.setup(first_problem, np.random.default_rng(4), population=30, budget=900)
    second.setup(second_problem, np.random.default_rng(4), population=30, budget=900)
    interleaved = []
    for _ in range(30):
        interleaved.append(first.step())
        np.random.seed(0)  # someone else's use of numpy's global state changes nothing
        second.step()
    np.testing.assert_array_equal(trace(interleaved), alone)


@pytest.mark.parametrize("bad", [{"sigma0": 0.0}, {"sigma0": 1.5}, {"popsize_factor": 0.5}])
def test_out_of_range_parameters_are_refused(bad):
    with pytest.raises(SlambenchError, match=next(iter(bad))):
        create("cmaes", bad)
