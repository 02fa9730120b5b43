"""bnb's coupled bound: a lower bound of E over small nodes (against 4,000 exact E in each), tighter than the
per-point bound near the optimum, and the certified E* the same with it as without it (fewer nodes)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_bnb import _random_poses_of, certify, small_instance

import slambench
from slambench.algorithms.bnb_bounds import ExactEnergy
from slambench.algorithms.bnb_coupled import MAX_CELLS
from slambench.search import bound_grids
from slambench.search.block_lists import BLOCK_SIZES
from slambench.search.kernels import parse_kernel


@pytest.fixture(scope="module")
def real_problem():
    return small_instance(slambench.load_problem("real", "global", objective="exact"), 0)


def small_nodes_near(pose: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Nodes of 0.5 mm to 5 cm and 0.001 to 1 degree, centred up to 15 cm and 2 degrees from `pose`."""
    centres = pose + rng.uniform(-1, 1, (count, 3)) * [0.15, 0.15, np.radians(2.0)]
    halves = np.column_stack(
        [
            10 ** rng.uniform(np.log10(5e-4), np.log10(0.05), count),
            10 ** rng.uniform(np.log10(5e-4), np.log10(0.05), count),
            np.radians(10 ** rng.uniform(-3, 0, count)),
        ]
    )
    return np.column_stack([centres, halves])


def test_the_coupled_bound_never_exceeds_the_exact_e_in_its_node(real_problem):
    energy = ExactEnergy(real_problem, bound_grids.grids_for(real_problem.map_points, 0.05)[0])
    rng = np.random.default_rng(3)
    nodes = small_nodes_near(real_problem.truth, 24, rng)
    coupled, centre, complete = energy._coupled_bounds(np.ascontiguousarray(nodes))
    for node, bound in zip(nodes, coupled, strict=True):
        assert bound <= real_problem.exact_error(_random_poses_of(node, 4_000, rng)).min(), node
    np.testing.assert_allclose(centre[complete], real_problem.exact_error(nodes[complete, :3]), rtol=1e-9)
    lower, upper, _ = energy.bounds(nodes)  # what bnb uses: the larger of the two, so a bound too
    assert np.all(lower >= coupled * (1 - 1e-12))
    np.testing.assert_allclose(upper, real_problem.exact_error(nodes[:, :3]), rtol=1e-9)  # exact at small nodes


def test_near_the_optimum_the_coupled_bound_is_the_tighter(real_problem):
    grids = bound_grids.grids_for(real_problem.map_points, 0.05)[0]
    optimum = certify(real_problem).best_pose
    node = np.array([[*optimum, 0.002, 0.002, np.radians(0.02)]])  # 4 mm x 4 mm x 0.04 degree at the optimum
    per_point, _, _ = ExactEnergy(real_problem, grids, coupled=False).bounds(node)
    coupled, _, _ = ExactEnergy(real_problem, grids).bounds(node)
    at_centre = real_problem.exact_error(optimum)[0]
    # each point moved on its own loses about 2 h sum(d_i); together the residuals cancel in E's gradient
    assert at_centre - coupled[0] < 0.1 * (at_centre - per_point[0])


def test_the_coupled_bound_is_the_squared_kernels_only(real_problem):
    grids = bound_grids.grids_for(real_problem.map_points, 0.05)[0]
    huber = dataclasses.replace(real_problem, kernel=parse_kernel({"name": "huber", "delta": 0.1}))
    assert not ExactEnergy(huber, grids).coupled and ExactEnergy(real_problem, grids).coupled


def test_the_certified_optimum_is_the_same_with_fewer_nodes(real_problem):
    coupled = certify(real_problem.fresh())
    per_point = certify(real_problem.fresh(), bound="per-point")
    assert coupled.certified and per_point.certified
    assert coupled.best_error == pytest.approx(per_point.best_error, rel=0.01)
    assert coupled.nodes_expanded < per_point.nodes_expanded


def test_the_coupled_bound_holds_at_the_vertices_of_many_nodes(real_problem):
    # the plane through a reach box's corners is tight at its corners: the node's vertices (every coordinate at an
    # end of its interval) are where a wrong plane would show first, on 300 nodes of 1 to 20 mm near the optimum
    energy = ExactEnergy(real_problem, bound_grids.grids_for(real_problem.map_points, 0.05)[0])
    rng = np.random.default_rng(11)
    centres = real_problem.truth + rng.uniform(-1, 1, (300, 3)) * [0.1, 0.1, np.radians(1.0)]
    halves = np.column_stack(
        [10 ** rng.uniform(-3, np.log10(0.02), 300), 10 ** rng.uniform(-3, np.log10(0.02), 300)]
        + [np.radians(10 ** rng.uniform(-2.5, -0.5, 300))]
    )
    nodes = np.ascontiguousarray(np.column_stack([centres, halves]))
    bounds, _, _ = energy._coupled_bounds(nodes)
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1], indexing="ij")).reshape(3, -1).T
    for node, bound in zip(nodes, bounds, strict=True):
        poses = np.concatenate([node[:3] + signs * node[3:], _random_poses_of(node, 300, rng)])
        assert bound <= real_problem.exact_error(poses).min() * (1 + 1e-12), node


def test_a_block_list_gives_the_bound_of_its_cells_lists(real_problem):
    # a block's list holds what its cells' lists do for positions in it, so a reach box read through its block gets
    # the bound it gets from its cells, to the bit (blocks of up to 3 cells a side only cover boxes the cells' path
    # reads too: at most MAX_CELLS = 9 cells)
    assert max(BLOCK_SIZES) ** 2 <= MAX_CELLS
    grids = bound_grids.grids_for(real_problem.map_points, 0.05)[0]
    cells = dataclasses.replace(grids, block_offsets=np.zeros_like(grids.block_offsets))
    rng = np.random.default_rng(5)
    nodes = np.ascontiguousarray(small_nodes_near(real_problem.truth, 400, rng))
    with_blocks = ExactEnergy(real_problem, grids)._coupled_bounds(nodes)
    from_cells = ExactEnergy(real_problem, cells)._coupled_bounds(nodes)
    for ours, theirs in zip(with_blocks, from_cells, strict=True):
        assert np.array_equal(ours, theirs)
