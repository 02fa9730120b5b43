"""plicp's defining properties: Censi's exact point-to-line step, icp's stopping rule, fewer iterations than ICP."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slambench.algorithms.base import canonical_params, create, explicit_params
from slambench.algorithms.icp import uniform_pose
from slambench.algorithms.plicp import censi_kept, line_normals, point_to_line_motion, segment_distances
from slambench.geometry import rotation, transform_points
from slambench.maps import MapData
from slambench.search.problem import problem_from_map

TRUTH = np.array([3.0, 2.0, 0.4])


def _line(start, end, spacing):
    count = int(np.ceil(np.hypot(end[0] - start[0], end[1] - start[1]) / spacing)) + 1
    return np.linspace(start, end, count)


def walls_problem(start_offset: np.ndarray, extra: np.ndarray | None = None) -> object:
    """Three straight walls (no corner points near the scan) mapped densely; the scan sees them sparsely.

    The scan's points lie between the map's points, so no scan point has an exact point-to-point partner:
    only a line metric can put it back exactly.
    """
    walls = [_line((0, 0), (8, 0), 0.05), _line((0, 0.5), (0, 6), 0.05), _line((1, 6), (8, 9), 0.05)]
    map_points = np.concatenate(walls)
    seen = np.concatenate([_line((1.013, 0), (7.013, 0), 0.37), _line((0, 1.021), (0, 5.021), 0.41)])
    seen = np.concatenate([seen, _line((2.017, 6 + 1.017 * 3 / 7), (7.017, 6 + 6.017 * 3 / 7), 0.43)])
    if extra is not None:  # world points added to the scan (outliers)
        seen = np.concatenate([seen, extra])
    scan = (seen - TRUTH[:2]) @ rotation(TRUTH[2])  # R^T (w - t), row-wise
    assert np.allclose(transform_points(TRUTH, scan)[0], seen)
    start = TRUTH + start_offset
    data = MapData(
        name="walls", map_points=map_points, scan_points=scan, truth=TRUTH, local_box=(start - 1e-12, start + 1e-12)
    )
    return problem_from_map(data, "local", objective="exact")


def test_defaults():
    config = create("plicp").config
    assert config.tolerance == 5e-4 and config.outliers == "none" and create("plicp").population_method is False


def test_outliers_at_its_default_leaves_the_run_identity_as_it_was():
    assert canonical_params("plicp", {}) == {"tolerance": 5e-4} == canonical_params("plicp", {"outliers": "none"})
    assert explicit_params("plicp", {"outliers": "none"}) == {}
    assert canonical_params("plicp", {"outliers": "censi"}) == {"tolerance": 5e-4, "outliers": "censi"}
    assert explicit_params("plicp", {"outliers": "censi"}) == {"outliers": "censi"}


GROSS_OUTLIER = np.array([[4.0, 1.0]])  # 1 m off the wall y = 0: within csm's 2 m, so trimming must drop it


def test_censis_rules_drop_a_gross_outliers_correspondence_and_the_pose_is_unaffected(run):
    offset = np.array([0.04, -0.03, 0.02])
    clean = create("plicp", {"outliers": "censi"})
    run(clean, walls_problem(offset, GROSS_OUTLIER), 0, 1)
    np.testing.assert_allclose(clean.pose, TRUTH, rtol=0, atol=1e-9)  # as without the outlier
    pulled = create("plicp")
    run(pulled, walls_problem(offset, GROSS_OUTLIER), 0, 1)
    assert np.abs(pulled.pose - TRUTH).max() > 5e-3


def test_censis_trimming_drops_what_lies_beyond_the_95th_order_statistic():
    # 20 points 1 to 20 cm above one segment, each its own j1 (no doubles): floor(0.95 k) is the last, all kept;
    # a 21st at 1 m is beyond the 95th order statistic (0.20 m) and beyond 2 x the 70th (0.30 m): dropped.
    heights = np.append(0.01 * np.arange(1, 21), 1.0)
    world = np.column_stack([np.linspace(0.1, 0.9, 21), heights])
    first, second = np.zeros((21, 2)), np.tile([1.0, 0.0], (21, 1))
    distances = np.hypot(*(world - first).T)
    kept = censi_kept(world[:20], first[:20], second[:20], distances[:20], np.arange(20))
    assert kept.all()
    kept = censi_kept(world, first, second, distances, np.arange(21))
    np.testing.assert_array_equal(kept, np.arange(21) < 20)


def test_censis_correspondence_distance_and_double_rules():
    first = np.array([[0.0, 0.0], [0.0, 0.0], [5.0, 0.0], [9.0, 0.0]])
    second = first + [1.0, 0.0]
    world = np.array([[0.5, 0.1], [0.5, 1.8], [5.5, 0.1], [9.5, 2.5]])  # the second pair shares j1 with the first
    distances = np.hypot(*(world - first).T)
    j1 = np.array([0, 0, 1, 2])
    kept = censi_kept(world, first, second, distances, j1)
    # 1.87 m from j1 against the first one's 0.51 m: beyond 3 times it, a double; the last is beyond 2 m
    np.testing.assert_array_equal(kept, [True, False, True, False])
    assert segment_distances(np.array([[2.0, 1.0]]), np.zeros((1, 2)), np.array([[1.0, 0.0]]))[0] == pytest.approx(
        math.sqrt(2.0)
    )


def test_the_closed_form_is_exact_for_points_on_known_lines():
    rng = np.random.default_rng(0)
    theta, translation = 0.3, np.array([0.7, -1.2])
    world = rng.normal(size=(40, 2)) * 4
    moved = world @ rotation(theta).T + translation
    normals = rng.normal(size=(40, 2))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    along = np.column_stack([-normals[:, 1], normals[:, 0]]) * rng.normal(size=(40, 1)) * 3
    points = moved + along  # each target point slides along its line: only the normal component is known
    found_theta, found_translation = point_to_line_motion(world, points, normals)
    assert found_theta == pytest.approx(theta, abs=1e-10)
    np.testing.assert_allclose(found_translation, translation, rtol=0, atol=1e-10)


@pytest.mark.parametrize("theta", [math.pi, -3.0, 2.5])
def test_the_closed_form_finds_large_rotations_too(theta):
    # the global minimum on the circle, whatever the angle (theta = pi is the root at infinity of the quartic)
    rng = np.random.default_rng(1)
    world = rng.normal(size=(30, 2)) * 3
    normals = rng.normal(size=(30, 2))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    points = world @ rotation(theta).T + np.array([1.0, 2.0])
    found, translation = point_to_line_motion(world, points, normals)
    assert math.cos(found - theta) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(translation, [1.0, 2.0], rtol=0, atol=1e-9)


def test_a_pair_of_equal_points_falls_back_to_the_point_direction():
    world = np.array([[1.0, 1.0], [2.0, 0.0]])
    first = np.array([[0.0, 1.0], [0.0, 0.0]])
    second = np.array([[0.0, 1.0], [0.0, 3.0]])
    np.testing.assert_allclose(line_normals(world, first, second), [[1.0, 0.0], [-1.0, 0.0]])


def test_one_step_lands_exactly_on_a_line_only_scene(run):
    problem = walls_problem(np.array([0.04, -0.03, 0.02]))
    plicp = create("plicp")
    (first,) = run(plicp, problem, 0, 1)
    assert first.best_error > 1e-3
    np.testing.assert_allclose(plicp.pose, TRUTH, rtol=0, atol=1e-9)
    # E (point to point) is not zero there: the scan's points lie between the map's
    assert plicp.step().best_error == pytest.approx(problem.truth_error, rel=1e-9) and problem.truth_error > 1e-4


def test_point_to_point_icp_does_not_land_there_in_one_step(run):
    problem = walls_problem(np.array([0.04, -0.03, 0.02]))
    icp = create("icp", {"variant": "standard"})
    run(icp, problem, 0, 1)
    assert np.abs(icp.pose - TRUTH).max() > 1e-3


def test_it_stops_by_icps_rule(small_problem, run):
    plicp = create("plicp", {"tolerance": 1e-3})
    reports = run(plicp, small_problem("local"), 1, 500)
    assert plicp.finished and len(reports) < 500
    changes = np.abs(np.diff([r.best_error for r in reports]))
    assert changes[-1] < 1e-3 and np.all(changes[:-1] >= 1e-3)
    assert [r.evaluations for r in reports] == [2 * (k + 1) for k in range(len(reports))]


def test_it_starts_where_icp_starts(small_problem):
    problem = small_problem("global")
    plicp = create("plicp")
    plicp.setup(problem, np.random.default_rng(5))
    np.testing.assert_array_equal(plicp.pose, uniform_pose(problem, np.random.default_rng(5)))


def test_it_reaches_the_truth_in_fewer_iterations_than_point_to_point_icp(small_problem, run):
    # noise-free local problems: the same 10 starts for both
    plicp_iterations, icp_iterations = [], []
    for seed in range(10):
        problem = small_problem("local")
        reports = run(create("plicp", {"tolerance": 1e-9}), problem, seed, 300)
        assert np.abs(reports[-1].best_so_far_pose - problem.truth).max() < 1e-4
        plicp_iterations.append(len(reports))
        icp = run(create("icp", {"variant": "standard", "tolerance": 1e-9}), small_problem("local"), seed, 300)
        icp_iterations.append(len(icp))
    assert sum(plicp_iterations) < sum(icp_iterations)
    assert np.median(plicp_iterations) < np.median(icp_iterations)
