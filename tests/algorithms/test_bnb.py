"""bnb: its E equals a dense exhaustive search refined locally, its certificate holds, its bounds are bounds.

The small instances are boxes of 2 m x 2 m x 60 degrees on the embedded maps (always) and on the paper's
(when ../shared/paper-data is there), with every fourth scan point. The reference: a lattice of
15 x 15 x 15 poses over the box, its ten best refined by Nelder-Mead, all on the KD-tree objective
(independent of the bound grids).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import minimize

import slambench
from slambench.algorithms.base import create
from slambench.algorithms.bnb_bounds import ExactEnergy
from slambench.engine.loop import iterate
from slambench.errors import SlambenchError
from slambench.geometry import pose_errors
from slambench.search import bound_grids
from slambench.search.objective import ExactObjective
from slambench.search.problem import Problem
from slambench.store.cache import MemoryCache

BOXES_PER_MAP = 6
HALF_BOX = np.array([1.0, 1.0, math.radians(30.0)])
SCAN_STRIDE = 4
LATTICE = 15  # per axis: 14 cm and 4.3 degrees apart
REFINED = 10


def small_instance(problem: Problem, index: int) -> Problem:
    """A 2 m x 2 m x 60 degree box near the truth (not always containing it), every fourth scan point."""
    rng = np.random.default_rng(index)
    centre = problem.truth + rng.uniform(-1, 1, 3) * np.array([0.8, 0.8, math.radians(20.0)])
    scan = np.ascontiguousarray(problem.scan_points[::SCAN_STRIDE])
    exact = ExactObjective(problem.map_points, scan)
    return dataclasses.replace(
        problem,
        scan_points=scan,
        lower=centre - HALF_BOX,
        upper=centre + HALF_BOX,
        objective=exact,
        exact=exact,
        truth_error=float(exact(problem.truth[None, :])[0]),
        evaluations=0,
    )


def certify(problem: Problem, **params) -> object:
    algorithm = create("bnb", {"batch": 2048, **params})
    for _ in iterate(algorithm, problem, np.random.default_rng(0), population=30, generations=1, budget=10**7):
        pass
    return algorithm


def dense_reference(problem: Problem, refined: int = REFINED) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    """The lattice, its exact E, and the best E and pose after refining the lattice's best poses."""
    axes = [np.linspace(problem.lower[i], problem.upper[i], LATTICE) for i in range(3)]
    lattice = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = problem.exact_error(lattice)
    best_value, best_pose = math.inf, None
    bounds = list(zip(problem.lower, problem.upper, strict=True))
    for k in np.argsort(values)[:refined]:
        result = minimize(
            lambda q: float(problem.exact_error(q)[0]),
            lattice[k],
            method="Nelder-Mead",
            bounds=bounds,
            options={"xatol": 1e-6, "fatol": 1e-10, "maxfev": 400},
        )
        if result.fun < best_value:
            best_value, best_pose = float(result.fun), np.asarray(result.x)
    return lattice, values, best_value, best_pose


def farther_than_rho(poses: np.ndarray, centre: np.ndarray, rho_m: float = 0.05, rho_deg: float = 0.5) -> np.ndarray:
    translation, rotation = pose_errors(poses, centre)
    return (translation > rho_m) | (rotation > math.radians(rho_deg))


def assert_matches_the_dense_search(problem: Problem, mode: str = "ball", refined: int = REFINED) -> None:
    algorithm = certify(problem, mode=mode)
    assert algorithm.certified and algorithm.gap_reached <= 0.01
    found = float(problem.exact_error(algorithm.best_pose)[0])
    assert found == pytest.approx(algorithm.best_error, rel=1e-9)
    assert np.all(algorithm.best_pose >= problem.lower) and np.all(algorithm.best_pose <= problem.upper)
    lattice, values, reference, _ = dense_reference(problem, refined)
    # bnb's E equals the refined dense search's within the gap, in both directions
    assert found >= (1 - 0.01) * reference - 1e-12
    assert found <= reference / (1 - 0.01) + 1e-12
    # and the certificate holds on the lattice: nothing farther than rho is below (1 - gap) E*
    far = farther_than_rho(lattice, algorithm.best_pose)
    assert np.all(values[far] >= (1 - 0.01) * found * (1 - 1e-12))


@pytest.fixture(scope="module")
def embedded_problems() -> dict[str, Problem]:
    return {name: slambench.load_problem(name, "global", objective="exact") for name in ("artificial", "real")}


@pytest.mark.parametrize("index", range(BOXES_PER_MAP))
@pytest.mark.parametrize("name", ["artificial", "real"])
def test_bnb_equals_a_dense_search_on_the_embedded_maps(name, index, embedded_problems):
    assert_matches_the_dense_search(small_instance(embedded_problems[name], index))


@pytest.mark.slow
@pytest.mark.parametrize("index", range(BOXES_PER_MAP))
@pytest.mark.parametrize("name", ["paper-artificial", "paper-real"])
def test_bnb_equals_a_dense_search_on_the_papers_maps(name, index, paper_entries):
    problem = slambench.load_problem(paper_entries[name], "global", objective="exact")
    assert_matches_the_dense_search(small_instance(problem, 100 + index))


def test_relative_mode_is_within_the_gap_of_the_dense_search(embedded_problems):
    problem = small_instance(embedded_problems["real"], 0)
    problem = dataclasses.replace(
        problem, lower=problem.truth - [0.3, 0.3, 0.2], upper=problem.truth + [0.3, 0.3, 0.2], evaluations=0
    )
    algorithm = certify(problem, mode="relative")
    assert algorithm.certified
    _, _, reference, _ = dense_reference(problem)
    assert (1 - 0.01) * algorithm.best_error <= reference * (1 + 1e-12)
    assert algorithm.lower_bound >= (1 - 0.01) * algorithm.best_error


def _random_poses_of(node: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    corners = node[:3] + np.array([[sx, sy, sa] for sx in (-1, 1) for sy in (-1, 1) for sa in (-1, 1)]) * node[3:]
    inside = node[:3] + rng.uniform(-1, 1, (count - len(corners), 3)) * node[3:]
    return np.concatenate([corners, inside])


def assert_node_bounds_hold(problem: Problem, energy: ExactEnergy, *, few: bool) -> tuple[np.ndarray, np.ndarray]:
    """Nodes from the finest to wider than the top window (fewer with `few`): each node's lower bound is at most the
    exact E at 10,000 poses of it (its corners included), its centre's upper bound at least the E there, and the
    finest node's bound not trivially loose. Returns the nodes and their lower bounds."""
    low, high = problem.map_points.min(axis=0), problem.map_points.max(axis=0)
    truth = problem.truth
    nodes = np.array(
        [
            [*truth[:2], truth[2], 0.002, 0.002, 0.0001],  # finest: exact distances minus a tiny reach
            [*(truth[:2] + 0.01), truth[2] - 0.003, 0.01, 0.012, 0.002],  # sub-cell: boxes within cells
            [*(truth[:2] + 0.03), truth[2] + 0.01, 0.02, 0.03, 0.005],  # fine
            [*truth[:2], truth[2], 0.4, 0.3, 0.05],  # middle
            [*(0.5 * (low + high)), 0.0, 3.2, 3.2, 0.4],  # coarse: the top level
            [*(low + 0.2), 1.0, 1.5, 1.5, 0.3],  # at the map's edge, partly outside the grid
            [*(high + 1.5), -2.0, 1.0, 1.0, 0.1],  # mostly outside the grid
            [*(0.5 * (low + high)), 0.0, 12.0, 12.0, math.pi],  # wider than the top window
        ]
    )
    if few:
        nodes = nodes[[0, 1, 4, 5, 6]]
    lower, upper, _ = energy.bounds(nodes)
    rng = np.random.default_rng(0)
    for node, bound, centre_upper in zip(nodes, lower, upper, strict=True):
        values = problem.exact_error(_random_poses_of(node, 10_000, rng))
        assert bound <= values.min(), node
        assert centre_upper >= problem.exact_error(node[:3])[0] * (1 - 1e-12)
    assert lower[0] > 0.5 * problem.exact_error(truth)[0]  # the finest node's bound is not trivially loose
    return nodes, lower


@pytest.mark.parametrize(("name", "cell"), [("real", 0.05), ("artificial", 0.1)])
def test_the_lower_bound_never_exceeds_the_exact_e_in_its_node(name, cell, embedded_problems):
    problem = small_instance(embedded_problems[name], 0)  # a fourth of the scan: 10,000 exact E per node stay cheap
    if name == "artificial":  # 16,000 map points, 208 scan points: half of those, and fewer nodes
        problem = dataclasses.replace(problem, scan_points=problem.scan_points[::2])
        problem = dataclasses.replace(problem, exact=ExactObjective(problem.map_points, problem.scan_points))
    energy = ExactEnergy(problem, bound_grids.grids_for(problem.map_points, cell)[0])
    nodes, lower = assert_node_bounds_hold(problem, energy, few=name == "artificial")
    stopped, _, _ = energy.bounds(nodes, threshold=1e-3)  # a node that stops early still gives a bound
    assert np.all(stopped <= lower + 1e-12)


def test_the_exact_energy_of_the_grids_is_the_kd_trees(embedded_problems):
    problem = embedded_problems["real"]
    energy = ExactEnergy(problem, bound_grids.grids_for(problem.map_points, 0.05)[0])
    rng = np.random.default_rng(1)
    poses = np.concatenate(
        [
            problem.truth + rng.normal(0, [0.05, 0.05, 0.02], (200, 3)),
            problem.lower - 3 + rng.random((200, 3)) * (problem.upper - problem.lower + 6),  # beyond the grid too
        ]
    )
    np.testing.assert_allclose(energy(poses), problem.exact_error(poses), rtol=1e-9)


def test_the_result_does_not_depend_on_the_seed(embedded_problems, trace):
    problem = small_instance(embedded_problems["real"], 3)
    traces = []
    for seed in (0, 1, 12345):
        reports = list(
            iterate(create("bnb"), problem.fresh(), np.random.default_rng(seed), population=30, generations=40)
        )
        traces.append(trace(reports))
    np.testing.assert_array_equal(traces[0], traces[1])
    np.testing.assert_array_equal(traces[0], traces[2])


@pytest.mark.parametrize("budget", [45, 700, 2000])
def test_the_budget_is_respected_and_every_evaluation_counted(budget, embedded_problems):
    problem = embedded_problems["artificial"].fresh()  # global: far more than these budgets to certify
    algorithm = create("bnb")
    reports = list(iterate(algorithm, problem, np.random.default_rng(0), population=30, generations=1, budget=budget))
    assert reports[-1].evaluations == problem.evaluations == algorithm.evaluations
    assert budget <= reports[-1].evaluations <= budget + 30  # to within one population
    assert np.all(np.diff([0] + [r.evaluations for r in reports]) >= 1)  # every step makes progress
    assert not algorithm.certified and 0.0 < algorithm.gap_reached <= 1.0
    assert algorithm.lower_bound <= algorithm.best_error


def test_certified_runs_report_the_certificate(embedded_problems):
    problem = embedded_problems["artificial"]
    local = slambench.load_problem("artificial", "local", objective="exact")
    algorithm = certify(local)
    assert algorithm.certified and algorithm.gap_reached <= 0.01 and algorithm.nodes_expanded > 0
    assert algorithm.lower_bound >= (1 - 0.01) * algorithm.best_error
    assert algorithm.best_error <= problem.truth_error  # the truth is in the local box


@pytest.mark.parametrize(
    ("params", "field"),
    [({"gap": 1.0}, "gap"), ({"mode": "exhaustive"}, "mode"), ({"rho_m": -0.1}, "rho_m"), ({"batch": 0}, "batch")],
)
def test_bad_parameters_are_refused(params, field):
    with pytest.raises(SlambenchError, match=field):
        create("bnb", params)


def test_the_grids_are_cached_in_the_process_and_on_disk(embedded_problems, monkeypatch, tmp_path):
    monkeypatch.setenv("SLAMBENCH_CACHE", str(tmp_path))
    monkeypatch.setattr(bound_grids, "MEMORY", MemoryCache(4))
    points = embedded_problems["real"].map_points[::3]
    first, source = bound_grids.grids_for(points, 0.1)
    assert source == "built"
    assert bound_grids.grids_for(points, 0.1)[1] == "memory"
    bound_grids.MEMORY.clear()
    again, source = bound_grids.grids_for(points, 0.1)
    assert source == "disk"
    np.testing.assert_array_equal(again.levels, first.levels)
    np.testing.assert_array_equal(again.candidates, first.candidates)
    bound_grids.MEMORY.clear()
    (cached,) = tmp_path.glob("bnb-grids-*.npz")
    cached.write_bytes(b"not a grid")
    assert bound_grids.grids_for(points, 0.1)[1] == "built"  # unreadable: rebuilt
    assert bound_grids.grids_for(points + 0.5, 0.1)[1] == "built"  # another map: another entry
