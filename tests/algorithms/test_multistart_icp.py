"""multistart-icp: ICP restarted from uniform starts after each convergence; the best over all starts."""

from __future__ import annotations

import numpy as np

from slambench.algorithms.base import create
from slambench.engine.loop import iterate


def run_multistart(problem, seed, budget, params=None):
    algorithm = create("multistart-icp", params or {})
    rng = np.random.default_rng(seed)
    return algorithm, list(iterate(algorithm, problem, rng, population=30, generations=1, budget=budget))


def test_defaults():
    config = create("multistart-icp").config
    assert (config.variant, config.tolerance, config.max_iterations) == ("standard", 5e-4, 130)


def test_its_first_start_is_icps(small_problem, run):
    """The same seed starts where icp (variant standard) starts and descends identically until it converges."""
    icp_reports = run(create("icp", {"variant": "standard"}), small_problem("global"), 3, 500)
    algorithm, _ = run_multistart(small_problem("global"), 3, 2 * len(icp_reports))
    assert algorithm.restarts.lengths[0] == len(icp_reports)
    icp = create("icp", {"variant": "standard"})
    icp.setup(small_problem("global"), np.random.default_rng(3))
    np.testing.assert_array_equal(algorithm.restarts.starts[0], icp.pose)


def test_it_restarts_after_convergence_from_new_uniform_starts(small_problem):
    problem = small_problem("global")
    algorithm, reports = run_multistart(problem, 0, 3000)
    restarts = algorithm.restarts
    assert len(restarts.starts) > 10 and len(restarts.lengths) == len(restarts.starts) - 1
    starts = np.array(restarts.starts)
    assert np.all(starts >= problem.lower) and np.all(starts <= problem.upper)
    assert len(np.unique(starts, axis=0)) == len(starts)
    assert sum(restarts.lengths) <= 1500 and max(restarts.lengths) <= 130
    # Each row is 15 iterations (two evaluations each), the last one cut to the budget.
    assert [r.evaluations for r in reports] == [30 * (k + 1) for k in range(len(reports))]


def test_a_start_ends_at_max_iterations_when_it_does_not_converge(small_problem):
    algorithm, _ = run_multistart(small_problem("global"), 0, 600, {"tolerance": 0.0, "max_iterations": 7})
    assert set(algorithm.restarts.lengths) == {7}


def test_the_best_is_over_all_starts(small_problem):
    problem = small_problem("global")
    seen = []
    original = problem.error

    def recording(poses):
        seen.append((poses.copy(), original(poses)))
        return seen[-1][1]

    problem.error = recording
    algorithm, reports = run_multistart(problem, 2, 1500)
    errors = np.array([error[0] for _, error in seen])
    best = int(np.argmin(errors))
    assert reports[-1].best_so_far_error == errors[best]
    np.testing.assert_array_equal(reports[-1].best_so_far_pose, seen[best][0][0])
    assert best > algorithm.restarts.lengths[0]  # found by a later start, not the first


def test_more_starts_localise_more_often_than_one(small_problem, run):
    single = multi = 0
    for seed in range(6):
        icp_pose = run(create("icp", {"variant": "standard"}), small_problem("global"), seed, 500)[-1].best_so_far_pose
        multi_pose = run_multistart(small_problem("global"), seed, 1500)[1][-1].best_so_far_pose
        single += np.hypot(*(icp_pose[:2] - [4.0, 3.0])) < 0.05
        multi += np.hypot(*(multi_pose[:2] - [4.0, 3.0])) < 0.05
    assert multi >= single and multi >= 5
