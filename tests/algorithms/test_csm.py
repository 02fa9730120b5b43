"""csm's defining properties: the grid and its stack, Hess et al.'s angle step, exact on its grid (brute force)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.algorithms.csm import angular_step, search_angles
from slambench.engine.loop import iterate
from slambench.geometry import pose_errors, rotation
from slambench.maps import MapData
from slambench.search import probability_grid
from slambench.search.problem import problem_from_map


@pytest.fixture
def boxed_problem(small_problem):
    """boxed_problem(lower, upper) -> the small room's problem (conftest) in that box."""
    room = small_problem("global")

    def make(lower, upper):
        box = (np.asarray(lower, dtype=float), np.asarray(upper, dtype=float))
        data = MapData(room.name, room.map_points, room.scan_points, truth=room.truth, local_box=box)
        return problem_from_map(data, "local", objective="exact")

    return make


def solve(algorithm, problem):
    reports = list(iterate(algorithm, problem, np.random.default_rng(0), population=30, generations=10**6))
    assert algorithm.finished
    return reports


def brute_force_scores(algorithm, problem) -> np.ndarray:
    """The score of every discrete pose (angle, i, j), written from the definition in plain numpy."""
    grid = algorithm.grid
    r = grid.resolution
    scan = problem.scan_points
    nx, ny = algorithm.nx_poses, algorithm.ny_poses
    scores = np.empty((algorithm.angles, nx, ny))
    for k, angle in enumerate(algorithm.angle_values):
        corner = np.floor((scan @ rotation(angle).T + problem.lower[:2] - grid.origin) / r).astype(np.int64)
        for i in range(nx):
            for j in range(ny):
                scores[k, i, j] = grid.lookup(corner + np.array([i, j])).mean()
    return scores


def test_defaults_are_cartographers():
    config = create("csm").config
    assert (config.resolution_m, config.levels, config.sigma_m, config.angular_step_deg) == (0.05, 7, None, None)
    assert create("csm").deterministic and create("csm").stays_in_box


def test_the_angle_step_moves_the_farthest_point_by_one_cell():
    step = angular_step(0.05, 30.0)
    assert 2 * 30.0 * math.sin(step / 2) == pytest.approx(0.05, rel=1e-9)  # the chord at 30 m is one cell
    assert math.ceil(2 * math.pi / step) > 3700  # Cartographer's full turn at 30 m: thousands of angles


def test_search_angles_cover_the_range_within_the_step():
    full = search_angles(-math.pi, math.pi, 0.1)
    assert len(full) == math.ceil(2 * math.pi / 0.1) and full[-1] < math.pi  # no duplicate of -pi
    part = search_angles(-0.5, 0.5, 0.1)
    assert part[0] == -0.5 and part[-1] == 0.5 and np.diff(part).max() <= 0.1 + 1e-12
    assert list(search_angles(0.3, 0.3, 0.1)) == [0.3]


def test_the_grid_blurs_the_hits_by_a_gaussian_of_its_resolution():
    points = np.array([[0.0, 0.0], [3.0, 0.0]])
    grid = probability_grid.build(points, 0.1, 3, 0.1)
    hit = grid.cells(points[:1])[0]
    assert grid.values[0, hit[1], hit[0]] == pytest.approx(probability_grid.P_MAX)
    beside = grid.values[0, hit[1], hit[0] + 2]  # two cells away: d = 0.2 = 2 sigma
    expected = probability_grid.P_MIN + (probability_grid.P_MAX - probability_grid.P_MIN) * math.exp(-2.0)
    assert beside == pytest.approx(expected)
    assert grid.lookup(np.array([[-(10**6), 0]]))[0] == probability_grid.P_MIN


def test_each_level_of_the_stack_is_the_maximum_over_its_window():
    rng = np.random.default_rng(0)
    grid = probability_grid.build(rng.uniform(0, 3, size=(40, 2)), 0.1, 4, 0.1)
    ny, nx = grid.values.shape[1:]
    for h in range(1, 4):
        width = 1 << h
        for iy, ix in rng.integers(0, [ny, nx], size=(200, 2)):
            window = grid.values[0, iy : iy + width, ix : ix + width]  # beyond the grid: P_MIN
            expected = window.max() if window.size == width * width else max(window.max(), probability_grid.P_MIN)
            assert grid.values[h, iy, ix] == expected


@pytest.mark.parametrize(
    ("lower", "upper", "params"),
    [
        ([3.6, 2.7, 0.2], [4.3, 3.4, 0.8], {"resolution_m": 0.1, "levels": 3}),
        ([3.0, 2.0, -0.3], [4.9, 3.8, 1.0], {"resolution_m": 0.1, "levels": 4, "angular_step_deg": 3.0}),
        ([2.5, 1.5, 0.0], [5.5, 4.5, 1.2], {"resolution_m": 0.15, "levels": 5, "angular_step_deg": 4.0}),
    ],
)
def test_the_branch_and_bound_equals_brute_force_over_the_same_poses(lower, upper, params, boxed_problem):
    problem = boxed_problem(lower, upper)
    csm = create("csm", {**params, "refine_evaluations": 0})
    solve(csm, problem)
    scores = brute_force_scores(csm, problem)
    assert csm.complete and csm.scores < scores.size  # it pruned
    k, i, j = (int(v) for v in csm.best[1:])
    assert csm.best[0] == pytest.approx(scores.max(), rel=1e-12, abs=0)
    assert scores[k, i, j] == pytest.approx(scores.max(), rel=1e-12, abs=0)
    np.testing.assert_array_equal(csm.best_pose, csm.pose_of(k, i, j))


def test_every_node_bounds_the_poses_it_holds(boxed_problem):
    problem = boxed_problem([3.2, 2.4, 0.3], [4.6, 3.6, 0.7])
    csm = create("csm", {"resolution_m": 0.1, "levels": 4})
    csm.setup(problem, np.random.default_rng(0))
    scores = brute_force_scores(csm, problem)
    for h in range(4):
        width = 1 << h
        nodes = np.array(
            [[k, i, j, h] for k in range(csm.angles) for i in range(0, csm.nx_poses, 3) for j in range(csm.ny_poses)]
        )
        bounds = np.empty(len(nodes))
        probability_grid.score_nodes(csm.grid.values, csm.base, nodes, bounds)
        for (k, i, j, _), bound in zip(nodes, bounds, strict=True):
            assert bound >= scores[k, i : i + width, j : j + width].max() - 1e-12
            if h == 0:
                assert bound == pytest.approx(scores[k, i, j], rel=1e-12)


def test_it_localises_the_small_room_globally_and_the_refinement_helps(small_problem):
    problem = small_problem("global")
    discrete = create("csm", {"refine_evaluations": 0, "batch": 10**6})
    solve(discrete, problem.fresh())
    refined = create("csm", {"batch": 10**6})
    reports = solve(refined, problem.fresh())
    translation, rotation_error = pose_errors(reports[-1].best_so_far_pose, problem.truth)
    assert translation < 0.05 and math.degrees(rotation_error) < 0.5
    assert refined.complete and refined.scores > discrete.scores  # the refinement's costs are counted
    assert reports[-1].best_so_far_error <= problem.exact_error(discrete.best_pose[None, :])[0]


def test_a_budget_stops_it_with_the_best_so_far(small_problem):
    problem = small_problem("global")
    csm = create("csm")
    reports = list(iterate(csm, problem, np.random.default_rng(0), population=30, generations=1000, budget=900))
    assert not csm.complete  # the loop stops it at the budget
    assert 900 <= problem.evaluations < 930 and reports[-1].evaluations == problem.evaluations
    assert np.isfinite(reports[-1].best_so_far_error)


def test_each_step_scores_a_batch_and_evaluates_e_at_a_new_answer(small_problem):
    problem = small_problem("global")
    csm = create("csm", {"batch": 50})
    csm.setup(problem, np.random.default_rng(0))
    before = 0
    for _ in range(20):
        report = csm.step()
        assert report.evaluations - before in (50, 51)  # 50 scores, and E when the answer moved
        before = report.evaluations
