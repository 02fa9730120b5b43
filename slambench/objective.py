"""The ICP error E(q) = sum over all scan points of the squared distance to the nearest map point.

Every backend evaluates a whole population at once: poses (n, 3) -> errors (n,). Backends do not count
evaluations; the Problem that owns them does.

OBJECTIVES is the one registry of backend names (the grid's `objective:`, `load_problem(objective=)`): each
name maps to the class that implements it, imported on first use (scipy and numba are not loaded before).
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod

import numpy as np

from slambench.geometry import transform_points

# name -> "module:class" of its backend; the default first
OBJECTIVES: dict[str, str] = {
    "field": "slambench.field:FieldObjective",  # a precomputed distance field: fast, the default
    "exact": "slambench.objective:ExactObjective",  # a KD-tree: the reference
}
DEFAULT_OBJECTIVE = "field"


class Objective(ABC):
    """E over a population: `objective(poses)` with poses (n, 3) -> (n,) float64, no side effects."""

    def __init__(self, map_points: np.ndarray, scan_points: np.ndarray) -> None:
        self.map_points = np.ascontiguousarray(map_points, dtype=float)
        self.scan_points = np.ascontiguousarray(scan_points, dtype=float)

    @abstractmethod
    def __call__(self, poses: np.ndarray) -> np.ndarray: ...


class ExactObjective(Objective):
    """The reference: one batched cKDTree query for the whole population."""

    def __init__(self, map_points: np.ndarray, scan_points: np.ndarray) -> None:
        from scipy.spatial import cKDTree

        super().__init__(map_points, scan_points)
        self.tree = cKDTree(self.map_points)

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        world = transform_points(poses, self.scan_points)
        distances, _ = self.tree.query(world.reshape(-1, 2), workers=1)
        return np.square(distances).reshape(world.shape[0], -1).sum(axis=1)

    def nearest(self, world_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances and indices of the nearest map point of each (k, 2) world point (ICP's pairing)."""
        return self.tree.query(world_points, workers=1)


def check_objective(kind: str) -> str:
    """`kind` when it names a registered objective, else a ValueError listing the known names."""
    if kind not in OBJECTIVES:
        raise ValueError(f"unknown objective {kind!r}; known: {', '.join(OBJECTIVES)}")
    return kind


def make_objective(
    kind: str, map_points: np.ndarray, scan_points: np.ndarray, field_reach: float | None = None
) -> Objective:
    """The backend registered as `kind` for this map and scan.

    `field_reach` is for backends precomputed over a region (the field: see FieldObjective); the others
    have nothing to precompute and ignore it.
    """
    module, name = OBJECTIVES[check_objective(kind)].split(":")
    backend = getattr(importlib.import_module(module), name)
    if field_reach is not None and getattr(backend, "precomputed_over_reach", False):
        return backend(map_points, scan_points, field_reach)
    return backend(map_points, scan_points)
