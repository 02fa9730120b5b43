"""The contract every registered algorithm keeps (slambench/algorithms/base.py), run on a small problem.

Each algorithm runs with its defaults (the authors' behaviour) and with each textbook option.
"""

from __future__ import annotations

import importlib.util
import math
import threading

import numpy as np
import pytest

from slambench.algorithms.base import Algorithm, create, register, registered
from slambench.algorithms.sequential import is_sequential
from slambench.engine.loop import iterate
from slambench.errors import SlambenchError

GENERATIONS = 25
POPULATION = 30

BUDGET = 701  # not a multiple of the population, so "within one population" is tested, not luck

# The textbook forms offered as options, tested alongside the defaults.
OPTIONS = {
    "pso": [{"variant": "standard"}],
    "icp": [{"variant": "standard"}],
    "qiga": [{"table": "qea2002"}],
    "multistart-icp": [{"variant": "paper"}],
    "de": [{"strategy": "rand1bin", "mutation_min": 0.5, "mutation_max": 0.5}],  # DE/rand/1/bin, constant F
    "cmaes": [{"popsize_factor": 1.0}],  # restarts without growth
    "hybrid": [{"global": "de"}],  # a global stage driven from a helper thread
    "mcl": [{"init": "free"}, {"resample": "multinomial"}],  # estimate: cluster spends one more: in test_mcl.py
    "plicp": [{"outliers": "censi"}],
}
# Methods that may stop before their budget by design: icp's and plicp's single start, hybrid out of distinct
# starts, bnb once certified, csm once its branch and bound and refinement are done, open3d after its one pass.
FINISH_EARLY = {"icp", "plicp", "hybrid", "bnb", "csm", "open3d-ransac", "open3d-fgr"}
FINISH_EARLY |= {"gicp", "vgicp"}  # one registration on the local problem
FINISH_EARLY |= {"amcl"}  # after max_updates updates of its one scan: one E each
FINISH_EARLY |= {"karto"}  # one match on the local problem, the last window on the global one
# What one step spends when it is not one population: ICP one iteration; CMA-ES grows at its restarts;
# bnb a batch of nodes (bounds and E at their centres); csm a batch of scored poses and E at its answer.
SPEND_PER_STEP = {"icp": 2, "plicp": 2, "cmaes": None, "bnb": None, "csm": None}  # bnb, csm: varying
SPEND_PER_STEP |= {"gicp": None, "vgicp": None}  # the library's iterations per registration
SPEND_PER_STEP |= {"amcl": 1}  # E at the library's estimate after each update
SPEND_PER_STEP |= {"karto": None}  # local: E at its one match; global: E at each window's match
CASES = [(name, {}) for name in registered()] + [
    (name, params) for name, options in OPTIONS.items() for params in options
]
CASE_IDS = [name + "".join(f"-{value}" for value in params.values()) for name, params in CASES]
# The single-scan loop's tests run the single-scan methods; the sequential ones have their own conformance suite
# (test_sequential_conformance.py). Every method's parameter model and name obey the tests over all cases.
STEPPED = [
    (case, case_id) for case, case_id in zip(CASES, CASE_IDS, strict=True) if not is_sequential(registered()[case[0]])
]

over_all_cases = pytest.mark.parametrize(("name", "params"), CASES, ids=CASE_IDS)
over_cases = pytest.mark.parametrize(("name", "params"), [case for case, _ in STEPPED], ids=[i for _, i in STEPPED])


def open3d_installed() -> bool:
    try:
        import open3d  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


@pytest.fixture(autouse=True)
def _skip_methods_whose_extra_is_absent(request: pytest.FixtureRequest) -> None:
    callspec = getattr(request.node, "callspec", None)
    name = callspec.params.get("name", "") if callspec else ""
    if name.startswith("open3d") and not open3d_installed():
        pytest.skip(f"{name} needs the optional extra 'field' (open3d)")
    if name in {"gicp", "vgicp"} and importlib.util.find_spec("small_gicp") is None:
        pytest.skip(f"{name} needs the optional extra 'field' (small_gicp)")
    if name == "karto" and importlib.util.find_spec("karto_scanmatcher") is None:
        pytest.skip(f"{name} needs the optional extra 'field' (karto_scanmatcher)")
    if name == "karto" and callspec.params.get("kind") == "global":
        # each evaluation is a whole Karto match (0.06 s): 701 of them cost minutes a test; test_karto.py runs
        # the global contract at a small budget
        pytest.skip("karto's global contract is tested at a small budget in test_karto.py")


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
def test_evaluations_are_counted_exactly(name, params, kind, small_problem):
    problem = small_problem(kind)
    reports = []
    for report in iterate(
        create(name, params), problem, np.random.default_rng(3), population=POPULATION, generations=GENERATIONS
    ):
        assert report.evaluations == problem.evaluations  # after every step, not only at the end
        reports.append(report)
    if not registered()[name].counts_evaluations:  # never evaluates E (open3d): nothing counted
        assert problem.evaluations == 0
        return
    per_step = SPEND_PER_STEP.get(name, POPULATION)  # ICP: E and its nearest-neighbour pass
    if per_step is not None:
        assert [r.evaluations for r in reports] == [per_step * (k + 1) for k in range(len(reports))]
    else:
        assert np.all(np.diff([0] + [r.evaluations for r in reports]) > 0)


@over_cases
def test_a_budget_is_spent_to_within_one_population(name, params, kind, small_problem):
    problem = small_problem(kind)
    algorithm = create(name, params)
    generations = math.ceil(BUDGET / POPULATION)
    rng = np.random.default_rng(11)
    reports = list(iterate(algorithm, problem, rng, population=POPULATION, generations=generations, budget=BUDGET))
    assert reports[-1].evaluations == problem.evaluations
    if problem.evaluations < BUDGET:
        assert name in FINISH_EARLY and algorithm.finished
    else:
        assert problem.evaluations < BUDGET + POPULATION


@over_cases
def test_no_thread_outlives_a_run(name, params, small_problem):
    before = set(threading.enumerate())
    run = iterate(
        create(name, params), small_problem("global"), np.random.default_rng(2), population=POPULATION, generations=5
    )
    next(run)
    run.close()  # the consumer stops after one step
    assert set(threading.enumerate()) <= before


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
    try:
        reports = run(create(name, params), small_problem(kind), 6, GENERATIONS)
    except SlambenchError as refused:  # an answer refused with its reason (a mirrored scan): a failed run, no pose
        assert name.startswith("open3d") and "left the plane" in str(refused)
        return
    for report in reports:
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


@over_all_cases
def test_an_unknown_parameter_is_refused_with_the_known_ones_listed(name, params):
    with pytest.raises(SlambenchError) as error:
        create(name, {**params, "populaton": 30})
    message = str(error.value)
    assert "populaton" in message
    for attribute, field in registered()[name].Params.model_fields.items():
        assert (field.alias or attribute) in message


@over_all_cases
def test_a_mistyped_parameter_is_refused(name, params):
    for attribute, field in registered()[name].Params.model_fields.items():
        key = field.alias or attribute  # as YAML spells it
        with pytest.raises(SlambenchError, match=key):
            create(name, {key: [1, 2]})


@over_all_cases
def test_the_name_cannot_be_registered_twice(name, params):
    with pytest.raises(ValueError, match="already registered"):
        register(name)(type("Impostor", (Algorithm,), {}))
    assert registered()[name].__name__ != "Impostor"


def test_an_unknown_algorithm_is_refused_with_the_known_ones_listed():
    with pytest.raises(SlambenchError) as error:
        create("qigaa")
    assert all(known in str(error.value) for known in registered())
