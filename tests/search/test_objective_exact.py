"""The exact backend against a brute-force numpy computation of E, and the backend factory."""

from __future__ import annotations

import numpy as np
import pytest

from slambench.search.objective import ExactObjective, make_objective


def brute_force_error(map_points: np.ndarray, scan_points: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """E by definition: every transformed scan point against every map point, no tree."""
    errors = []
    for x, y, alpha in poses:
        rotation = np.array([[np.cos(alpha), -np.sin(alpha)], [np.sin(alpha), np.cos(alpha)]])
        world = scan_points @ rotation.T + np.array([x, y])
        squared = np.square(world[:, None, :] - map_points[None, :, :]).sum(axis=2)
        errors.append(squared.min(axis=1).sum())
    return np.array(errors)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_equals_brute_force_on_random_data(seed: int) -> None:
    rng = np.random.default_rng(seed)
    map_points = rng.uniform(-5, 5, size=(60, 2))
    scan_points = rng.uniform(-3, 3, size=(25, 2))
    poses = np.column_stack([rng.uniform(-6, 6, size=(9, 2)), rng.uniform(-np.pi, np.pi, size=9)])
    objective = ExactObjective(map_points, scan_points)
    np.testing.assert_allclose(objective(poses), brute_force_error(map_points, scan_points, poses), rtol=1e-12)


def test_exact_is_zero_when_the_scan_is_the_map_seen_from_its_pose() -> None:
    rng = np.random.default_rng(3)
    scan_points = rng.uniform(-4, 4, size=(40, 2))
    pose = np.array([1.5, -2.0, 0.7])
    rotation = np.array([[np.cos(pose[2]), -np.sin(pose[2])], [np.sin(pose[2]), np.cos(pose[2])]])
    map_points = scan_points @ rotation.T + pose[:2]
    assert ExactObjective(map_points, scan_points)(pose[None])[0] == pytest.approx(0.0, abs=1e-20)


def test_exact_population_of_one_and_many() -> None:
    rng = np.random.default_rng(4)
    objective = ExactObjective(rng.uniform(-5, 5, size=(50, 2)), rng.uniform(-2, 2, size=(10, 2)))
    poses = np.column_stack([rng.uniform(-5, 5, size=(100, 2)), rng.uniform(-np.pi, np.pi, size=100)])
    together = objective(poses)
    assert together.shape == (100,)
    one_by_one = np.concatenate([objective(pose[None]) for pose in poses])
    np.testing.assert_allclose(together, one_by_one, rtol=1e-14)


def test_make_objective_knows_both_backends_and_refuses_others() -> None:
    map_points = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    scan_points = np.array([[0.5, 0.5]])
    assert isinstance(make_objective("exact", map_points, scan_points), ExactObjective)
    with pytest.raises(ValueError, match="unknown objective"):
        make_objective("voronoi", map_points, scan_points)
