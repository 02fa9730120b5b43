"""The ICP error E(q) = sum over all scan points of the squared distance to the nearest map point.

Every backend evaluates a whole population at once: poses (n, 3) -> errors (n,). Backends do not count
evaluations; the Problem that owns them does.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
from scipy.spatial import cKDTree

from slambench.geometry import transform_points

OBJECTIVES = ("field", "exact")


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
        super().__init__(map_points, scan_points)
        self.tree = cKDTree(self.map_points)

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        world = transform_points(poses, self.scan_points)
        distances, _ = self.tree.query(world.reshape(-1, 2), workers=1)
        return np.square(distances).reshape(world.shape[0], -1).sum(axis=1)

    def nearest(self, world_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances and indices of the nearest map point of each (k, 2) world point (ICP's pairing)."""
        return self.tree.query(world_points, workers=1)


def make_objective(
    kind: str, map_points: np.ndarray, scan_points: np.ndarray, field_reach: float | None = None
) -> Objective:
    """The backend named `kind` ("field" or "exact") for this map and scan (field_reach: see FieldObjective)."""
    if kind == "exact":
        return ExactObjective(map_points, scan_points)
    if kind == "field":
        from slambench.field import FieldObjective

        return FieldObjective(map_points, scan_points, field_reach)
    raise ValueError(f"unknown objective {kind!r}; known: {', '.join(OBJECTIVES)}")
