"""The bound grids of a map: rigorous lower bounds of the distance to the map over cells and windows of cells.

Owns the grids (`BoundGrids`), their building and their caching. They depend only on the map and the settings,
and a large map's build costs seconds, so they are cached on disk (by content hash with BNB_GRID_VERSION,
shared by processes) and in the process (`MEMORY`, keyed by the same hash). Branch and bound reads them for
its node bounds; the exact nearest-point searches built on them are slambench.search.nearest's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from slambench.search import block_lists
from slambench.store import cache

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

BNB_GRID_VERSION = 6
MARGIN_M = 1.0  # the area covers the map's bounding box grown by this much
MAX_CANDIDATES = 40  # a cell with more possible nearest points gets no list (the buckets answer there)
CANDIDATE_REACH_M = 2.0  # cells farther than this from the map get no list either (build time)
CELL_PER_SPACING = 0.6
CELL_LIMITS = (0.05, 0.1)
LEVELS = 9  # levels[0..8]: windows of 1, 2, 3, 5, ..., 129 cells
MM = 1e-3
UINT16_MAX_MM = 65535


@dataclass(frozen=True)
class BoundGrids:
    """The grids of one map; arrays are C-contiguous, in the kernels' layout.

    The map's area (its bounding box grown by MARGIN_M) is cut into square cells of side `cell`. Per cell:
    - `nearest`: the index of the map point nearest to the cell's centre;
    - a candidate list (CSR: `offsets`, `candidates`) that holds the nearest map point of every point of the
      cell: every map point within d(centre) + 2 x half-diagonal of the centre (for w in the cell,
      d(w) <= d(centre) + half-diagonal and the nearest point of w is within d(w) of w), less those that
      another of them is strictly nearer to at all four corners (|w - a|^2 - |w - q|^2 is linear in w, so a is
      then nearer than q over the whole cell and q is no point's nearest there). A wall sampled every few
      centimetres keeps the one or two samples facing the cell (5.3 candidates a cell become 1.5 on Killian's
      map), which is what bnb's bounds and the exact E read per point. With it, the distance of any point in
      the cell is exact. Cells whose unfiltered list would exceed MAX_CANDIDATES (far from the map, or in dense
      corners) get none: there an exact distance comes from a ring search over the map points sorted into
      buckets (slambench.search.nearest's `Buckets`);
    - `levels[0]`: the smallest distance over the whole cell, exact where the list exists (the distance from
      the cell's square to its nearest candidate), else d(centre) - half-diagonal; in millimetres, rounded down;
    - `levels[k]`, k >= 1: the minimum of levels[0] over the window of 2^(k-1) + 1 cells (per axis) whose
      lower-left cell is this one: Cartographer's precomputation stack, with min in place of max and a window
      one cell wider, because a continuous translation interval of length 2^(k-1) cells meets at most
      2^(k-1) + 1 cells. A window reaching beyond the area counts the outside as MARGIN_M (no map point lies
      within MARGIN_M of the outside).
    Beyond the area, the distance to the map's bounding box is a lower bound (every map point is inside it).
    All stored distances are rounded down, so every value read is a lower bound of the true one.
    Per block of 2 x 2 and 3 x 3 cells (by its lower-left cell): the same kind of list for the whole block
    (`block_offsets`, `block_candidates`: slambench.search.block_lists).
    """

    origin: np.ndarray  # (2,) world coordinates of the area's lower-left corner
    cell: float
    levels: np.ndarray  # (LEVELS, ny, nx) uint16, millimetres, rounded down
    nearest: np.ndarray  # (ny, nx) int32
    offsets: np.ndarray  # (ny * nx + 1,) int32 into candidates
    candidates: np.ndarray  # int32 map point indices
    block_offsets: np.ndarray  # (len(block_lists.BLOCK_SIZES), ny * nx + 1) int32 into block_candidates
    block_candidates: np.ndarray  # int32 map point indices
    map_points: np.ndarray  # (m, 2) float64
    bbox: np.ndarray  # (4,) xmin, ymin, xmax, ymax of the map points

    @property
    def shape(self) -> tuple[int, int]:
        return self.nearest.shape

    @property
    def nbytes(self) -> int:
        arrays = (self.levels, self.nearest, self.offsets, self.candidates, self.block_offsets, self.block_candidates)
        return sum(a.nbytes for a in arrays)

    @property
    def max_level(self) -> int:
        return self.levels.shape[0] - 1

    def window_cells(self, level: int) -> int:
        return 1 if level == 0 else (1 << (level - 1)) + 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {
            "version": np.array(BNB_GRID_VERSION),
            "origin": self.origin,
            "cell": np.array(self.cell),
            "levels": self.levels,
            "nearest": self.nearest,
            "offsets": self.offsets,
            "candidates": self.candidates,
            "block_offsets": self.block_offsets,
            "block_candidates": self.block_candidates,
        }

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], map_points: np.ndarray) -> BoundGrids | None:
        """The grids saved by `arrays()`, or None unless complete and consistent (the kernels check no bounds)."""
        try:
            if int(arrays["version"]) != BNB_GRID_VERSION:
                return None
            origin = np.asarray(arrays["origin"], dtype=float)
            cell = float(arrays["cell"])
            levels, nearest = arrays["levels"], arrays["nearest"]
            offsets, candidates = arrays["offsets"], arrays["candidates"]
            block_offsets, block_candidates = arrays["block_offsets"], arrays["block_candidates"]
        except (KeyError, TypeError, ValueError):
            return None
        m = len(map_points)
        if origin.shape != (2,) or not (np.isfinite(cell) and cell > 0) or levels.ndim != 3:
            return None
        if levels.dtype != np.uint16 or nearest.dtype != np.int32 or nearest.ndim != 2:
            return None
        if levels.shape[1:] != nearest.shape or levels.shape[0] < 2:
            return None
        if offsets.dtype != np.int32 or offsets.shape != (nearest.size + 1,) or candidates.dtype != np.int32:
            return None
        if offsets[0] != 0 or offsets[-1] != len(candidates) or np.any(np.diff(offsets) < 0):
            return None
        blocks = (len(block_lists.BLOCK_SIZES), nearest.size + 1)
        if block_offsets.dtype != np.int32 or block_offsets.shape != blocks or block_candidates.dtype != np.int32:
            return None
        flat = np.append(block_offsets[:, :-1].ravel(), block_offsets[-1, -1])  # rows run on from each other
        if flat[0] != 0 or flat[-1] != len(block_candidates) or np.any(np.diff(flat) < 0):
            return None
        if np.any(block_offsets[1:, 0] != block_offsets[:-1, -1]):
            return None
        if nearest.min() < 0 or nearest.max() >= m or not (_indices(candidates, m) and _indices(block_candidates, m)):
            return None
        return cls(
            origin, cell, levels, nearest, offsets, candidates, block_offsets, block_candidates, map_points,
            bounding_box(map_points),
        )  # fmt: skip


def _indices(candidates: np.ndarray, count: int) -> bool:
    """Whether every entry indexes one of `count` map points."""
    return not candidates.size or (candidates.min() >= 0 and candidates.max() < count)


def bounding_box(map_points: np.ndarray) -> np.ndarray:
    """(4,) xmin, ymin, xmax, ymax of the map points."""
    return np.concatenate([map_points.min(axis=0), map_points.max(axis=0)])


def default_cell(map_points: np.ndarray, tree: cKDTree | None = None) -> float:
    """CELL_PER_SPACING times the median spacing of the map points, within CELL_LIMITS (metres).

    Dense maps want small cells (short candidate lists); on a sparse map (the paper's artificial one,
    13 cm between points) 7.5 cm cells are faster than 5 cm and take half the memory (bench/bnb.py).
    """
    if len(map_points) < 2:
        return CELL_LIMITS[1]
    # imported on use: scipy is slow to import, and `slambench status` imports every algorithm module
    from scipy.spatial import cKDTree

    spacing, _ = (cKDTree(map_points) if tree is None else tree).query(map_points, k=2)
    return float(np.clip(CELL_PER_SPACING * np.median(spacing[:, 1]), *CELL_LIMITS))


MEMORY: cache.MemoryCache[BoundGrids] = cache.MemoryCache(4, "bound grids")  # by `_grids_key`


def _grids_key(map_points: np.ndarray, cell: float) -> str:
    parameters = (BNB_GRID_VERSION, float(cell), MARGIN_M, MAX_CANDIDATES, CANDIDATE_REACH_M, LEVELS)
    return cache.content_hash("bnb-grids", repr(parameters), map_points)


def _grids_path(key: str) -> Path:
    return cache.cache_dir() / f"bnb-grids-{key}.npz"


def grids_for(map_points: np.ndarray, cell: float) -> tuple[BoundGrids, str]:
    """The grids of a map at `cell` metres, and where they came from: "memory", "disk" or "built"."""
    map_points = np.ascontiguousarray(map_points, dtype=float)
    key = _grids_key(map_points, cell)
    grids = MEMORY.get(key)
    if grids is not None:
        return grids, "memory"
    path = _grids_path(key)
    with cache.file_lock(path):
        arrays = cache.load_arrays(path)
        grids = None if arrays is None else BoundGrids.from_arrays(arrays, map_points)
        source = "disk"
        if grids is None:
            grids = build_grids(map_points, cell)
            cache.save_arrays_atomically(path, **grids.arrays())
            source = "built"
    MEMORY.put(key, grids)
    return grids, source


def cached_grids(map_points: np.ndarray, cell: float) -> tuple[BoundGrids | None, str]:
    """Like `grids_for`, but never builds: (grids, "memory" or "disk"), or (None, "absent") when neither
    holds them (or the file is being written: its writer holds the lock; nothing waits for it)."""
    map_points = np.ascontiguousarray(map_points, dtype=float)
    key = _grids_key(map_points, cell)
    grids = MEMORY.get(key)
    if grids is not None:
        return grids, "memory"
    path = _grids_path(key)
    if not path.exists():
        return None, "absent"
    arrays = cache.load_arrays(path)  # written atomically (rename): a reader never sees half a file
    grids = None if arrays is None else BoundGrids.from_arrays(arrays, map_points)
    if grids is None:
        return None, "absent"
    MEMORY.put(key, grids)
    return grids, "disk"


def build_grids(map_points: np.ndarray, cell: float) -> BoundGrids:
    map_points = np.ascontiguousarray(map_points, dtype=float)
    if map_points.ndim != 2 or map_points.shape[1] != 2 or len(map_points) == 0:
        raise ValueError("bound grids need a non-empty (m, 2) array of map points")
    bbox = bounding_box(map_points)
    origin = bbox[:2] - MARGIN_M
    nx, ny = (int(v) for v in np.ceil((bbox[2:] + MARGIN_M - origin) / cell))
    xs = origin[0] + cell * (np.arange(nx) + 0.5)
    ys = origin[1] + cell * (np.arange(ny) + 0.5)
    gx, gy = np.meshgrid(xs, ys)
    # imported on use: scipy is slow to import, and `slambench status` imports every algorithm module
    from scipy.spatial import cKDTree

    tree = cKDTree(map_points)
    distance, nearest = tree.query(np.column_stack([gx.ravel(), gy.ravel()]), workers=-1)
    distance = distance.reshape(ny, nx)
    half_diagonal = cell * math.sqrt(0.5)
    offsets, candidates = _candidate_lists(map_points, distance, origin, cell, half_diagonal)
    cell_min = _cell_minimum(map_points, distance, origin, cell, half_diagonal, offsets, candidates)
    levels = np.empty((LEVELS, ny, nx), dtype=np.uint16)
    levels[0] = to_mm_down(cell_min)
    margin_mm = np.uint16(to_mm_down(np.array([MARGIN_M]))[0])
    for k in range(1, LEVELS):
        step = 1 if k == 1 else 1 << (k - 2)
        previous = levels[k - 1]
        padded = np.full((ny + step, nx + step), margin_mm, dtype=np.uint16)
        padded[:ny, :nx] = previous
        levels[k] = np.minimum(
            np.minimum(padded[:ny, :nx], padded[:ny, step : nx + step]),
            np.minimum(padded[step : ny + step, :nx], padded[step : ny + step, step : nx + step]),
        )
    block_offsets, block_candidates = block_lists.block_lists(offsets, candidates, map_points, origin, cell, (ny, nx))
    return BoundGrids(
        origin=origin,
        cell=float(cell),
        levels=levels,
        nearest=nearest.reshape(ny, nx).astype(np.int32),
        offsets=offsets,
        candidates=candidates,
        block_offsets=block_offsets,
        block_candidates=block_candidates,
        map_points=map_points,
        bbox=bbox,
    )


def to_mm_down(metres: np.ndarray) -> np.ndarray:
    """Millimetres rounded down (a hair more, against the rounding of the multiplication), as uint16."""
    return np.clip(np.floor(np.asarray(metres) * 1000.0 - 1e-6), 0, UINT16_MAX_MM).astype(np.uint16)


def _candidate_lists(map_points, distance, origin, cell, half_diagonal):
    """CSR lists of every map point within d(centre) + 2 half-diagonals of each cell's centre (see BoundGrids)."""
    bucket = max(4 * cell, 0.25)
    lo = map_points.min(axis=0)
    bx = np.floor((map_points[:, 0] - lo[0]) / bucket).astype(np.int64)
    by = np.floor((map_points[:, 1] - lo[1]) / bucket).astype(np.int64)
    nbx, nby = int(bx.max()) + 1, int(by.max()) + 1
    order = np.argsort(by * nbx + bx, kind="stable")
    bucket_start = np.searchsorted((by * nbx + bx)[order], np.arange(nbx * nby + 1))
    args = (map_points, distance, origin[0], origin[1], cell, half_diagonal, lo[0], lo[1], bucket, nbx, nby)
    counts = _count_candidates(*args, order, bucket_start)
    counts[counts > MAX_CANDIDATES] = 0
    total = np.cumsum(counts)
    if total.size and total[-1] >= 2**31:
        raise ValueError("too many candidates for int32 offsets: use a larger cell")
    offsets = np.zeros(distance.size + 1, dtype=np.int32)
    offsets[1:] = total
    candidates = np.empty(int(offsets[-1]), dtype=np.int32)
    _fill_candidates(*args, order, bucket_start, offsets, candidates)
    map_x, map_y = (np.ascontiguousarray(map_points[:, k]) for k in (0, 1))
    keep = block_lists.undominated(offsets, candidates, map_x, map_y, origin[0], origin[1], cell, distance.shape[1], 1)
    return block_lists.kept(offsets, candidates, keep)


@njit(cache=True, nogil=True)
def _candidate_loop(
    map_points, distance, ox, oy, cell, hd, lx, ly, bucket, nbx, nby, order, start, offsets, out
):  # pragma: no cover - compiled
    # Counts (out is None-like: offsets empty) or fills the lists; shared so that both passes agree.
    ny, nx = distance.shape
    counts = np.zeros(ny * nx, dtype=np.int64)
    fill = offsets.shape[0] > 0
    for j in range(ny):
        cy = oy + cell * (j + 0.5)
        for i in range(nx):
            d = distance[j, i]
            if d > CANDIDATE_REACH_M:
                continue
            at = j * nx + i
            if fill and offsets[at + 1] == offsets[at]:
                continue
            cx = ox + cell * (i + 0.5)
            radius = d + 2.0 * hd + 1e-9
            r2 = radius * radius
            b0x = max(int(math.floor((cx - radius - lx) / bucket)), 0)
            b1x = min(int(math.floor((cx + radius - lx) / bucket)), nbx - 1)
            b0y = max(int(math.floor((cy - radius - ly) / bucket)), 0)
            b1y = min(int(math.floor((cy + radius - ly) / bucket)), nby - 1)
            n = 0
            for b in range(b0y, b1y + 1):
                for a in range(b0x, b1x + 1):
                    bk = b * nbx + a
                    for s in range(start[bk], start[bk + 1]):
                        p = order[s]
                        dx = map_points[p, 0] - cx
                        dy = map_points[p, 1] - cy
                        if dx * dx + dy * dy <= r2:
                            if fill:
                                out[offsets[at] + n] = p
                            n += 1
                            if not fill and n > MAX_CANDIDATES:
                                break
                    if not fill and n > MAX_CANDIDATES:
                        break
                if not fill and n > MAX_CANDIDATES:
                    break
            counts[at] = n
    return counts


def _count_candidates(*args):
    return _candidate_loop(*args, np.zeros(0, dtype=np.int32), np.zeros(0, dtype=np.int32))


def _fill_candidates(*args):
    *head, order, start, offsets, out = args
    _candidate_loop(*head, order, start, offsets, out)


@njit(cache=True, nogil=True)
def _cell_minimum_kernel(map_points, distance, ox, oy, cell, hd, offsets, candidates, out):  # pragma: no cover
    ny, nx = distance.shape
    for j in range(ny):
        y0 = oy + cell * j
        for i in range(nx):
            at = j * nx + i
            if offsets[at + 1] == offsets[at]:
                out[j, i] = max(distance[j, i] - hd, 0.0)
                continue
            x0 = ox + cell * i
            best = np.inf
            for s in range(offsets[at], offsets[at + 1]):
                p = candidates[s]
                dx = max(x0 - map_points[p, 0], 0.0, map_points[p, 0] - x0 - cell)
                dy = max(y0 - map_points[p, 1], 0.0, map_points[p, 1] - y0 - cell)
                best = min(best, dx * dx + dy * dy)
            out[j, i] = math.sqrt(best)


def _cell_minimum(map_points, distance, origin, cell, hd, offsets, candidates):
    """The smallest distance to the map over each cell's closed square (a lower bound where no list)."""
    out = np.empty_like(distance)
    _cell_minimum_kernel(map_points, distance, origin[0], origin[1], cell, hd, offsets, candidates, out)
    return out


def timed_grids_for(map_points: np.ndarray, cell: float) -> tuple[BoundGrids, str, float]:
    started = time.perf_counter()
    grids, source = grids_for(map_points, cell)
    return grids, source, time.perf_counter() - started
