"""Poses and a small synthetic room for the objective tests (a plain module: `conftest` names clash across folders)."""

from __future__ import annotations

import numpy as np

from slambench.search.problem import LOCAL_HALF_WIDTH, Problem


def global_poses(problem: Problem, count: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(problem.lower, problem.upper, size=(count, 3))


def local_poses(problem: Problem, count: int, seed: int) -> np.ndarray:
    """Poses within +-0.3 m and +-30 degrees of the ground truth."""
    rng = np.random.default_rng(seed)
    return rng.uniform(problem.truth - LOCAL_HALF_WIDTH, problem.truth + LOCAL_HALF_WIDTH, size=(count, 3))


def _segment(start: tuple[float, float], end: tuple[float, float], spacing: float = 0.05) -> np.ndarray:
    count = int(np.ceil(np.hypot(end[0] - start[0], end[1] - start[1]) / spacing)) + 1
    return np.linspace(start, end, count)


def room_map() -> np.ndarray:
    """An 8 m x 6 m room with a wall stub and a pillar, points every 5 cm."""
    corners = [(0, 0), (8, 0), (8, 6), (0, 6), (0, 0)]
    walls = [_segment(a, b) for a, b in zip(corners[:-1], corners[1:], strict=True)]
    walls.append(_segment((3, 0), (3, 2.5)))
    angles = np.linspace(0, 2 * np.pi, 20, endpoint=False)
    walls.append(np.column_stack([6 + 0.3 * np.cos(angles), 4 + 0.3 * np.sin(angles)]))
    return np.unique(np.concatenate(walls).round(6), axis=0)


def room_scan(seed: int = 0, count: int = 120, reach: float = 6.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    angles = rng.uniform(-np.pi, np.pi, count)
    ranges = rng.uniform(0.2, reach, count)
    return np.column_stack([ranges * np.cos(angles), ranges * np.sin(angles)])
