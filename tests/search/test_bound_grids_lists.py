"""The bound grids' candidate lists: each holds the nearest map point of every point of its cell (against the
KD-tree), and keeps no candidate that another of the list beats at all four corners of the cell."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree
from support.objective_maps import room_map

import slambench
from slambench.search import bound_grids


@pytest.fixture(scope="module", params=["room", "artificial", "real"])
def grids(request: pytest.FixtureRequest) -> bound_grids.BoundGrids:
    points = room_map() if request.param == "room" else slambench.load_problem(request.param, "global").map_points
    return bound_grids.build_grids(points, bound_grids.default_cell(points))


def listed_cells(grids: bound_grids.BoundGrids) -> np.ndarray:
    return np.flatnonzero(np.diff(grids.offsets) > 0)


def test_each_list_holds_the_nearest_map_point_of_every_point_of_its_cell(grids):
    rng = np.random.default_rng(0)
    ny, nx = grids.shape
    cells = rng.choice(listed_cells(grids), 20_000)
    # anywhere in the cell, its corners and edges included
    offset = np.where(
        rng.random((len(cells), 2)) < 0.1, rng.integers(0, 2, (len(cells), 2)), rng.random((len(cells), 2))
    )
    points = grids.origin + grids.cell * (np.column_stack([cells % nx, cells // nx]) + offset)
    exact, _ = cKDTree(grids.map_points).query(points)
    listed = np.array(
        [
            np.hypot(*(grids.map_points[grids.candidates[grids.offsets[c] : grids.offsets[c + 1]]] - point).T).min()
            for c, point in zip(cells, points, strict=True)
        ]
    )
    np.testing.assert_allclose(listed, exact, rtol=0, atol=1e-12)


def test_no_candidate_is_beaten_at_all_four_corners_by_another_of_its_list(grids):
    ny, nx = grids.shape
    corners = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], dtype=float)
    for c in listed_cells(grids)[:: max(1, len(listed_cells(grids)) // 3000)]:
        listed = grids.map_points[grids.candidates[grids.offsets[c] : grids.offsets[c + 1]]]
        at = grids.origin + grids.cell * (np.array([c % nx, c // nx]) + corners)  # (4, 2)
        squared = ((at[None, :, :] - listed[:, None, :]) ** 2).sum(axis=2)  # (candidates, corners)
        beaten = (squared[:, None, :] < squared[None, :, :]).all(axis=2)  # [a, q]: a nearer than q at every corner
        assert not beaten.any(), c


def test_a_wall_keeps_few_candidates_per_cell():
    points = slambench.load_problem("real", "global").map_points
    grids = bound_grids.build_grids(points, bound_grids.default_cell(points))
    lengths = np.diff(grids.offsets)
    assert lengths[lengths > 0].mean() < 2.5  # the unfiltered lists held 5.3 on Killian's benchmark map
