"""DE through scipy: the grid's population and budget, stepped from a helper thread that never outlives its run."""

from __future__ import annotations

import gc
import threading

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.algorithms.driven import Driven
from slambench.engine.loop import iterate
from slambench.errors import SlambenchError


def helpers() -> list[threading.Thread]:
    return [thread for thread in threading.enumerate() if thread.name == "slambench-de"]


def test_scipy_gets_the_grids_population_drawn_from_the_runs_generator(small_problem, monkeypatch):
    import scipy.optimize

    given = {}
    original = scipy.optimize.differential_evolution

    def spy(func, bounds, **kwargs):
        given.update(kwargs, bounds=bounds)
        return original(func, bounds, **kwargs)

    monkeypatch.setattr(scipy.optimize, "differential_evolution", spy)
    problem = small_problem("global")
    first = next(iterate(create("de"), problem, np.random.default_rng(3), population=17, generations=4))
    expected = problem.lower + np.random.default_rng(3).random((17, 3)) * (problem.upper - problem.lower)
    np.testing.assert_array_equal(given["init"], expected)
    assert (given["maxiter"], given["polish"], given["tol"], given["updating"]) == (3, False, 0.0, "deferred")
    assert given["vectorized"] and first.evaluations == 17
    # The first population evaluated is that initial population.
    assert first.best_error == pytest.approx(problem.exact_error(expected).min())


@pytest.mark.parametrize(("budget", "spent"), [(900, 900), (901, 930), (29, 30)])
def test_the_budget_is_met_exactly_and_then_it_finishes(budget, spent, small_problem):
    problem = small_problem("local")
    algorithm = create("de")
    reports = list(iterate(algorithm, problem, np.random.default_rng(0), population=30, generations=1, budget=budget))
    assert algorithm.finished and reports[-1].evaluations == problem.evaluations == spent
    assert algorithm.driver.result.nfev == spent // 30  # scipy, vectorized, counts its calls: one per population
    assert not helpers()


def test_its_best_so_far_is_scipys_best(small_problem):
    problem = small_problem("global")
    algorithm = create("de")
    reports = list(iterate(algorithm, problem, np.random.default_rng(1), population=30, generations=40))
    assert reports[-1].best_so_far_error == pytest.approx(algorithm.driver.result.fun)


def test_a_run_stopped_early_by_the_loop_ends_its_thread(small_problem):
    algorithm = create("de")  # still referenced: the loop's close, not garbage collection, ends the thread
    run = iterate(algorithm, small_problem("global"), np.random.default_rng(0), population=30, generations=50)
    next(run)
    assert helpers()  # scipy waits in its thread for the next population's errors
    run.close()
    assert not helpers() and not algorithm.driver.thread.is_alive()


def test_an_exception_in_the_objective_ends_its_thread(small_problem):
    problem = small_problem("global")
    calls = 0
    original = problem.error

    def failing(poses):
        nonlocal calls
        calls += 1
        if calls == 3:
            raise RuntimeError("the objective broke")
        return original(poses)

    problem.error = failing
    with pytest.raises(RuntimeError, match="the objective broke"):
        list(iterate(create("de"), problem, np.random.default_rng(0), population=30, generations=50))
    assert not helpers()


def test_an_abandoned_run_ends_its_thread_when_collected(small_problem):
    algorithm = create("de")
    algorithm.setup(small_problem("global"), np.random.default_rng(0), population=30, budget=3000)
    algorithm.step()
    assert helpers()
    del algorithm
    gc.collect()
    assert not helpers()


def test_an_exception_in_the_library_is_raised_in_the_caller():
    def solve(objective):
        objective(np.zeros((2, 3)))
        raise ValueError("inside the library")

    driven = Driven(solve)
    assert driven.next_request().shape == (2, 3)
    driven.answer(np.zeros(2))
    with pytest.raises(ValueError, match="inside the library"):
        driven.next_request()
    assert not driven.thread.is_alive()


def test_a_population_smaller_than_scipys_minimum_is_refused(small_problem):
    with pytest.raises(SlambenchError, match="at least 5"):
        create("de").setup(small_problem("local"), np.random.default_rng(0), population=4, budget=100)


def test_mutation_bounds_must_be_ordered():
    with pytest.raises(SlambenchError, match="mutation_min"):
        create("de", {"mutation_min": 1.0, "mutation_max": 0.5})


def test_a_thread_clock_counts_the_helper_threads_cpu(small_problem):
    """Where the engine's clock is the run's thread's (Dask), de's scipy loop in its helper thread is added."""
    import time

    from slambench.engine.cpu_time import SearchClock

    algorithm, clock = create("de"), SearchClock(time.thread_time)
    list(
        iterate(
            algorithm, small_problem("global"), np.random.default_rng(0), population=30, generations=20, clock=clock
        )
    )
    helper = algorithm.helper_cpu_s()
    assert helper > 0.0 and clock.search_s >= helper  # the run's own thread's seconds come on top
    # A process clock already sees every thread: nothing is added there.
    assert clock.own_thread_only and not SearchClock(time.process_time).own_thread_only
