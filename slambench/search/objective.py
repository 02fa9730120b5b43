"""The ICP error E(q) = sum over all scan points of rho(d), d the distance to the nearest map point.

rho is the objective's kernel (slambench.search.kernels; `squared` by default: the paper's E).

Every backend evaluates a whole population at once: poses (n, 3) -> errors (n,). Backends do not count
evaluations; the Problem that owns them does.

OBJECTIVES is the one registry of backend names (the grid's `objective:`, `load_problem(objective=)`): each
name maps to the class that implements it, imported on first use (scipy and numba are not loaded before).
"""

from __future__ import annotations

import copy
import importlib
import math
import time
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

import numpy as np

from slambench.geometry import transform_points
from slambench.search.kernels import SQUARED_KERNEL, Kernel

if TYPE_CHECKING:
    from slambench.search.nearest import GridNearest

# name -> "module:class" of its backend; the default first
OBJECTIVES: dict[str, str] = {
    "field": "slambench.search.field:FieldObjective",  # a precomputed distance field: fast, the default
    "exact": "slambench.search.objective:ExactObjective",  # a KD-tree: the reference
}
DEFAULT_OBJECTIVE = "field"
GRIDS_RECHECK_S = 1.0  # ExactObjective.nearest: how often to look for the bound grids while absent


class Objective(ABC):
    """E over a population: `objective(poses)` with poses (n, 3) -> (n,) float64, no side effects.

    E sums `kernel.rho` of the scan points' distances (the kernel resolved for its map: `Kernel.resolved`).
    """

    def __init__(self, map_points: np.ndarray, scan_points: np.ndarray, kernel: Kernel = SQUARED_KERNEL) -> None:
        self.map_points = np.ascontiguousarray(map_points, dtype=float)
        self.scan_points = np.ascontiguousarray(scan_points, dtype=float)
        self.kernel = kernel

    @abstractmethod
    def __call__(self, poses: np.ndarray) -> np.ndarray: ...

    def for_scan(self, scan_points: np.ndarray) -> Objective:
        """This map's objective for another scan, sharing what was built for the map (a sequence's scans)."""
        bound = copy.copy(self)
        bound.scan_points = np.ascontiguousarray(scan_points, dtype=float)
        return bound


class ExactObjective(Objective):
    """The reference: one batched cKDTree query for the whole population."""

    def __init__(self, map_points: np.ndarray, scan_points: np.ndarray, kernel: Kernel = SQUARED_KERNEL) -> None:
        from scipy.spatial import cKDTree

        super().__init__(map_points, scan_points, kernel)
        self.tree = cKDTree(self.map_points)
        self.grid_nearest = None  # nearest.GridNearest once the map's grids are found cached
        self._grids_checked_at = -math.inf
        self._grids_cell: float | None = None  # bnb's default cell of this map, found on the first look

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        world = transform_points(poses, self.scan_points)
        distances, _ = self.tree.query(world.reshape(-1, 2), workers=1)
        return self.kernel.rho(distances).reshape(world.shape[0], -1).sum(axis=1)

    def nearest(self, world_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances and indices of the nearest map point of each (k, 2) world point (ICP's pairing).

        Through the map's bound grids (bnb's, at their default cell: slambench.search.nearest.GridNearest)
        when they are cached in this process or on disk, else the KD-tree: the same points either way, up
        to exact ties of distance. The grids are never built here: on a large map a build costs seconds,
        more than one run's nearest-neighbour passes save (bench/nearest.py), while a load from disk costs
        a fraction of a second once per process. While they are absent, the cache is looked at again at
        most every GRIDS_RECHECK_S (another run, bnb's, may have built them meanwhile).
        """
        if self.grid_nearest is None and time.monotonic() - self._grids_checked_at >= GRIDS_RECHECK_S:
            self._find_grids()
        if self.grid_nearest is not None:
            return self.grid_nearest.query(world_points)
        return self.tree.query(world_points, workers=1)

    def pin_nearest(self, grid_nearest: GridNearest | None) -> None:
        """Pair through `grid_nearest` from now on, or (None) through the KD-tree without looking for the grids."""
        self.grid_nearest = grid_nearest
        self._grids_checked_at = math.inf if grid_nearest is None else -math.inf

    def __getstate__(self) -> dict:
        # the grids are the cache's (tens of MiB): a copy elsewhere finds them in its own cache
        return {**self.__dict__, "grid_nearest": None, "_grids_checked_at": -math.inf}

    def _find_grids(self) -> None:
        from slambench.search import bound_grids, nearest

        if self._grids_cell is None:
            self._grids_cell = bound_grids.default_cell(self.map_points, self.tree)
        grids, _ = bound_grids.cached_grids(self.map_points, self._grids_cell)
        if grids is not None:
            self.grid_nearest = nearest.nearest_for(grids)
        self._grids_checked_at = time.monotonic()


def check_objective(kind: str) -> str:
    """`kind` when it names a registered objective, else a ValueError listing the known names."""
    if kind not in OBJECTIVES:
        raise ValueError(f"unknown objective {kind!r}; known: {', '.join(OBJECTIVES)}")
    return kind


def make_objective(
    kind: str,
    map_points: np.ndarray,
    scan_points: np.ndarray,
    field_reach: float | None = None,
    kernel: Kernel = SQUARED_KERNEL,
) -> Objective:
    """The backend registered as `kind` for this map and scan, summing `kernel`.

    `field_reach` is for backends precomputed over a region (the field: see FieldObjective); the others
    have nothing to precompute and ignore it.
    """
    module, name = OBJECTIVES[check_objective(kind)].split(":")
    backend = getattr(importlib.import_module(module), name)
    if field_reach is not None and getattr(backend, "precomputed_over_reach", False):
        return backend(map_points, scan_points, field_reach, kernel=kernel)
    return backend(map_points, scan_points, kernel=kernel)
