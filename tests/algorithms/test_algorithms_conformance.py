"""The contract every registered algorithm keeps (slambench/algorithms/base.py), run on a small problem.

Each algorithm runs with its defaults (the authors' behaviour) and with each textbook option.
"""

from __future__ import annotations

import numpy as np
import pytest

from slambench.algorithms.base import Algorithm, create, register, registered
from slambench.errors import SlambenchError

GENERATIONS = 25
POPULATION = 30
ANYTIME = {"bnb"}  # methods whose steps spend a varying number of evaluations (batches of nodes)

# The textbook forms offered as options, tested alongside the defaults.
OPTIONS = {"pso": [{"variant": "standard"}], "icp": [{"variant": "standard"}], "qiga": [{"table": "qea2002"}]}
CASES = [(name, {}) for name in registered()] + [
    (name, params) for name, options in OPTIONS.items() for params in options
]
CASE_IDS = [name + "".join(f"-{value}" for value in params.values()) for name, params in CASES]

over_cases = pytest.mark.parametrize(("name", "params"), CASES, ids=CASE_IDS)


@pytest.fixture(params=["local", "global"])
def kind(request: pytest.FixtureRequest) -> str:
    return request.param


@over_cases
def test_same_seed_gives_the_identical_trace(name, params, kind, small_problem, run, trace):
    first = trace(run(create(name, params), small_problem(kind), 7, GENERATIONS))
    second = trace(run(create(name, params), small_problem(kind), 7, GENERATIONS))
    np.testing.assert_array_equal(first, second)


@over_cases
def test_different_seeds_give_different_traces_unless_the_method_is_deterministic(
    name, params, kind, small_problem, run, trace
):
    first = trace(run(create(name, params), small_problem(kind), 1, GENERATIONS))
    second = trace(run(create(name, params), small_problem(kind), 2, GENERATIONS))
    if registered()[name].deterministic:  # the seed changes nothing (bnb)
        np.testing.assert_array_equal(first, second)
    else:
        assert first.shape != second.shape or not np.array_equal(first, second)


@over_cases
def test_evaluations_are_counted_exactly(name, params, kind, small_problem, run):
    problem = small_problem(kind)
    algorithm = create(name, params)
    reports = run(algorithm, problem, 3, GENERATIONS, population=POPULATION)
    assert reports[-1].evaluations == problem.evaluations
    if name in ANYTIME:  # bnb: what its node batches cost, at least one per step, within the run's budget
        spent = np.diff([0] + [r.evaluations for r in reports])
        assert np.all(spent >= 1) and reports[-1].evaluations <= GENERATIONS * POPULATION + POPULATION
        return
    per_step = 2 if name == "icp" else POPULATION  # ICP: E and its nearest-neighbour pass
    assert [r.evaluations for r in reports] == [per_step * (k + 1) for k in range(len(reports))]


@over_cases
def test_best_so_far_never_increases_and_bounds_the_generation_best(name, params, kind, small_problem, run):
    reports = run(create(name, params), small_problem(kind), 4, GENERATIONS)
    best_so_far = np.array([r.best_so_far_error for r in reports])
    assert np.all(np.diff(best_so_far) <= 0)
    assert np.all(best_so_far <= np.array([r.best_error for r in reports]))
    assert np.all(best_so_far <= np.array([r.mean_error for r in reports]))


@over_cases
def test_best_so_far_error_is_the_error_of_the_reported_pose(name, params, kind, small_problem, run):
    problem = small_problem(kind)
    for report in run(create(name, params), problem, 5, GENERATIONS):
        assert problem.objective(report.best_so_far_pose[None, :])[0] == pytest.approx(report.best_so_far_error)


@over_cases
def test_every_reported_pose_and_error_is_finite(name, params, kind, small_problem, run):
    for report in run(create(name, params), small_problem(kind), 6, GENERATIONS):
        assert np.all(np.isfinite(report.best_so_far_pose)) and report.best_so_far_pose.shape == (3,)
        assert np.isfinite([report.best_error, report.mean_error, report.best_so_far_error]).all()


@over_cases
def test_poses_stay_in_the_box_where_the_method_guarantees_it(name, params, kind, small_problem, run):
    algorithm = create(name, params)
    if not algorithm.stays_in_box:
        pytest.skip(f"{name} {params} does not keep its poses in the box (by design)")
    problem = small_problem(kind)
    for report in run(algorithm, problem, 8, GENERATIONS):
        assert np.all(report.best_so_far_pose >= problem.lower) and np.all(report.best_so_far_pose <= problem.upper)


@over_cases
def test_stored_parameters_rebuild_an_identical_run(name, params, small_problem, run, trace):
    original = create(name, params)
    first = trace(run(original, small_problem("local"), 9, GENERATIONS))
    assert original.params == params  # stored as given, not with the defaults filled in
    rebuilt = create(name, original.params)
    np.testing.assert_array_equal(first, trace(run(rebuilt, small_problem("local"), 9, GENERATIONS)))


@over_cases
def test_an_unknown_parameter_is_refused_with_the_known_ones_listed(name, params):
    with pytest.raises(SlambenchError) as error:
        create(name, {**params, "populaton": 30})
    message = str(error.value)
    assert "populaton" in message
    for known in registered()[name].Params.model_fields:
        assert known in message


@over_cases
def test_a_mistyped_parameter_is_refused(name, params):
    for field in registered()[name].Params.model_fields:
        with pytest.raises(SlambenchError, match=field):
            create(name, {field: [1, 2]})


@over_cases
def test_the_name_cannot_be_registered_twice(name, params):
    with pytest.raises(ValueError, match="already registered"):
        register(name)(type("Impostor", (Algorithm,), {}))
    assert registered()[name].__name__ != "Impostor"


def test_an_unknown_algorithm_is_refused_with_the_known_ones_listed():
    with pytest.raises(SlambenchError) as error:
        create("qigaa")
    assert all(known in str(error.value) for known in registered())
