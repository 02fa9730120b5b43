"""bnb under every kernel: its E equals a dense search refined locally on 12 small instances, its lower bound of
rho never exceeds the exact kernel E at 10,000 poses per node; and its certificate means gap_reached <= gap
(the noise-free lattice of issue 19, where the queue empties with the gap not reached)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_bnb import BOXES_PER_MAP, assert_matches_the_dense_search, assert_node_bounds_hold, certify
from test_bnb import small_instance as squared_small_instance

import slambench
from slambench.algorithms.bnb_bounds import ExactEnergy
from slambench.search import bound_grids
from slambench.search.kernels import Kernel, parse_kernel
from slambench.search.objective import ExactObjective
from slambench.search.problem import Problem

# The robust kernels' basins are narrower than the squared one's: the lattice's 10 best poses, refined, miss the
# minimum on 3 of these 48 instances (measured); its 60 best find bnb's E to 1e-11 on all of them.
REFINED_ROBUST = 60
ROBUST_KERNELS = [
    {"name": "truncated", "c": 0.3},
    {"name": "huber", "delta": 0.1},
    {"name": "cauchy", "c": 0.2},
    {"name": "likelihood"},
]


def under(problem: Problem, kernel: Kernel) -> Problem:
    """The problem with its objectives (exact) summing `kernel`, resolved for a 30 m sensor."""
    kernel = kernel.resolved(30.0)
    exact = ExactObjective(problem.map_points, problem.scan_points, kernel)
    return dataclasses.replace(
        problem,
        objective=exact,
        exact=exact,
        kernel=kernel,
        truth_error=float(exact(problem.truth[None, :])[0]),
        evaluations=0,
    )


@pytest.fixture(scope="module")
def embedded_problems() -> dict[str, Problem]:
    return {name: slambench.load_problem(name, "global", objective="exact") for name in ("artificial", "real")}


@pytest.mark.parametrize("spec", ROBUST_KERNELS, ids=lambda spec: spec["name"])
@pytest.mark.parametrize("index", range(BOXES_PER_MAP))
@pytest.mark.parametrize("name", ["artificial", "real"])
def test_bnb_equals_a_dense_search_under_every_kernel(name, index, spec, embedded_problems):
    # 2 maps x 6 boxes = 12 small instances per kernel (the squared kernel's are test_bnb.py's)
    problem = under(squared_small_instance(embedded_problems[name], index), parse_kernel(spec))
    assert_matches_the_dense_search(problem, refined=REFINED_ROBUST)


@pytest.mark.parametrize("spec", ROBUST_KERNELS, ids=lambda spec: spec["name"])
@pytest.mark.parametrize(("name", "cell"), [("real", 0.05), ("artificial", 0.1)])
def test_the_lower_bound_of_rho_never_exceeds_the_exact_kernel_e(name, cell, spec, embedded_problems):
    problem = under(squared_small_instance(embedded_problems[name], 0), parse_kernel(spec))
    if name == "artificial":  # as test_bnb.py: half the scan, fewer nodes
        problem = under(dataclasses.replace(problem, scan_points=problem.scan_points[::2]), problem.kernel)
    energy = ExactEnergy(problem, bound_grids.grids_for(problem.map_points, cell)[0])
    nodes, _ = assert_node_bounds_hold(problem, energy, few=name == "artificial")
    np.testing.assert_allclose(energy(nodes[:, :3]), problem.exact_error(nodes[:, :3]), rtol=1e-9)


def test_the_squared_kernels_bounds_are_todays(embedded_problems):
    problem = squared_small_instance(embedded_problems["real"], 1)
    assert problem.kernel.is_squared
    squared = under(problem, parse_kernel("squared"))
    grids = bound_grids.grids_for(problem.map_points, 0.05)[0]
    nodes = np.array([[*problem.truth, 0.01, 0.01, 0.001], [*problem.truth, 0.5, 0.4, 0.1]])
    today = ExactEnergy(problem, grids).bounds(nodes)
    again = ExactEnergy(squared, grids).bounds(nodes)
    for a, b in zip(today, again, strict=True):
        assert np.array_equal(a, b)


def lattice_instance() -> Problem:
    """Noise-free data with an exact symmetry: a square lattice of points 6 cm apart, and a scan of lattice
    points taken from a lattice node, so that E is 0 (to rounding) at every node of the lattice in the box."""
    spacing = 0.06
    axis = np.arange(-20, 21) * spacing
    map_points = np.stack(np.meshgrid(axis, axis, indexing="ij"), axis=-1).reshape(-1, 2)
    truth = np.array([0.0, 0.0, 0.0])
    near = np.hypot(map_points[:, 0], map_points[:, 1]) <= 0.5
    scan = map_points[near] + np.array([1e-10, -1e-10])  # a rounding's worth off the lattice: E* about 1e-19
    exact = ExactObjective(map_points, scan)
    lower, upper = truth - [0.1, 0.1, 0.05], truth + [0.1, 0.1, 0.05]
    return Problem(
        name="lattice",
        kind="local",
        map_points=map_points,
        scan_points=scan,
        truth=truth,
        lower=lower,
        upper=upper,
        objective_kind="exact",
        objective=exact,
        exact=exact,
        truth_error=float(exact(truth[None, :])[0]),
    )


def test_certified_means_the_gap_was_reached_on_the_symmetric_lattice():
    problem = lattice_instance()
    algorithm = certify(problem)
    assert algorithm.finished
    # twins of the optimum lie 6 cm away (outside the 5 cm ball), with E as small as E*
    twin = algorithm.best_pose + np.array([0.06, 0.0, 0.0])
    assert problem.exact_error(twin)[0] <= max(algorithm.best_error, 1e-15)
    assert algorithm.certified == (algorithm.gap_reached <= 0.01)
    assert algorithm.certified == (algorithm.lower_bound >= (1 - 0.01) * algorithm.best_error)
    if algorithm.exhausted and not algorithm.certified:
        assert algorithm.gap_reached > 0.01  # and it says what was reached
