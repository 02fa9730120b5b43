"""ICP under a kernel (issue 19): the pairs weighted by rho'(d) / (2 d) (IRLS); squared is today's alignment."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import slambench
from slambench.algorithms.icp import Descent, align, weighted_align
from slambench.geometry import pose_errors
from slambench.search.kernels import parse_kernel
from slambench.search.objective import ExactObjective


def test_equal_weights_are_the_unweighted_alignment():
    rng = np.random.default_rng(0)
    scan = rng.normal(size=(50, 2))
    matched = scan @ np.array([[0.9, -0.2], [0.2, 0.9]]) + [0.3, -0.1] + rng.normal(0, 0.01, (50, 2))
    theta, t = align(scan, matched)
    for weight in (1.0, 0.25):
        w_theta, w_t = weighted_align(scan, matched, np.full(50, weight))
        assert w_theta == pytest.approx(theta, abs=1e-12)
        np.testing.assert_allclose(w_t, t, atol=1e-12)
    assert weighted_align(scan, matched, np.zeros(50)) is None


def test_a_zero_weight_removes_a_pair():
    rng = np.random.default_rng(1)
    scan = rng.normal(size=(30, 2))
    matched = scan + [0.2, 0.1]
    wild = np.vstack([matched, [[50.0, -40.0]]])
    weights = np.r_[np.ones(30), 0.0]
    theta, t = weighted_align(np.vstack([scan, [[0.0, 0.0]]]), wild, weights)
    assert theta == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(t, [0.2, 0.1], atol=1e-12)


def with_outliers(problem, kernel_spec):
    """The problem's scan with every fifth point pushed 0.4 to 1 m off (what the map lacks), under a kernel."""
    rng = np.random.default_rng(3)
    scan = problem.scan_points.copy()
    scan[::5] += rng.uniform(0.4, 1.0, size=scan[::5].shape) * rng.choice([-1, 1], size=scan[::5].shape)
    kernel = parse_kernel(kernel_spec).resolved(30.0)
    exact = ExactObjective(problem.map_points, scan, kernel)
    return dataclasses.replace(problem, scan_points=scan, objective=exact, exact=exact, kernel=kernel, evaluations=0)


def descend(problem, start, iterations=60):
    descent = Descent(problem, start, "standard", 0.0)
    for _ in range(iterations):
        descent.iterate()
    return descent.pose


def test_robust_icp_is_pulled_less_by_outliers_than_squared():
    base = slambench.load_problem("real", "local", objective="exact")
    start = base.truth + np.array([0.08, -0.06, 0.03])
    errors = {}
    for spec in ("squared", {"name": "truncated", "c": 0.2}, {"name": "huber", "delta": 0.05}, "cauchy"):
        pose = descend(with_outliers(base, spec), start)
        errors[parse_kernel(spec).label] = pose_errors(pose, base.truth)[0]
    assert errors["truncated-0.2"] < errors["squared"]
    assert errors["huber-0.05"] < errors["squared"]
    assert errors["cauchy-0.3"] < errors["squared"]


def test_squared_descent_is_todays_to_the_bit():
    problem = slambench.load_problem("real", "local", objective="exact")
    start = problem.truth + np.array([0.1, 0.05, -0.04])
    descent = Descent(problem, start, "paper", 5e-4)
    pose = start.copy()
    from slambench.algorithms.icp import updated_pose
    from slambench.geometry import transform_points

    for _ in range(10):
        descent.iterate()
        world = transform_points(pose[None, :], problem.scan_points)[0]
        _, nearest = problem.exact.nearest(world)
        theta, translation = align(world, problem.map_points[nearest])
        pose = updated_pose(pose, theta, translation, "paper")
        assert np.array_equal(descent.pose, pose)
