"""ICP's defining properties: the closed form, the two pose updates, the stop rule, the paper's local problems."""

from __future__ import annotations

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.algorithms.icp import align, updated_pose
from slambench.geometry import transform_points
from slambench.maps import MapData
from slambench.search.problem import problem_from_map

TRUTH = np.array([10.0, 5.0, 0.7])
START = TRUTH + np.array([0.05, -0.04, 0.02])


def exact_correspondence_problem():
    """Map = the scan at TRUTH, points 3 m apart, and a tiny box at START: every nearest pair is exact."""
    grid = np.arange(-6.0, 7.0, 3.0)
    scan = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
    data = MapData(
        name="rigid",
        map_points=transform_points(TRUTH, scan)[0],
        scan_points=scan,
        truth=TRUTH,
        local_box=(START - 1e-12, START + 1e-12),
    )
    return problem_from_map(data, "local", objective="exact")


def test_defaults_are_the_authors():
    config = create("icp").config
    assert (config.variant, config.tolerance) == ("paper", 5e-4)


def test_the_closed_form_recovers_a_known_rigid_motion():
    rng = np.random.default_rng(0)
    scan = rng.normal(size=(50, 2)) * 5
    theta, translation = 0.4, np.array([1.5, -2.0])
    moved = scan @ np.array([[np.cos(theta), np.sin(theta)], [-np.sin(theta), np.cos(theta)]]) + translation
    found_theta, found_translation = align(scan, moved)
    assert found_theta == pytest.approx(theta, abs=1e-12)
    np.testing.assert_allclose(found_translation, translation, rtol=0, atol=1e-12)


def test_one_standard_step_recovers_the_motion_from_exact_correspondences(run):
    problem = exact_correspondence_problem()
    icp = create("icp", {"variant": "standard"})
    (first,) = run(icp, problem, 0, 1)
    assert first.best_error > 1e-3  # the start is off
    np.testing.assert_allclose(icp.pose, TRUTH, rtol=0, atol=1e-9)
    second = icp.step()
    assert second.best_error < 1e-15
    np.testing.assert_allclose(second.best_so_far_pose, TRUTH, rtol=0, atol=1e-9)


def test_the_paper_variant_adds_the_increments():
    problem = exact_correspondence_problem()
    icp = create("icp")
    icp.setup(problem, np.random.default_rng(0))
    start = icp.pose.copy()
    world = transform_points(start, problem.scan_points)[0]
    theta, translation = align(world, problem.map_points[problem.exact.nearest(world)[1]])
    icp.step()
    np.testing.assert_allclose(icp.pose, [*(start[:2] + translation), start[2] + theta], rtol=0, atol=1e-12)
    # Exact only as theta -> 0: far from the origin the additive update misses the truth.
    assert np.hypot(*(icp.pose[:2] - TRUTH[:2])) > 1e-3
    np.testing.assert_allclose(updated_pose(start, theta, translation, "standard"), TRUTH, rtol=0, atol=1e-9)


def test_it_stops_when_successive_errors_differ_by_less_than_the_tolerance(small_problem, run):
    icp = create("icp", {"tolerance": 1e-3})
    reports = run(icp, small_problem("local"), 1, 500)
    assert icp.finished and len(reports) < 500
    changes = np.abs(np.diff([r.best_error for r in reports]))
    assert changes[-1] < 1e-3 and np.all(changes[:-1] >= 1e-3)


def test_it_starts_uniformly_in_the_box(small_problem):
    problem = small_problem("global")
    starts = []
    for seed in range(400):
        icp = create("icp")
        icp.setup(problem, np.random.default_rng(seed))
        starts.append(icp.pose)
    starts = np.array(starts)
    assert np.all(starts >= problem.lower) and np.all(starts <= problem.upper)
    relative = (starts - problem.lower) / (problem.upper - problem.lower)
    assert np.all(np.abs(relative.mean(axis=0) - 0.5) < 5 * np.sqrt(1 / 12 / 400))


@pytest.mark.parametrize(("name", "threshold"), [("artificial", 58.3), ("real", 0.38)])
@pytest.mark.parametrize("variant", ["paper", "standard"])
def test_on_the_papers_local_problems_it_reaches_the_minimum_from_most_starts(
    name, threshold, variant, paper_problem, run
):
    problem = paper_problem(name, "local")
    reached = 0
    for seed in range(10):
        reports = run(create("icp", {"variant": variant}), problem.fresh(), seed, 130)
        reached += problem.exact_error(reports[-1].best_so_far_pose[None, :])[0] <= threshold
    assert reached >= 8
