"""The distance-field backend: accuracy against the exact backend on the four maps, points far beyond
the map, the disk cache, the memory bound, population sizes and determinism."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize
from support.objective_maps import global_poses, local_poses, room_map, room_scan

from slambench.geometry import pose_errors
from slambench.search.field import FieldObjective, field_for
from slambench.search.field_build import MAX_FIELD_BYTES
from slambench.search.field_layout import FIELD_VERSION, DistanceField
from slambench.search.objective import ExactObjective, make_objective
from slambench.search.problem import Problem


def max_relative_error(problem: Problem, poses: np.ndarray) -> float:
    exact = problem.exact_error(poses)
    return float(np.max(np.abs(problem.objective(poses) - exact) / exact))


def test_field_is_within_one_percent_at_random_global_poses(field_problem: Problem) -> None:
    assert isinstance(field_problem.objective, FieldObjective)
    assert max_relative_error(field_problem, global_poses(field_problem, 1000, seed=11)) <= 0.01


def test_field_is_within_three_percent_near_the_ground_truth(field_problem: Problem) -> None:
    assert max_relative_error(field_problem, local_poses(field_problem, 1000, seed=12)) <= 0.03


def test_field_minimiser_matches_the_exact_minimiser(field_problem: Problem) -> None:
    def minimiser(objective) -> np.ndarray:
        simplex = field_problem.truth + np.vstack([np.zeros(3), 0.02 * np.eye(3)])
        result = minimize(
            lambda pose: objective(pose[None])[0],
            field_problem.truth,
            method="Nelder-Mead",
            options={"initial_simplex": simplex, "maxiter": 400, "xatol": 1e-5, "fatol": 1e-10},
        )
        return result.x

    exact = minimiser(field_problem.exact_error)
    fast = minimiser(field_problem.objective)
    translation, rotation = pose_errors(fast[None], exact)
    assert translation[0] <= 0.01
    assert rotation[0] <= np.deg2rad(0.1)


def test_field_size_is_within_the_bound(field_problem: Problem) -> None:
    assert field_problem.objective.field.nbytes <= MAX_FIELD_BYTES


def test_points_far_beyond_the_field_get_their_true_distance() -> None:
    map_points, scan_points = room_map(), room_scan(seed=1)
    fast, exact = FieldObjective(map_points, scan_points), ExactObjective(map_points, scan_points)
    rng = np.random.default_rng(5)
    # Poses 20 to 300 m away from the room in every direction: every scan point is beyond the field.
    bearing = rng.uniform(-np.pi, np.pi, 50)
    distance = rng.uniform(20, 300, 50)
    far = np.column_stack([4 + distance * np.cos(bearing), 3 + distance * np.sin(bearing), rng.uniform(-3, 3, 50)])
    np.testing.assert_allclose(fast(far), exact(far), rtol=1e-4)
    # Poses at the edge of the room's box: some points inside the field, some beyond it.
    edge = np.column_stack([rng.uniform(-2, 10, 200), rng.uniform(-2, 8, 200), rng.uniform(-3, 3, 200)])
    edge[:, 0] += np.where(rng.random(200) < 0.5, -7.5, 7.5)
    relative = np.abs(fast(edge) - exact(edge)) / exact(edge)
    assert relative.max() <= 0.01


def test_population_of_one_and_of_many_agree_with_pose_by_pose_evaluation() -> None:
    map_points, scan_points = room_map(), room_scan(seed=2)
    objective = FieldObjective(map_points, scan_points)
    poses = np.column_stack([np.random.default_rng(6).uniform(-1, 9, size=(300, 2)), np.linspace(-3, 3, 300)])
    together = objective(poses)
    assert together.shape == (300,) and together.dtype == np.float64
    one_by_one = np.concatenate([objective(pose) for pose in poses])  # a single (3,) pose is a population of 1
    np.testing.assert_allclose(together, one_by_one, rtol=1e-12)
    assert objective(poses[:0]).shape == (0,)


def test_field_is_deterministic_and_marks_non_finite_poses() -> None:
    map_points, scan_points = room_map(), room_scan(seed=3)
    poses = np.column_stack([np.random.default_rng(7).uniform(0, 8, size=(40, 2)), np.zeros(40)])
    first = FieldObjective(map_points, scan_points)(poses)
    again = FieldObjective(map_points, scan_points)(poses)  # the second one comes from the disk cache
    assert np.array_equal(first, again)
    poses[3, 2] = np.nan
    marked = FieldObjective(map_points, scan_points)(poses)
    assert np.isnan(marked[3])
    assert np.array_equal(np.delete(marked, 3), np.delete(first, 3))


def test_make_objective_builds_the_field_backend() -> None:
    assert isinstance(make_objective("field", room_map(), room_scan()), FieldObjective)


def _cache_files(folder: Path) -> list[Path]:
    return sorted(folder.glob("field-*.npz"))


def test_second_construction_loads_the_field_from_the_cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SLAMBENCH_CACHE", str(tmp_path))
    map_points, scan_points = room_map(), room_scan(seed=4)
    first = FieldObjective(map_points, scan_points)
    assert not first.loaded_from_cache
    assert len(_cache_files(tmp_path)) == 1
    second = FieldObjective(map_points, scan_points)
    assert second.loaded_from_cache
    for name, value in first.field.arrays().items():
        assert np.array_equal(value, second.field.arrays()[name]), name
    # Another map is another field.
    FieldObjective(map_points[::2], scan_points)
    assert len(_cache_files(tmp_path)) == 2


def test_another_process_loads_the_cached_field(tmp_path: Path) -> None:
    script = (
        "import numpy as np, sys; sys.path.insert(0, sys.argv[1]); "
        "from support.objective_maps import room_map, room_scan; "
        "from slambench.search.field import FieldObjective; "
        "print(FieldObjective(room_map(), room_scan(seed=5)).loaded_from_cache)"
    )
    environment = {**os.environ, "SLAMBENCH_CACHE": str(tmp_path)}
    tests = str(Path(__file__).parents[1])  # the folder of the support package
    command = [sys.executable, "-c", script, tests]
    runs = [subprocess.run(command, env=environment, capture_output=True, text=True, check=True) for _ in range(2)]
    assert [run.stdout.strip() for run in runs] == ["False", "True"]


@pytest.mark.parametrize("damage", ["garbage", "truncated", "empty", "wrong-arrays"])
def test_a_damaged_cache_file_is_rebuilt(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, damage: str) -> None:
    monkeypatch.setenv("SLAMBENCH_CACHE", str(tmp_path))
    map_points, scan_points = room_map(), room_scan(seed=6)
    poses = np.column_stack([np.random.default_rng(8).uniform(0, 8, size=(20, 2)), np.ones(20)])
    expected = FieldObjective(map_points, scan_points)(poses)
    (path,) = _cache_files(tmp_path)
    if damage == "garbage":
        path.write_bytes(b"PK\x03\x04 not a zip archive at all")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "empty":
        path.write_bytes(b"")
    else:
        np.savez(path, version=np.array(1), pairs=np.arange(5))
    rebuilt = FieldObjective(map_points, scan_points)
    assert not rebuilt.loaded_from_cache
    assert np.array_equal(rebuilt(poses), expected)
    assert FieldObjective(map_points, scan_points).loaded_from_cache  # the rebuilt file is sound again


def test_a_cached_field_with_out_of_range_indices_is_refused() -> None:
    # The kernel does not check bounds: a parseable but inconsistent file must never reach it.
    map_points = room_map()
    field, _ = field_for(map_points, reach=6.0)
    arrays = field.arrays()
    assert DistanceField.from_arrays(arrays, map_points) is not None
    bad_pairs = arrays["pairs"].copy()
    bad_pairs[0] = np.iinfo(bad_pairs.dtype).max
    assert DistanceField.from_arrays({**arrays, "pairs": bad_pairs}, map_points) is None
    for name in ("blocks", "tiles"):
        refined = np.flatnonzero(arrays[name].ravel() & 1)
        assert refined.size, name  # the room has refined blocks and fine tiles
        bad_words = arrays[name].copy()
        bad_words.ravel()[refined[0]] = np.iinfo(bad_words.dtype).max  # an offset past the end
        assert DistanceField.from_arrays({**arrays, name: bad_words}, map_points) is None
        bad_inline = arrays[name].copy()
        bad_inline.ravel()[refined[0]] = bad_inline.dtype.type(np.iinfo(bad_inline.dtype).max - 1)  # a bad pair
        assert DistanceField.from_arrays({**arrays, name: bad_inline}, map_points) is None
    assert DistanceField.from_arrays(arrays, map_points + 1.0) is None
    newer = np.array(FIELD_VERSION + 1)
    assert DistanceField.from_arrays({**arrays, "version": newer}, map_points) is None
