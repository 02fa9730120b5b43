"""The bound grids' block lists: each holds the nearest map point of every point of its block of 2 x 2 or 3 x 3 cells
(against the KD-tree), once, with no candidate that another of the list beats at all four corners of the block; a
block with a cell without a list has none; the saved grids are refused when the block arrays are inconsistent."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from support.objective_maps import room_map

import slambench
from slambench.search import bound_grids
from slambench.search.block_lists import BLOCK_SIZES


@pytest.fixture(scope="module", params=["room", "artificial", "real"])
def grids(request: pytest.FixtureRequest) -> bound_grids.BoundGrids:
    points = room_map() if request.param == "room" else slambench.load_problem(request.param, "global").map_points
    return bound_grids.build_grids(points, bound_grids.default_cell(points))


def block_list(grids: bound_grids.BoundGrids, row: int, block: int) -> np.ndarray:
    return grids.block_candidates[grids.block_offsets[row, block] : grids.block_offsets[row, block + 1]]


@pytest.mark.parametrize("row", range(len(BLOCK_SIZES)))
def test_each_block_list_holds_the_nearest_map_point_of_every_point_of_its_block(grids, row):
    size = BLOCK_SIZES[row]
    rng = np.random.default_rng(row)
    ny, nx = grids.shape
    listed = np.flatnonzero(np.diff(grids.block_offsets[row]) > 0)
    blocks = rng.choice(listed, 10_000)
    # anywhere in the block, its corners and edges included
    offset = np.where(
        rng.random((len(blocks), 2)) < 0.1, rng.integers(0, 2, (len(blocks), 2)), rng.random((len(blocks), 2))
    )
    points = grids.origin + grids.cell * (np.column_stack([blocks % nx, blocks // nx]) + size * offset)
    exact, _ = cKDTree(grids.map_points).query(points)
    from_lists = np.array(
        [
            np.hypot(*(grids.map_points[block_list(grids, row, b)] - point).T).min()
            for b, point in zip(blocks, points, strict=True)
        ]
    )
    np.testing.assert_allclose(from_lists, exact, rtol=0, atol=1e-12)


@pytest.mark.parametrize("row", range(len(BLOCK_SIZES)))
def test_a_block_list_holds_each_point_once_and_none_beaten_at_its_four_corners(grids, row):
    size = BLOCK_SIZES[row]
    ny, nx = grids.shape
    corners = size * np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=float)
    listed = np.flatnonzero(np.diff(grids.block_offsets[row]) > 0)
    for b in listed[:: max(1, len(listed) // 2000)]:
        entries = block_list(grids, row, b)
        assert len(np.unique(entries)) == len(entries), b
        at = grids.origin + grids.cell * (np.array([b % nx, b // nx]) + corners)  # (4, 2)
        squared = ((at[None, :, :] - grids.map_points[entries][:, None, :]) ** 2).sum(axis=2)
        # [a, q]: a nearer than q at every corner, by more than the rounding of the corners' coordinates (a lattice
        # map has exact ties, which keep both)
        beaten = (squared[:, None, :] < squared[None, :, :] - 1e-12).all(axis=2)
        assert not beaten.any(), b


def test_a_block_has_a_list_exactly_when_all_its_cells_have_one(grids):
    ny, nx = grids.shape
    has_list = (np.diff(grids.offsets) > 0).reshape(ny, nx)
    for row, size in enumerate(BLOCK_SIZES):
        expected = np.zeros((ny, nx), dtype=bool)
        window = np.lib.stride_tricks.sliding_window_view(has_list, (size, size)).all(axis=(2, 3))
        expected[: ny - size + 1, : nx - size + 1] = window
        assert np.array_equal(np.diff(grids.block_offsets[row]).reshape(ny, nx) > 0, expected), size


def test_a_block_list_is_shorter_than_the_union_of_its_cells():
    points = slambench.load_problem("real", "global").map_points
    grids = bound_grids.build_grids(points, bound_grids.default_cell(points))
    ny, nx = grids.shape
    lengths = np.diff(grids.offsets).reshape(ny, nx)
    for row, size in enumerate(BLOCK_SIZES):
        block = np.diff(grids.block_offsets[row]).reshape(ny, nx)
        union = np.lib.stride_tricks.sliding_window_view(lengths, (size, size)).sum(axis=(2, 3))
        listed = block[: ny - size + 1, : nx - size + 1] > 0
        # each list was measured at under half its cells' entries on Killian's benchmark map
        assert block[: ny - size + 1, : nx - size + 1][listed].sum() < 0.5 * union[listed].sum(), size


def test_saved_grids_with_inconsistent_block_lists_are_refused():
    points = room_map()
    grids = bound_grids.build_grids(points, bound_grids.default_cell(points))
    arrays = grids.arrays()
    assert bound_grids.BoundGrids.from_arrays(arrays, points) is not None
    offsets = arrays["block_offsets"]
    broken = offsets.copy()
    broken[1, 0] += 1  # a row that does not start where the previous one ends
    assert bound_grids.BoundGrids.from_arrays({**arrays, "block_offsets": broken}, points) is None
    assert bound_grids.BoundGrids.from_arrays({**arrays, "block_offsets": offsets[:-1]}, points) is None
    assert bound_grids.BoundGrids.from_arrays({**arrays, "block_offsets": offsets.astype(np.int64)}, points) is None
    wrong = arrays["block_candidates"].copy()
    wrong[0] = len(points)  # no such map point
    assert bound_grids.BoundGrids.from_arrays({**arrays, "block_candidates": wrong}, points) is None
    missing = {key: value for key, value in arrays.items() if key != "block_candidates"}
    assert bound_grids.BoundGrids.from_arrays(missing, points) is None
