"""The three levels of the distance field (blocks, tiles, fine cells): each is accurate in the squares it
serves and at its edges with the others, the field never underestimates, and the fast path of E (poses
whose scan stays inside the grid) agrees with the point-by-point path."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from support.objective_maps import room_map, room_scan

from slambench.search import field_energy
from slambench.search.field import FieldObjective, field_for, squared_distances
from slambench.search.field_build import COARSE_TOLERANCE
from slambench.search.field_layout import BLOCK, TILE, DistanceField

REACH = 6.0


@pytest.fixture(scope="module")
def room_field() -> DistanceField:
    field, _ = field_for(room_map(), REACH)
    return field


def levels(field: DistanceField, points: np.ndarray) -> np.ndarray:
    """0, 1 or 2: whether each world point is served by a whole block, a whole tile or a fine cell."""
    cells = np.floor((points - field.origin) / field.cell).astype(np.int64)
    block_words = field.blocks[cells[:, 1] // (TILE * BLOCK), cells[:, 0] // (TILE * BLOCK)]
    refined = (block_words & 1).astype(bool)
    tile_at = (cells[:, 1] // TILE % BLOCK) * BLOCK + cells[:, 0] // TILE % BLOCK
    tile_words = field.tiles[np.where(refined, (block_words >> 1).astype(np.int64) + tile_at, 0)]
    return np.where(refined, 1 + (tile_words & 1).astype(np.int64), 0)


def relative_errors(field: DistanceField, points: np.ndarray) -> np.ndarray:
    exact, _ = cKDTree(room_map()).query(points)
    values = squared_distances(field, points)
    assert np.all(values >= exact**2 * (1 - 1e-12))  # candidates are map points: never below the nearest one
    return (values - exact**2) / (exact**2 + field.cell**2)


def inner_points(field: DistanceField, count: int, seed: int) -> np.ndarray:
    """Uniform points of the grid, a fine cell away from its outer edge."""
    size = np.array(field.blocks.shape[::-1]) * field.block_size
    rng = np.random.default_rng(seed)
    return field.origin + rng.uniform(field.cell, size - field.cell, size=(count, 2))


def test_the_room_field_uses_all_three_levels(room_field: DistanceField) -> None:
    counts = np.bincount(levels(room_field, inner_points(room_field, 20000, seed=1)), minlength=3)
    assert np.all(counts > 200), counts
    # The ring far from the room, which only the scan's reach needs, is served by whole blocks.
    assert counts[0] > max(counts[1], counts[2])


@pytest.mark.parametrize(("level", "worst"), [(0, 2 * COARSE_TOLERANCE), (1, 0.1), (2, 0.1)])
def test_each_level_is_accurate_in_the_squares_it_serves(room_field: DistanceField, level: int, worst: float) -> None:
    # A square's pair is checked at its samples only; between them a third map point can be the nearest,
    # so a few points of tiles and fine cells (near walls, where the floor cell^2 dominates) are worse.
    points = inner_points(room_field, 40000, seed=2 + level)
    errors = relative_errors(room_field, points[levels(room_field, points) == level])
    assert errors.size > 200
    assert np.quantile(errors, 0.99) <= COARSE_TOLERANCE
    assert errors.max() <= worst


def test_the_edges_between_a_whole_block_and_a_refined_one_are_accurate(room_field: DistanceField) -> None:
    refined = (room_field.blocks & 1).astype(bool)
    rows, cols = np.nonzero(refined[:, :-1] != refined[:, 1:])  # vertical edges between the two kinds
    assert rows.size > 0
    rng = np.random.default_rng(9)
    along = rng.uniform(0, 1, size=(rows.size, 20))
    x = np.repeat(room_field.origin[0] + (cols + 1) * room_field.block_size, 20)
    y = room_field.origin[1] + ((rows[:, None] + along) * room_field.block_size).ravel()
    for side in (-1e-7, 1e-7):  # just left and just right of each edge
        points = np.column_stack([x + side, y])
        assert relative_errors(room_field, points).max() <= 2 * COARSE_TOLERANCE


def test_the_fast_path_agrees_with_the_point_by_point_path() -> None:
    # Poses whose scan stays inside the grid take the vectorised loop; told that the scan reaches farther,
    # the kernel sends the same poses point by point through the path for scans crossing the grid's edge.
    objective = FieldObjective(room_map(), room_scan(seed=3, reach=REACH))
    field = objective.field
    rng = np.random.default_rng(4)
    poses = np.column_stack([rng.uniform(0, 8, 200), rng.uniform(0, 6, 200), rng.uniform(-np.pi, np.pi, 200)])
    arguments = [objective._scan_x, objective._scan_y, objective._site_x, objective._site_y]

    def energies(reach: float) -> np.ndarray:
        return field_energy.energies(
            poses,
            *field.origin,
            field.cell,
            *arguments[:2],
            reach,
            *arguments[2:],
            field.blocks,
            field.tiles,
            field.pairs,
            field.boundary_sites,
        )

    fast = energies(objective._reach)
    np.testing.assert_array_equal(fast, objective(poses))
    np.testing.assert_allclose(energies(1e9), fast, rtol=1e-12)
