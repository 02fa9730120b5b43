"""The fast backend of E: `FieldObjective`, through a distance field of nearest-map-point candidates.

Owns the field's cache (`field_for`: on disk by content hash, shared by processes, and in the process while
the file is unchanged, so that the instances of a suite that share one map share one field) and the readings
of a field (`squared_distances`, `FieldObjective`). The layout is slambench.search.field_layout's, the build
slambench.search.field_build's, the compiled energies slambench.search.field_energy's; `bench/objective.py`
prints the field's accuracy and speed.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from slambench.search.field_build import (
    COARSE_TOLERANCE,
    FINE_CELL_LIMITS,
    REACH_MARGIN,
    SPACING_FACTOR,
    build_field,
)
from slambench.search.field_energy import energies, kernel_energies
from slambench.search.field_layout import BLOCK, FIELD_VERSION, TILE, DistanceField
from slambench.search.kernels import SQUARED_KERNEL, Kernel
from slambench.search.objective import Objective
from slambench.store import cache
from slambench.store.cache import MemoryCache


def field_for(map_points: np.ndarray, reach: float) -> tuple[DistanceField, bool]:
    """The field of a map for scans reaching `reach` metres, and whether it came from the disk cache.

    Built once per (map, reach rounded up to a metre, build parameters) and cached by content hash; a file
    that cannot be read or does not match is rebuilt. A lock makes concurrent processes build it once.
    Within a process the field is also kept by that key while its file is unchanged, so the many
    instances of a suite that share one map (the artificial scene's) share one field in memory.
    """
    map_points = np.ascontiguousarray(map_points, dtype=float)
    reach = float(math.ceil(max(reach, 0.0)))
    parameters = (FIELD_VERSION, TILE, BLOCK, COARSE_TOLERANCE, SPACING_FACTOR, FINE_CELL_LIMITS, REACH_MARGIN, reach)
    key = cache.content_hash("distance-field", repr(parameters), map_points)
    path = cache.cache_dir() / f"field-{key}.npz"
    kept = MEMORY.get(str(path))
    if kept is not None and kept[0] == _stamp(path):
        return kept[1], True
    field, loaded = _load_or_build(path, map_points, reach)
    MEMORY.put(str(path), (_stamp(path), field))
    return field, loaded


IN_MEMORY_FIELDS = 256
# by cache file, with the file's (mtime, size) when it was read: a rewritten file is read again
MEMORY: MemoryCache[tuple[tuple[int, int] | None, DistanceField]] = MemoryCache(IN_MEMORY_FIELDS, "distance fields")


def _stamp(path: Path) -> tuple[int, int] | None:
    try:
        status = path.stat()
    except OSError:
        return None
    return status.st_mtime_ns, status.st_size


def _load_or_build(path: Path, map_points: np.ndarray, reach: float) -> tuple[DistanceField, bool]:
    with cache.file_lock(path):
        arrays = cache.load_arrays(path)
        field = None if arrays is None else DistanceField.from_arrays(arrays, map_points)
        if field is not None:
            return field, True
        field = build_field(map_points, reach)
        cache.save_arrays_atomically(path, **field.arrays())
        return field, False


def squared_distances(field: DistanceField, points: np.ndarray) -> np.ndarray:
    """The field's squared distance from each (k, 2) world point to the map, through the kernel of E.

    (E of a one-point scan at the origin, one pose per point: for tests and plots of the field.)
    """
    points = np.atleast_2d(np.asarray(points, dtype=float))
    poses = np.column_stack([points, np.zeros(len(points))])
    scan = np.zeros(1)  # one point, at the sensor
    to_grid = 1.0 / field.cell
    sites = field.sites * to_grid
    sites_x, sites_y = np.ascontiguousarray(sites[:, 0]), np.ascontiguousarray(sites[:, 1])
    return energies(
        poses,
        *field.origin,
        field.cell,
        scan,
        scan,
        0.0,
        sites_x,
        sites_y,
        field.blocks,
        field.tiles,
        field.pairs,
        field.boundary_sites,
    )


class FieldObjective(Objective):
    """E through a DistanceField built (or loaded from the cache) for this map and the scan's reach.

    Under any kernel: the field's distance d' of a point is the distance to one of its cell's candidates, never
    below the true d; rho(lambda d) <= lambda^2 rho(d) for lambda >= 1 (slambench.search.kernels), so each
    term's relative error is at most the squared kernel's, and the field's promise on E holds per kernel.
    """

    precomputed_over_reach = True  # make_objective passes a suite's common reach

    def __init__(
        self,
        map_points: np.ndarray,
        scan_points: np.ndarray,
        reach: float | None = None,
        kernel: Kernel = SQUARED_KERNEL,
    ) -> None:
        """`reach`: build the field for scans reaching that far (at least this scan's reach), so that scans of
        one sensor on one map (a suite's instances) share one field; by default this scan's own reach."""
        super().__init__(map_points, scan_points, kernel)
        started = time.perf_counter()
        own_reach = float(np.hypot(self.scan_points[:, 0], self.scan_points[:, 1]).max(initial=0.0))
        self.field, self.loaded_from_cache = field_for(self.map_points, max(own_reach, reach or 0.0))
        self.setup_seconds = time.perf_counter() - started
        to_grid = 1.0 / self.field.cell
        self._site_x = np.ascontiguousarray(self.field.sites[:, 0] * to_grid)
        self._site_y = np.ascontiguousarray(self.field.sites[:, 1] * to_grid)
        self._scan_in_grid_units()

    def _scan_in_grid_units(self) -> None:
        # The kernel works in grid units (cells, origin at the grid's corner).
        to_grid = 1.0 / self.field.cell
        self._scan_x = np.ascontiguousarray(self.scan_points[:, 0] * to_grid)
        self._scan_y = np.ascontiguousarray(self.scan_points[:, 1] * to_grid)
        self._reach = float(np.hypot(self._scan_x, self._scan_y).max(initial=0.0))

    def for_scan(self, scan_points: np.ndarray) -> FieldObjective:
        """The same field for another scan, which must lie within the reach the field was built for (a sequence's
        field is built for its log's query range, and its scans are clipped to it)."""
        bound = super().for_scan(scan_points)
        bound._scan_in_grid_units()
        return bound

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        field = self.field
        if not self.kernel.is_squared:
            return kernel_energies(
                np.ascontiguousarray(np.atleast_2d(poses), dtype=float),
                field.origin[0],
                field.origin[1],
                field.cell,
                self._scan_x,
                self._scan_y,
                self._site_x,
                self._site_y,
                field.blocks,
                field.tiles,
                field.pairs,
                field.boundary_sites,
                self.kernel.code,
                self.kernel.constants,
            )
        return energies(
            np.ascontiguousarray(np.atleast_2d(poses), dtype=float),
            field.origin[0],
            field.origin[1],
            field.cell,
            self._scan_x,
            self._scan_y,
            self._reach,
            self._site_x,
            self._site_y,
            field.blocks,
            field.tiles,
            field.pairs,
            field.boundary_sites,
        )
