"""Rigorous bounds of the distance to a map over boxes of the plane: the precomputed grids of branch and bound.

The map's area (its bounding box grown by MARGIN_M) is cut into square cells of side `cell`. Per cell:
- `nearest`: the index of the map point nearest to the cell's centre;
- a candidate list (CSR: `offsets`, `candidates`): every map point that can be the nearest one of some
  point of the cell, i.e. every map point within d(centre) + 2 x half-diagonal of the centre (for w in
  the cell, d(w) <= d(centre) + half-diagonal and the nearest point of w is within d(w) of w). With it, the
  distance of any point in the cell is exact. Cells whose list would exceed MAX_CANDIDATES (far from the
  map, or in dense corners) get none: there an exact distance comes from a ring search over the map
  points sorted into buckets (`Buckets`, built in the process: it costs milliseconds);
- `levels[0]`: the smallest distance over the whole cell, exact where the list exists (the distance from
  the cell's square to its nearest candidate), else d(centre) - half-diagonal; in millimetres, rounded down;
- `levels[k]`, k >= 1: the minimum of levels[0] over the window of 2^(k-1) + 1 cells (per axis) whose
  lower-left cell is this one: Cartographer's precomputation stack, with min in place of max and a window
  one cell wider, because a continuous translation interval of length 2^(k-1) cells meets at most
  2^(k-1) + 1 cells. A window reaching beyond the area counts the outside as MARGIN_M (no map point lies
  within MARGIN_M of the outside).
Beyond the area, the distance to the map's bounding box is a lower bound (every map point is inside it).
All stored distances are rounded down, so every value read is a lower bound of the true one.

The grids depend only on the map and the settings: built once per map and cached on disk (cache.py, by
content hash with BNB_GRID_VERSION) and in the process (a dict keyed by the same hash).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from filelock import FileLock
from numba import njit

from slambench.search.kernels import rho_at
from slambench.store import cache

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

BNB_GRID_VERSION = 4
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
    """The grids of one map (see the module docstring); arrays are C-contiguous, in the kernels' layout."""

    origin: np.ndarray  # (2,) world coordinates of the area's lower-left corner
    cell: float
    levels: np.ndarray  # (LEVELS, ny, nx) uint16, millimetres, rounded down
    nearest: np.ndarray  # (ny, nx) int32
    offsets: np.ndarray  # (ny * nx + 1,) int32 into candidates
    candidates: np.ndarray  # int32 map point indices
    map_points: np.ndarray  # (m, 2) float64
    bbox: np.ndarray  # (4,) xmin, ymin, xmax, ymax of the map points

    @property
    def shape(self) -> tuple[int, int]:
        return self.nearest.shape

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.levels, self.nearest, self.offsets, self.candidates))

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
        if (
            nearest.min() < 0
            or nearest.max() >= m
            or (candidates.size and (candidates.min() < 0 or candidates.max() >= m))
        ):
            return None
        return cls(origin, cell, levels, nearest, offsets, candidates, map_points, _bbox(map_points))


def _bbox(map_points: np.ndarray) -> np.ndarray:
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


_MEMORY: dict[str, BoundGrids] = {}
_MEMORY_LOCK = threading.Lock()
_MEMORY_SIZE = 4


def _grids_key(map_points: np.ndarray, cell: float) -> str:
    parameters = (BNB_GRID_VERSION, float(cell), MARGIN_M, MAX_CANDIDATES, CANDIDATE_REACH_M, LEVELS)
    return cache.content_hash("bnb-grids", repr(parameters), map_points)


def _grids_path(key: str) -> Path:
    return cache.cache_dir() / f"bnb-grids-{key}.npz"


def _from_memory(key: str) -> BoundGrids | None:
    with _MEMORY_LOCK:
        if key in _MEMORY:
            _MEMORY[key] = _MEMORY.pop(key)  # least recently used last: evicted first
            return _MEMORY[key]
    return None


def _remember(key: str, grids: BoundGrids) -> None:
    with _MEMORY_LOCK:
        while len(_MEMORY) >= _MEMORY_SIZE:
            _MEMORY.pop(next(iter(_MEMORY)))
        _MEMORY[key] = grids


def grids_for(map_points: np.ndarray, cell: float) -> tuple[BoundGrids, str]:
    """The grids of a map at `cell` metres, and where they came from: "memory", "disk" or "built"."""
    map_points = np.ascontiguousarray(map_points, dtype=float)
    key = _grids_key(map_points, cell)
    grids = _from_memory(key)
    if grids is not None:
        return grids, "memory"
    path = _grids_path(key)
    with FileLock(str(path) + ".lock"):
        arrays = cache.load_arrays(path)
        grids = None if arrays is None else BoundGrids.from_arrays(arrays, map_points)
        source = "disk"
        if grids is None:
            grids = build_grids(map_points, cell)
            cache.save_arrays_atomically(path, **grids.arrays())
            source = "built"
    _remember(key, grids)
    return grids, source


def cached_grids(map_points: np.ndarray, cell: float) -> tuple[BoundGrids | None, str]:
    """Like `grids_for`, but never builds: (grids, "memory" or "disk"), or (None, "absent") when neither
    holds them (or the file is being written: its writer holds the lock; nothing waits for it)."""
    map_points = np.ascontiguousarray(map_points, dtype=float)
    key = _grids_key(map_points, cell)
    grids = _from_memory(key)
    if grids is not None:
        return grids, "memory"
    path = _grids_path(key)
    if not path.exists():
        return None, "absent"
    arrays = cache.load_arrays(path)  # written atomically (rename): a reader never sees half a file
    grids = None if arrays is None else BoundGrids.from_arrays(arrays, map_points)
    if grids is None:
        return None, "absent"
    _remember(key, grids)
    return grids, "disk"


def build_grids(map_points: np.ndarray, cell: float) -> BoundGrids:
    map_points = np.ascontiguousarray(map_points, dtype=float)
    if map_points.ndim != 2 or map_points.shape[1] != 2 or len(map_points) == 0:
        raise ValueError("bound grids need a non-empty (m, 2) array of map points")
    bbox = _bbox(map_points)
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
    return BoundGrids(
        origin=origin,
        cell=float(cell),
        levels=levels,
        nearest=nearest.reshape(ny, nx).astype(np.int32),
        offsets=offsets,
        candidates=candidates,
        map_points=map_points,
        bbox=bbox,
    )


def to_mm_down(metres: np.ndarray) -> np.ndarray:
    """Millimetres rounded down (a hair more, against the rounding of the multiplication), as uint16."""
    return np.clip(np.floor(np.asarray(metres) * 1000.0 - 1e-6), 0, UINT16_MAX_MM).astype(np.uint16)


def _candidate_lists(map_points, distance, origin, cell, half_diagonal):
    """CSR lists of every map point within d(centre) + 2 half-diagonals of each cell's centre (see above)."""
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
    return offsets, candidates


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


FINE_LEVEL = 2  # nodes up to this level (side <= 2 cells) also use the exact distance at each point


@njit(cache=True, nogil=True)
def node_bounds(
    nodes,
    threshold,
    scan_x,
    scan_y,
    scan_r,
    ox,
    oy,
    cell,
    levels,
    nearest,
    offsets,
    candidates,
    map_x,
    map_y,
    bbox,
    bx0,
    by0,
    bucket,
    nbx,
    nby,
    order,
    start,
    kernel_code,
    kernel_constants,
):  # pragma: no cover - compiled
    """Per node (cx, cy, alpha, hx, hy, half_angle): a lower bound of E over the node, an upper bound of E at
    its centre, and how many points of that upper bound are not exact (coarse nodes only: a fine node's
    is E at its centre, from the candidate lists or else the buckets, `Buckets`).

    Per scan point at range r, over the node it lies within 2 r sin(half_angle / 2) (rotation) of the
    rectangle of half-widths (hx, hy) around its position w at the centre. The smallest distance over that
    rectangle is bounded below by the pooled level whose window covers it and by the distance of the
    rectangle to the map's bounding box; at fine levels also by d(w) minus the rectangle's half-diagonal
    (d(w) exact: from the cell's list, else from the buckets), or, when the box the node can move the
    point in lies in its cell, the distance from that box to the list. The rotation's reach is
    subtracted, the rest put through the kernel's rho (squared by default: `kernel_code`, `kernel_constants` of
    slambench.search.kernels; rho is non-decreasing, so a lower bound of d gives one of rho(d)) and summed. A
    zero-size node's bound is E at its centre. The upper bound at the centre uses the exact d(w) at fine levels
    and the distance to the nearest map point of w's cell at coarse ones.

    A node whose partial sum reaches `threshold` stops there (it is pruned; its bound is still a lower
    bound) and gets an upper bound of +inf.
    """
    n_levels, ny, nx = levels.shape
    inv = 1.0 / cell
    top_half = 0.5 * cell * (1 << (n_levels - 2))  # the top window covers a half-width this large
    n_nodes = nodes.shape[0]
    lower = np.empty(n_nodes)
    upper = np.empty(n_nodes)
    inexact = np.zeros(n_nodes, dtype=np.int64)
    for n in range(n_nodes):
        cx, cy, ca, hx, hy, ha = nodes[n, 0], nodes[n, 1], nodes[n, 2], nodes[n, 3], nodes[n, 4], nodes[n, 5]
        cos_a = math.cos(ca)
        sin_a = math.sin(ca)
        chord = 2.0 * math.sin(0.5 * min(ha, math.pi))
        sin_half = math.sin(min(ha, 0.5 * math.pi))  # the rotation's reach per axis (fine nodes: ha small)
        one_minus_cos = 1.0 - math.cos(min(ha, math.pi))
        half = max(hx, hy)
        slack = 0.0
        if half <= 0.0:
            level = 0
        elif 2.0 * half <= cell:
            level = 1
        else:
            level = 1 + int(math.ceil(math.log2(2.0 * half * inv) - 1e-12))
            if level > n_levels - 1:
                level = n_levels - 1
                slack = math.hypot(max(hx - top_half, 0.0), max(hy - top_half, 0.0))
        width = 1 if level == 0 else (1 << (level - 1)) + 1
        fine = level <= FINE_LEVEL
        wx_half = min(hx, top_half)
        wy_half = min(hy, top_half)
        diagonal = math.hypot(hx, hy)
        lb = 0.0
        ub = 0.0
        missing = 0
        stopped = False
        for k in range(scan_x.shape[0]):
            wx = cos_a * scan_x[k] - sin_a * scan_y[k] + cx
            wy = sin_a * scan_x[k] + cos_a * scan_y[k] + cy
            # the pooled level over the translation rectangle
            i0 = int(math.floor((wx - wx_half - ox) * inv))
            j0 = int(math.floor((wy - wy_half - oy) * inv))

            if level <= 1 or i0 >= nx or j0 >= ny or i0 + width <= 0 or j0 + width <= 0:
                t = 0.0  # sub-cell nodes: the exact distance below is the tighter bound
            else:
                t = levels[level, max(j0, 0), max(i0, 0)] * MM
                if i0 < 0 or j0 < 0:
                    t = min(t, MARGIN_M)
            t -= slack
            gap_x = max(bbox[0] - (wx + hx), 0.0, (wx - hx) - bbox[2])
            gap_y = max(bbox[1] - (wy + hy), 0.0, (wy - hy) - bbox[3])
            if gap_x > 0.0 or gap_y > 0.0:
                t = max(t, math.hypot(gap_x, gap_y))
            # the distance at w itself
            box_bound = 0.0
            i = int(math.floor((wx - ox) * inv))
            j = int(math.floor((wy - oy) * inv))
            if 0 <= i < nx and 0 <= j < ny:
                at = j * nx + i
                if fine and offsets[at + 1] > offsets[at]:
                    # Where the point can be over the node: within (ex, ey) of w, the translation's
                    # half-widths plus the rotation's displacement (1 - cos) q + sin J q per axis, q = w - t.
                    qx = abs(wx - cx)
                    qy = abs(wy - cy)
                    ex = hx + one_minus_cos * qx + sin_half * qy
                    ey = hy + one_minus_cos * qy + sin_half * qx
                    x0 = ox + cell * i
                    y0 = oy + cell * j
                    # that box inside the cell: its list holds the nearest point of all of it, and the
                    # distance to the box is the point's bound (else the distance to w less the reaches)
                    boxed = wx - ex >= x0 and wx + ex < x0 + cell and wy - ey >= y0 and wy + ey < y0 + cell
                    best = np.inf
                    best_box = np.inf
                    for s in range(offsets[at], offsets[at + 1]):
                        p = candidates[s]
                        dx = wx - map_x[p]
                        dy = wy - map_y[p]
                        best = min(best, dx * dx + dy * dy)
                        gx = max(abs(dx) - ex, 0.0)
                        gy = max(abs(dy) - ey, 0.0)
                        best_box = min(best_box, gx * gx + gy * gy)
                    point_lower = math.sqrt(best)
                    point_upper = point_lower
                    if boxed:
                        box_bound = math.sqrt(best_box)
                elif fine:  # no list: the exact distance from the buckets, so that tiny nodes converge
                    point_lower = math.sqrt(
                        _nearest_squared(wx, wy, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start)
                    )
                    point_upper = point_lower
                else:
                    p = nearest[j, i]
                    point_upper = math.hypot(wx - map_x[p], wy - map_y[p])
                    missing += 1
                    point_lower = 0.0
            elif fine:
                point_lower = math.sqrt(
                    _nearest_squared(wx, wy, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start)
                )
                point_upper = point_lower
            else:
                point_lower = math.hypot(max(bbox[0] - wx, 0.0, wx - bbox[2]), max(bbox[1] - wy, 0.0, wy - bbox[3]))
                p = nearest[min(max(j, 0), ny - 1), min(max(i, 0), nx - 1)]
                point_upper = math.hypot(wx - map_x[p], wy - map_y[p])
                missing += 1
            t = max(t, point_lower - diagonal)
            b = max(t - chord * scan_r[k], box_bound)
            if b > 0.0:
                lb += rho_at(b, kernel_code, kernel_constants)
                if lb >= threshold:
                    stopped = True
                    break
            ub += rho_at(point_upper, kernel_code, kernel_constants)
        lower[n] = lb * (1.0 - 1e-12)  # against the rounding of the sums: a bound, never above
        upper[n] = np.inf if stopped else ub
        inexact[n] = missing
    return lower, upper, inexact


@dataclass(frozen=True)
class Buckets:
    """The map points sorted into square buckets (CSR), for exact nearest-point searches by rings."""

    origin: np.ndarray  # (2,)
    size: float
    shape: tuple[int, int]  # (nby, nbx)
    order: np.ndarray  # int64 map point indices, bucket by bucket
    start: np.ndarray  # int64 (nby * nbx + 1,)

    @classmethod
    def of(cls, map_points: np.ndarray, size: float = 0.5) -> Buckets:
        origin = map_points.min(axis=0)
        cells = np.floor((map_points - origin) / size).astype(np.int64)
        nbx, nby = int(cells[:, 0].max()) + 1, int(cells[:, 1].max()) + 1
        keys = cells[:, 1] * nbx + cells[:, 0]
        order = np.argsort(keys, kind="stable")
        start = np.searchsorted(keys[order], np.arange(nbx * nby + 1)).astype(np.int64)
        return cls(origin, float(size), (nby, nbx), order.astype(np.int64), start)


@njit(cache=True, nogil=True)
def _nearest_in_buckets(wx, wy, map_x, map_y, bx0, by0, size, nbx, nby, order, start):  # pragma: no cover
    # (squared distance, index) of w's nearest map point; ties: the first found. Rings of buckets around
    # w's bucket (clamped into the grid), each clipped to the grid, until no farther ring can hold a nearer
    # point. With (gx, gy) w's distance outside the grid per axis, a bucket of ring r + 1 is r + 1 buckets
    # away from w's along x or y: at least (gx + r size, gy) or (gx, gy + r size) away.
    fx = (wx - bx0) / size
    fy = (wy - by0) / size
    ci = min(max(int(math.floor(fx)), 0), nbx - 1)
    cj = min(max(int(math.floor(fy)), 0), nby - 1)
    gx = max(-fx, 0.0, fx - nbx) * size
    gy = max(-fy, 0.0, fy - nby) * size
    best = np.inf
    index = -1
    ring = 0
    largest = max(nbx, nby)
    while ring <= largest:
        for j in range(max(cj - ring, 0), min(cj + ring, nby - 1) + 1):
            edge = j == cj - ring or j == cj + ring
            step = 1 if edge else 2 * ring
            i = ci - ring
            if edge:
                i = max(i, 0)
            while i <= ci + ring and i < nbx:
                if i >= 0:
                    b = j * nbx + i
                    for s in range(start[b], start[b + 1]):
                        p = order[s]
                        d2 = (wx - map_x[p]) ** 2 + (wy - map_y[p]) ** 2
                        if d2 < best:
                            best = d2
                            index = p
                if step == 0:
                    break
                i += step
        reach = ring * size
        beyond = min((gx + reach) ** 2 + gy * gy, gx * gx + (gy + reach) ** 2)
        if best <= beyond:
            break
        ring += 1
    return best, index


@njit(cache=True, nogil=True)
def _nearest_squared(wx, wy, map_x, map_y, bx0, by0, size, nbx, nby, order, start):  # pragma: no cover
    return _nearest_in_buckets(wx, wy, map_x, map_y, bx0, by0, size, nbx, nby, order, start)[0]


@njit(cache=True, nogil=True)
def _cell_list(wx, wy, ox, oy, inv, shape_x, shape_y, offsets):  # pragma: no cover - compiled
    # (first, last) of the candidate list of w's cell in a CSR grid; (0, 0) beyond the grid
    i = int(math.floor((wx - ox) * inv))
    j = int(math.floor((wy - oy) * inv))
    if 0 <= i < shape_x and 0 <= j < shape_y:
        at = j * shape_x + i
        return offsets[at], offsets[at + 1]
    return 0, 0


@njit(cache=True, nogil=True)
def _nearest_in_list(wx, wy, first, last, candidates, map_x, map_y):  # pragma: no cover - compiled
    # (squared distance, index) of the nearest of candidates[first:last]; ties: the first in the list
    best = np.inf
    index = -1
    for s in range(first, last):
        p = candidates[s]
        d2 = (wx - map_x[p]) ** 2 + (wy - map_y[p]) ** 2
        if d2 < best:
            best = d2
            index = p
    return best, index


@njit(cache=True, nogil=True)
def _nearest_point(
    wx, wy, ox, oy, inv, shape_x, shape_y, offsets, candidates, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start
):  # pragma: no cover - compiled
    # (squared distance, index) of w's nearest map point: through the candidate list of w's cell, or (no
    # list: far from the map, a dense corner, beyond the grid) the buckets. Ties: the first found.
    first, last = _cell_list(wx, wy, ox, oy, inv, shape_x, shape_y, offsets)
    if last > first:
        return _nearest_in_list(wx, wy, first, last, candidates, map_x, map_y)
    return _nearest_in_buckets(wx, wy, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start)


FAR_CELL_M = 0.5
FAR_MARGIN_M = 8.0  # the far lists cover the map's bounding box grown by this much
FAR_MAX_CANDIDATES = 64


@dataclass(frozen=True)
class FarLists:
    """Candidate lists of coarse cells (FAR_CELL_M) over the map's bounding box grown by FAR_MARGIN_M, for
    the points the grids have no list for (far from the map), where a ring search visits every bucket of
    a square twice as wide as the distance and a list holds a few dozen points.

    A cell's list is every map point within d(centre) + 2 half-diagonals of its centre (as the grids'
    lists) that no single point dominates over the cell: p is dropped when one of the nearest points of
    the cell's centre and corners is strictly nearer than p to all four corners (then to the whole square:
    it lies on that point's side of their bisector), so p is no point's nearest in the cell. A far wall
    keeps only the points facing the cell. Cells whose list would exceed FAR_MAX_CANDIDATES get none (the
    buckets answer there). Built in the process from the buckets (bench/nearest.py prints how long).
    """

    origin: np.ndarray  # (2,)
    cell: float
    shape: tuple[int, int]  # (ny, nx)
    offsets: np.ndarray  # int32 (ny * nx + 1,)
    candidates: np.ndarray  # int32

    @classmethod
    def of(cls, map_points: np.ndarray, buckets: Buckets) -> FarLists:
        bbox = _bbox(map_points)
        origin = bbox[:2] - FAR_MARGIN_M
        nx, ny = (int(v) for v in np.ceil((bbox[2:] + FAR_MARGIN_M - origin) / FAR_CELL_M))
        map_x = np.ascontiguousarray(map_points[:, 0])
        map_y = np.ascontiguousarray(map_points[:, 1])
        b = buckets
        table, counts = _far_table(
            origin[0], origin[1], FAR_CELL_M, nx, ny, map_x, map_y,
            b.origin[0], b.origin[1], b.size, b.shape[1], b.shape[0], b.order, b.start,
        )  # fmt: skip
        counts[counts > FAR_MAX_CANDIDATES] = 0
        offsets = np.zeros(nx * ny + 1, dtype=np.int32)
        offsets[1:] = np.cumsum(counts)
        keep = np.arange(FAR_MAX_CANDIDATES)[None, :] < counts[:, None]
        return cls(origin, FAR_CELL_M, (ny, nx), offsets, np.ascontiguousarray(table[keep], dtype=np.int32))


@njit(cache=True, nogil=True)
def _far_table(ox, oy, cell, nx, ny, map_x, map_y, bx0, by0, size, nbx, nby, order, start):  # pragma: no cover
    # (cells, FAR_MAX_CANDIDATES) lists and their lengths (FAR_MAX_CANDIDATES + 1: too many); see FarLists
    corners = np.empty((ny + 1, nx + 1), dtype=np.int64)
    for j in range(ny + 1):
        for i in range(nx + 1):
            corners[j, i] = _nearest_in_buckets(
                ox + cell * i, oy + cell * j, map_x, map_y, bx0, by0, size, nbx, nby, order, start
            )[1]
    table = np.empty((nx * ny, FAR_MAX_CANDIDATES), dtype=np.int32)
    counts = np.zeros(nx * ny, dtype=np.int64)
    dominators = np.empty(5, dtype=np.int64)
    corner_x = np.empty(4)
    corner_y = np.empty(4)
    hd = cell * math.sqrt(0.5)
    for j in range(ny):
        for i in range(nx):
            qx = ox + cell * (i + 0.5)
            qy = oy + cell * (j + 0.5)
            d2, nearest = _nearest_in_buckets(qx, qy, map_x, map_y, bx0, by0, size, nbx, nby, order, start)
            dominators[0] = nearest
            for c in range(4):
                corner_x[c] = ox + cell * (i + c % 2)
                corner_y[c] = oy + cell * (j + c // 2)
                dominators[1 + c] = corners[j + c // 2, i + c % 2]
            radius = math.sqrt(d2) + 2.0 * hd + 1e-9
            r2 = radius * radius
            b0x = max(int(math.floor((qx - radius - bx0) / size)), 0)
            b1x = min(int(math.floor((qx + radius - bx0) / size)), nbx - 1)
            b0y = max(int(math.floor((qy - radius - by0) / size)), 0)
            b1y = min(int(math.floor((qy + radius - by0) / size)), nby - 1)
            at = j * nx + i
            n = 0
            for bj in range(b0y, b1y + 1):
                for bi in range(b0x, b1x + 1):
                    bk = bj * nbx + bi
                    for s in range(start[bk], start[bk + 1]):
                        p = order[s]
                        if (map_x[p] - qx) ** 2 + (map_y[p] - qy) ** 2 > r2:
                            continue
                        dominated = False
                        for e in range(5):
                            q = dominators[e]
                            if q == p:
                                continue
                            closer = 0
                            for c in range(4):
                                to_p = (corner_x[c] - map_x[p]) ** 2 + (corner_y[c] - map_y[p]) ** 2
                                to_q = (corner_x[c] - map_x[q]) ** 2 + (corner_y[c] - map_y[q]) ** 2
                                if to_q < to_p:
                                    closer += 1
                            if closer == 4:
                                dominated = True
                                break
                        if not dominated:
                            if n < FAR_MAX_CANDIDATES:
                                table[at, n] = p
                            n += 1
            counts[at] = min(n, FAR_MAX_CANDIDATES + 1)
    return table, counts


class GridNearest:
    """Exact nearest map points of world points through a map's grids: the candidate list of each point's
    cell, else (far from the map) the list of its coarse cell (FarLists), else the buckets. The same point
    as a KD-tree's nearest, up to exact ties of distance (then the first in list or bucket order)."""

    def __init__(self, grids: BoundGrids) -> None:
        self.grids = grids
        self.buckets = Buckets.of(grids.map_points)
        self.far = FarLists.of(grids.map_points, self.buckets)
        self.map_x = np.ascontiguousarray(grids.map_points[:, 0])
        self.map_y = np.ascontiguousarray(grids.map_points[:, 1])

    def query(self, world_points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distances (k,) and indices (k,) of the nearest map point of each (k, 2) world point."""
        g, f, b = self.grids, self.far, self.buckets
        ny, nx = g.shape
        world = np.ascontiguousarray(world_points, dtype=float).reshape(-1, 2)
        return nearest_points(
            world, *g.origin, g.cell, nx, ny, g.offsets, g.candidates,
            *f.origin, f.cell, f.shape[1], f.shape[0], f.offsets, f.candidates,
            self.map_x, self.map_y, *b.origin, b.size, b.shape[1], b.shape[0], b.order, b.start,
        )  # fmt: skip


_NEAREST: dict[int, GridNearest] = {}  # by id of the grids, which each entry keeps alive


def nearest_for(grids: BoundGrids) -> GridNearest:
    """The GridNearest of these grids, made once per process (its far lists depend only on the map)."""
    with _MEMORY_LOCK:
        found = _NEAREST.get(id(grids))
        if found is not None:
            _NEAREST[id(grids)] = _NEAREST.pop(id(grids))  # least recently used last: evicted first
            return found
    nearest = GridNearest(grids)
    with _MEMORY_LOCK:
        while len(_NEAREST) >= _MEMORY_SIZE:
            _NEAREST.pop(next(iter(_NEAREST)))
        _NEAREST[id(grids)] = nearest
    return nearest


@njit(cache=True, nogil=True)
def point_distances(
    poses,
    scan_x,
    scan_y,
    ox,
    oy,
    cell,
    shape_x,
    shape_y,
    offsets,
    candidates,
    map_x,
    map_y,
    bx0,
    by0,
    bucket,
    nbx,
    nby,
    order,
    start,
):  # pragma: no cover - compiled
    """(n, k) exact distances of the scan points at each pose to the map (`_nearest_point`)."""
    inv = 1.0 / cell
    out = np.empty((poses.shape[0], scan_x.shape[0]))
    for n in range(poses.shape[0]):
        cos_a = math.cos(poses[n, 2])
        sin_a = math.sin(poses[n, 2])
        for k in range(scan_x.shape[0]):
            wx = cos_a * scan_x[k] - sin_a * scan_y[k] + poses[n, 0]
            wy = sin_a * scan_x[k] + cos_a * scan_y[k] + poses[n, 1]
            best, _ = _nearest_point(
                wx, wy, ox, oy, inv, shape_x, shape_y, offsets, candidates, map_x, map_y, bx0, by0, bucket, nbx, nby,
                order, start,
            )  # fmt: skip
            out[n, k] = math.sqrt(best)
    return out


@njit(cache=True, nogil=True)
def nearest_points(
    world,
    ox,
    oy,
    cell,
    shape_x,
    shape_y,
    offsets,
    candidates,
    far_ox,
    far_oy,
    far_cell,
    far_shape_x,
    far_shape_y,
    far_offsets,
    far_candidates,
    map_x,
    map_y,
    bx0,
    by0,
    bucket,
    nbx,
    nby,
    order,
    start,
):  # pragma: no cover - compiled
    """Distances (k,) and indices (k,) of the nearest map point of each (k, 2) world point: through the
    grids' list of its cell, else the far list of its coarse cell (FarLists), else the buckets."""
    inv = 1.0 / cell
    far_inv = 1.0 / far_cell
    k = world.shape[0]
    distances = np.empty(k)
    indices = np.empty(k, dtype=np.int64)
    for n in range(k):
        wx, wy = world[n, 0], world[n, 1]
        first, last = _cell_list(wx, wy, ox, oy, inv, shape_x, shape_y, offsets)
        if last > first:
            best, index = _nearest_in_list(wx, wy, first, last, candidates, map_x, map_y)
        else:
            first, last = _cell_list(wx, wy, far_ox, far_oy, far_inv, far_shape_x, far_shape_y, far_offsets)
            if last > first:
                best, index = _nearest_in_list(wx, wy, first, last, far_candidates, map_x, map_y)
            else:
                best, index = _nearest_in_buckets(wx, wy, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start)
        distances[n] = math.sqrt(best)
        indices[n] = index
    return distances, indices
