"""The degeneracy of an instance: the weakest direction of its scan's point-to-line constraints at the truth."""

from __future__ import annotations

import numpy as np

from slambench.maps.laser import Laser, polygon_segments
from slambench.search.degeneracy import degeneracy, information_matrix
from slambench.search.problem import load_problem

LASER = Laser(noise_sigma=0.0)


def densely(segments: np.ndarray, spacing: float = 0.02) -> np.ndarray:
    """Map points every `spacing` metres along each segment."""
    points = []
    for x0, y0, x1, y1 in segments:
        count = max(2, int(np.hypot(x1 - x0, y1 - y0) / spacing))
        t = np.linspace(0.0, 1.0, count)[:, None]
        points.append(np.hstack([x0 + t * (x1 - x0), y0 + t * (y1 - y0)]))
    return np.concatenate(points)


def instance(segments: np.ndarray, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return densely(segments), LASER.scan(pose, segments, np.random.default_rng(0)), pose


CORRIDOR = np.array([[-100.0, -1.0, 100.0, -1.0], [-100.0, 1.0, 100.0, 1.0]])  # 200 m long, 2 m wide
ROOM = polygon_segments(np.array([[0.0, 0.0], [6.0, 0.0], [6.0, 5.0], [0.0, 5.0]]))


def test_a_long_straight_corridor_is_far_more_degenerate_than_a_room_corner():
    corridor = degeneracy(*instance(CORRIDOR, np.array([0.0, 0.0, 0.3])))
    corner = degeneracy(*instance(ROOM, np.array([1.5, 1.2, 0.7])))  # near a corner: walls both ways
    assert corridor < 1e-3
    assert corner > 0.05
    assert corner > 100 * corridor


def test_the_weak_direction_of_a_corridor_is_along_it():
    values, vectors = np.linalg.eigh(information_matrix(*instance(CORRIDOR, np.array([0.0, 0.0, 0.3]))))
    assert abs(vectors[0, 0]) > 0.99  # the least constrained direction is x, the corridor's axis


def test_degeneracy_does_not_depend_on_the_frame_or_the_scan_density():
    map_points, scan_points, pose = instance(ROOM, np.array([1.5, 1.2, 0.7]))
    reference = degeneracy(map_points, scan_points, pose)
    turn, shift = 1.1, np.array([30.0, -12.0])
    rotation = np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    moved_pose = np.array([*(rotation @ pose[:2] + shift), pose[2] + turn])
    assert np.isclose(degeneracy(map_points @ rotation.T + shift, scan_points, moved_pose), reference, rtol=1e-9)
    # Every other scan point: the same walls, half the points; per-point normalisation keeps the value.
    assert np.isclose(degeneracy(map_points, scan_points[::2], pose), reference, rtol=0.05)


def test_a_problem_carries_the_degeneracy_of_its_map_and_scan():
    problem = load_problem("artificial", "local", objective="exact")
    expected = degeneracy(problem.map_points, problem.scan_points, problem.truth)
    assert problem.degeneracy == expected
    assert load_problem("artificial", "global", objective="exact").degeneracy == expected
