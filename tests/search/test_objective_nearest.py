"""ICP's nearest-neighbour pass through the bound grids (slambench.search.nearest.GridNearest) against the
KD-tree, and when ExactObjective.nearest uses it."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from support.objective_maps import room_map, room_scan

import slambench
from slambench.algorithms.base import create
from slambench.engine.loop import iterate
from slambench.search import bound_grids, objective
from slambench.search.nearest import Buckets, FarLists, GridNearest
from slambench.search.objective import ExactObjective
from slambench.store.cache import MemoryCache


@pytest.fixture(scope="module", params=["room", "artificial", "real"])
def map_points(request: pytest.FixtureRequest) -> np.ndarray:
    if request.param == "room":
        return room_map()
    return slambench.load_problem(request.param, "global").map_points


@pytest.fixture(scope="module")
def grid_nearest(map_points: np.ndarray) -> GridNearest:
    grids, _ = bound_grids.grids_for(map_points, bound_grids.default_cell(map_points))
    return GridNearest(grids)


def query_points(map_points: np.ndarray, seed: int) -> np.ndarray:
    """On map points, within centimetres and metres of them, anywhere in the map's box, and far beyond it."""
    rng = np.random.default_rng(seed)
    low, high = map_points.min(axis=0), map_points.max(axis=0)
    extent = high - low
    picks = map_points[rng.integers(len(map_points), size=3000)]
    return np.concatenate(
        [
            picks[:200],
            picks[:1000] + rng.normal(scale=0.03, size=(1000, 2)),
            picks[1000:2000] + rng.normal(scale=1.5, size=(1000, 2)),
            rng.uniform(low, high, size=(3000, 2)),
            rng.uniform(low - 0.5 * extent - 5.0, high + 0.5 * extent + 5.0, size=(3000, 2)),
            rng.uniform(low - 40.0, high + 40.0, size=(500, 2)),
        ]
    )


def paths(grid_nearest: GridNearest, world: np.ndarray) -> np.ndarray:
    """Which search answers each point: 0 the grids' list, 1 the far list, 2 the buckets."""

    def has_list(origin, cell, shape, offsets):
        cells = np.floor((world - origin) / cell).astype(np.int64)
        ny, nx = shape
        inside = (cells[:, 0] >= 0) & (cells[:, 0] < nx) & (cells[:, 1] >= 0) & (cells[:, 1] < ny)
        at = np.where(inside, cells[:, 1] * nx + cells[:, 0], 0)
        return inside & (offsets[at + 1] > offsets[at])

    g, f = grid_nearest.grids, grid_nearest.far
    fine = has_list(g.origin, g.cell, g.shape, g.offsets)
    far = has_list(f.origin, f.cell, f.shape, f.offsets)
    return np.where(fine, 0, np.where(far, 1, 2))


def assert_same_nearest(map_points, world, distances, indices, tree_distances, tree_indices) -> None:
    """The same point as the KD-tree, or (an exact tie) another one exactly as far, and its true distance."""
    np.testing.assert_allclose(distances, tree_distances, rtol=0.0, atol=1e-12)
    own = np.hypot(*(world - map_points[indices]).T)
    np.testing.assert_allclose(distances, own, rtol=0.0, atol=1e-12)
    differ = indices != tree_indices
    tree_own = np.hypot(*(world[differ] - map_points[tree_indices[differ]]).T)
    assert np.array_equal(own[differ], tree_own), "a different point that is not a tie"


@pytest.mark.parametrize("seed", [0, 1])
def test_grid_nearest_equals_the_kd_tree_near_and_far(map_points, grid_nearest, seed: int) -> None:
    world = query_points(map_points, seed)
    assert set(np.unique(paths(grid_nearest, world))) == {0, 1, 2}, "every search path is exercised"
    distances, indices = grid_nearest.query(world)
    tree_distances, tree_indices = ExactObjective(map_points, map_points[:1]).tree.query(world)
    assert indices.shape == distances.shape == (len(world),)
    assert_same_nearest(map_points, world, distances, indices, tree_distances, tree_indices)


def test_grid_nearest_equals_the_kd_tree_over_a_scan_at_random_poses(grid_nearest, map_points) -> None:
    """As ICP queries it: one scan, transformed, per call (a (k, 2) array), an empty one too."""
    rng = np.random.default_rng(5)
    tree = ExactObjective(map_points, map_points[:1]).tree
    low, high = map_points.min(axis=0), map_points.max(axis=0)
    for pose in np.column_stack([rng.uniform(low, high, size=(20, 2)), rng.uniform(-np.pi, np.pi, 20)]):
        world = slambench.geometry.transform_points(pose[None], room_scan(int(rng.integers(100))))[0]
        assert_same_nearest(map_points, world, *grid_nearest.query(world), *tree.query(world))
    distances, indices = grid_nearest.query(np.empty((0, 2)))
    assert distances.shape == indices.shape == (0,)


def test_an_exact_tie_gives_either_point_at_the_common_distance() -> None:
    map_points = np.array([[0.0, 0.0], [2.0, 0.0], [1.0, 5.0]])
    grids = bound_grids.build_grids(map_points, 0.1)
    distances, indices = GridNearest(grids).query(np.array([[1.0, 0.0], [1.0, -30.0]]))
    assert distances.tolist() == [1.0, np.hypot(1.0, 30.0)]
    assert set(indices.tolist()) <= {0, 1}


def test_far_lists_hold_only_points_facing_their_cell() -> None:
    """Far from a straight wall, a coarse cell keeps about its own width of wall, not the whole arc of
    points within d + 2 half-diagonals (a few metres of wall at 5 cm spacing)."""
    wall = np.column_stack([np.arange(-20.0, 20.0, 0.05), np.zeros(800)])
    far = FarLists.of(wall, Buckets.of(wall))
    ny, nx = far.shape
    row = int((6.0 - far.origin[1]) / far.cell)  # cells 6 m from the wall
    lengths = np.diff(far.offsets)[row * nx : (row + 1) * nx]
    assert lengths.min() > 0 and lengths.max() <= 2 * far.cell / 0.05 + 3


def test_exact_objective_uses_only_cached_grids_and_never_builds_them(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("SLAMBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(bound_grids, "MEMORY", MemoryCache(4))
    monkeypatch.setattr(objective, "GRIDS_RECHECK_S", 0.0)
    map_points, scan = room_map() + [0.37, -1.1], room_scan(3)
    exact = ExactObjective(map_points, scan)
    world = slambench.geometry.transform_points(np.array([[2.0, 3.0, 0.4]]), scan)[0]
    tree_result = exact.tree.query(world)
    assert_same_nearest(map_points, world, *exact.nearest(world), *tree_result)
    assert exact.grid_nearest is None and not list(tmp_path.glob("bnb-grids-*.npz")), "nothing built"
    bound_grids.grids_for(map_points, bound_grids.default_cell(map_points))  # as bnb would
    monkeypatch.setattr(bound_grids, "MEMORY", MemoryCache(4))  # another process: only the disk holds them
    assert_same_nearest(map_points, world, *exact.nearest(world), *tree_result)
    assert exact.grid_nearest is not None
    copy = pickle.loads(pickle.dumps(exact))
    assert copy.grid_nearest is None, "the grids stay in the cache, not in a pickle"


def test_exact_objective_looks_for_the_grids_at_most_every_recheck_interval(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("SLAMBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(bound_grids, "MEMORY", MemoryCache(4))
    monkeypatch.setattr(objective, "GRIDS_RECHECK_S", 3600.0)
    map_points = room_map() + [1.9, 0.2]
    exact = ExactObjective(map_points, room_scan(4))
    exact.nearest(map_points[:5])
    bound_grids.grids_for(map_points, bound_grids.default_cell(map_points))
    exact.nearest(map_points[:5])
    assert exact.grid_nearest is None, "within the interval the KD-tree answers without looking again"


@pytest.mark.parametrize("name", ["multistart-icp", "icp"])
def test_icp_runs_are_identical_with_and_without_the_grids(monkeypatch, tmp_path, name: str) -> None:
    monkeypatch.setenv("SLAMBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(bound_grids, "MEMORY", MemoryCache(4))
    problem = slambench.load_problem("real", "global")

    def rows(problem):
        run = iterate(create(name, {}), problem.fresh(), np.random.default_rng(3), population=30, generations=20)
        return [(r.best_error, r.mean_error, r.evaluations, *r.best_so_far_pose) for r in run]

    monkeypatch.setattr(problem, "exact", ExactObjective(problem.map_points, problem.scan_points))
    without = rows(problem)
    assert problem.exact.grid_nearest is None
    bound_grids.grids_for(problem.map_points, bound_grids.default_cell(problem.map_points))
    monkeypatch.setattr(problem, "exact", ExactObjective(problem.map_points, problem.scan_points))
    with_grids = rows(problem)
    assert problem.exact.grid_nearest is not None
    assert with_grids == without
