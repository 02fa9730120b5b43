"""Fixtures of the algorithm tests: a small synthetic problem, the paper's problems, a run loop."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest

import slambench
from slambench.algorithms.base import Algorithm, StepReport
from slambench.engine.loop import iterate
from slambench.geometry import transform_points
from slambench.maps import MapData
from slambench.search.problem import Problem, problem_from_map

# The objective of the runs on the paper's data: the fast distance field, as real runs use.
PAPER_OBJECTIVE = "field"

SMALL_TRUTH = np.array([4.0, 3.0, 0.5])


def _segment(start: tuple[float, float], end: tuple[float, float], spacing: float = 0.1) -> np.ndarray:
    count = int(np.ceil(np.hypot(end[0] - start[0], end[1] - start[1]) / spacing)) + 1
    return np.linspace(start, end, count)


def small_map_data() -> MapData:
    """A 12 m x 9 m room with an L-shaped block and a pillar; a 90-point scan from SMALL_TRUTH.

    Cheap (90 scan points, exact KD-tree) and asymmetric, so the error has one clear global minimum.
    """
    corners = [(0, 0), (12, 0), (12, 9), (0, 9), (0, 0)]
    walls = [_segment(a, b) for a, b in zip(corners[:-1], corners[1:], strict=True)]
    block = [_segment((7, 2), (10, 2)), _segment((10, 2), (10, 6)), _segment((7, 2), (7, 3.5))]
    pillar = [_segment((2, 6), (3, 6)), _segment((3, 6), (3, 7))]
    map_points = np.concatenate(walls + block + pillar)
    visible = map_points[::6][:90]
    cos, sin = np.cos(SMALL_TRUTH[2]), np.sin(SMALL_TRUTH[2])
    relative = visible - SMALL_TRUTH[:2]
    scan = np.column_stack([cos * relative[:, 0] + sin * relative[:, 1], -sin * relative[:, 0] + cos * relative[:, 1]])
    assert np.allclose(transform_points(SMALL_TRUTH, scan)[0], visible)
    return MapData(name="small-room", map_points=map_points, scan_points=scan, truth=SMALL_TRUTH.copy())


@pytest.fixture(scope="session")
def _small_problems() -> dict[str, Problem]:
    data = small_map_data()
    return {kind: problem_from_map(data, kind, objective="exact") for kind in ("local", "global")}


@pytest.fixture
def small_problem(_small_problems: dict[str, Problem]) -> Callable[[str], Problem]:
    """small_problem(kind) -> a fresh (evaluation counter 0) small synthetic problem; its local box is centred on
    a start drawn by the prior rule (maps.priors), as every instance's."""
    return lambda kind="local": _small_problems[kind].fresh()


@pytest.fixture(scope="session")
def centred_small_problem() -> Problem:
    """The small problem's local box centred on the truth, as a user's `start:` there: for tests of a method's
    mechanics (a convergence, a budget's arithmetic) pinned on that box, not of what it localises."""
    data = replace(small_map_data(), start=SMALL_TRUTH.copy(), prior="start")
    return problem_from_map(data, "local", objective="exact")


@pytest.fixture
def paper_problem(paper_entries: dict[str, dict]) -> Callable[[str, str], Problem]:
    """paper_problem("artificial" | "real", kind) -> the paper's problem with the authors' boxes."""
    return lambda name, kind: slambench.load_problem(paper_entries[f"paper-{name}"], kind, objective=PAPER_OBJECTIVE)


def run_algorithm(
    algorithm: Algorithm, problem: Problem, seed: int, generations: int, population: int = 30
) -> list[StepReport]:
    """The reports of one run, stepping until `generations` or the algorithm's own stop (the runner's loop)."""
    rng = np.random.default_rng(seed)
    return list(iterate(algorithm, problem, rng, population=population, generations=generations))


@pytest.fixture
def run() -> Callable[..., list[StepReport]]:
    """run(algorithm, problem, seed, generations, population=30) -> [StepReport ...]."""
    return run_algorithm


def trace_array(reports: list[StepReport]) -> np.ndarray:
    """A run's reports as rows (best, mean, best so far, x, y, alpha, evaluations), for exact comparison."""
    return np.array(
        [[r.best_error, r.mean_error, r.best_so_far_error, *r.best_so_far_pose, r.evaluations] for r in reports]
    )


@pytest.fixture
def trace() -> Callable[[list[StepReport]], np.ndarray]:
    return trace_array
