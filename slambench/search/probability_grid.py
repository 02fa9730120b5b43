"""The map as a probability grid and its precomputation stack: the structures of csm's correlative matcher.

Hess et al. 2016 ("Real-time loop closure in 2D LIDAR SLAM", section V) score a pose by the mean grid value at
the scan's points, and bound the score of every pose of a 2^h x 2^h block of translations by one lookup per
point in the grid max-pooled over 2^h x 2^h windows (the precomputation stack). Here:

- `values[0]`: per cell of side `resolution`, P_MIN + (P_MAX - P_MIN) exp(-d^2 / (2 sigma^2)), d the distance
  from the cell's centre to the centre of the nearest cell holding a map point (a hit): the hits blurred by a
  Gaussian of width sigma (by default the resolution), with Cartographer's probability limits 0.1 and 0.9.
  The distance is scipy's exact Euclidean distance transform of the hit cells.
- `values[h]`, h >= 1: the maximum of values[0] over the 2^h x 2^h cells whose lower-left cell is this one
  (built by doubling: the window of 2^h is four windows of 2^(h-1)).
- The area is the map's bounding box grown by MARGIN_M, and by 2^(levels-1) more cells on the low sides, so
  that every window of a cell outside the area lies wholly outside the map: a lookup outside the area reads
  P_MIN at every level, which is exact.

The grids depend only on the map and the settings: built once per map and settings in a process (`MEMORY`, a
small LRU keyed by content hash), about a second for a 30 m map at 5 cm; the build is the method's per-map setup.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from slambench.store import cache

P_MIN = 0.1  # Cartographer's kMinProbability: far from every hit, and outside the grid
P_MAX = 0.9  # Cartographer's kMaxProbability: at a hit
MARGIN_M = 1.0
GRID_VERSION = 1


@dataclass(frozen=True)
class ProbabilityGrid:
    """The stack of one map (module docstring). values[h, iy, ix]; cell (ix, iy) spans origin + cell * [ix, ix + 1)."""

    origin: np.ndarray  # (2,) world coordinates of the lower-left corner of cell (0, 0)
    resolution: float
    sigma: float
    values: np.ndarray  # (levels, ny, nx) float64, C-contiguous

    @property
    def levels(self) -> int:
        return self.values.shape[0]

    def cells(self, world: np.ndarray) -> np.ndarray:
        """The (ix, iy) cell of each world point (..., 2), int64 (possibly outside the grid)."""
        return np.floor((world - self.origin) / self.resolution).astype(np.int64)

    def lookup(self, cells: np.ndarray, level: int = 0) -> np.ndarray:
        """values[level] at cells (..., 2), P_MIN outside the grid."""
        ny, nx = self.values.shape[1:]
        ix, iy = cells[..., 0], cells[..., 1]
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        out = np.full(ix.shape, P_MIN)
        out[inside] = self.values[level, iy[inside], ix[inside]]
        return out

    def spline(self) -> np.ndarray:
        """Cubic B-spline coefficients of values[0] (scipy.ndimage.spline_filter), for `smooth`."""
        from scipy import ndimage  # imported on use, like scipy everywhere on `slambench status`'s path

        return ndimage.spline_filter(self.values[0], order=3, mode="nearest")

    def smooth(self, coefficients: np.ndarray, world: np.ndarray) -> np.ndarray:
        """The bicubic (B-spline) interpolation of values[0] at world points (k, 2), cell centres at the nodes."""
        coordinates = ((world - self.origin) / self.resolution - 0.5)[:, ::-1].T  # (row = y, column = x)
        from scipy import ndimage

        return ndimage.map_coordinates(coefficients, coordinates, order=3, mode="nearest", prefilter=False)


def build(map_points: np.ndarray, resolution: float, levels: int, sigma: float) -> ProbabilityGrid:
    map_points = np.asarray(map_points, dtype=float)
    if map_points.ndim != 2 or map_points.shape[1] != 2 or len(map_points) == 0:
        raise ValueError("a probability grid needs a non-empty (m, 2) array of map points")
    pad = (1 << (levels - 1)) * resolution
    origin = map_points.min(axis=0) - MARGIN_M - pad
    shape_xy = np.ceil((map_points.max(axis=0) + MARGIN_M - origin) / resolution).astype(int) + 1
    hits = np.zeros((shape_xy[1], shape_xy[0]), dtype=bool)
    cells = np.floor((map_points - origin) / resolution).astype(np.int64)
    hits[cells[:, 1], cells[:, 0]] = True
    from scipy import ndimage

    distance = ndimage.distance_transform_edt(~hits, sampling=resolution)
    values = np.empty((levels, *hits.shape))
    values[0] = P_MIN + (P_MAX - P_MIN) * np.exp(-np.square(distance) / (2.0 * sigma * sigma))
    for h in range(1, levels):
        values[h] = _pooled(values[h - 1], 1 << (h - 1))
    return ProbabilityGrid(origin=origin, resolution=float(resolution), sigma=float(sigma), values=values)


def _pooled(previous: np.ndarray, step: int) -> np.ndarray:
    """max of `previous` over (x, y) offsets {0, step}^2: windows of 2 step from windows of step (P_MIN beyond)."""
    ny, nx = previous.shape
    padded = np.full((ny + step, nx + step), P_MIN)
    padded[:ny, :nx] = previous
    return np.maximum(
        np.maximum(padded[:ny, :nx], padded[:ny, step : nx + step]),
        np.maximum(padded[step : ny + step, :nx], padded[step : ny + step, step : nx + step]),
    )


MEMORY: cache.MemoryCache[ProbabilityGrid] = cache.MemoryCache(4, "probability grids")  # by content hash


def grid_for(map_points: np.ndarray, resolution: float, levels: int, sigma: float) -> tuple[ProbabilityGrid, str]:
    """The map's grid at these settings and where it came from, "memory" or "built"."""
    map_points = np.ascontiguousarray(map_points, dtype=float)
    key = cache.content_hash("probability-grid", repr((GRID_VERSION, resolution, levels, sigma)), map_points)
    grid = MEMORY.get(key)
    if grid is not None:
        return grid, "memory"
    return MEMORY.put(key, build(map_points, resolution, levels, sigma)), "built"


# ----------------------------------------------------------------------------------- the compiled scoring


@njit(cache=True, nogil=True)
def score_nodes(values, base, nodes, out):  # pragma: no cover - compiled
    """out[n] = mean over points p of values[h, base[k, p, 1] + j, base[k, p, 0] + i], node n = (k, i, j, h).

    base[k] holds the cells of the scan rotated by the k-th angle at the zero offset; P_MIN outside the grid.
    """
    levels, ny, nx = values.shape
    count = base.shape[1]
    for n in range(nodes.shape[0]):
        k, i, j, h = nodes[n, 0], nodes[n, 1], nodes[n, 2], nodes[n, 3]
        total = 0.0
        for p in range(count):
            cx = base[k, p, 0] + i
            cy = base[k, p, 1] + j
            if cx >= 0 and cx < nx and cy >= 0 and cy < ny:
                total += values[h, cy, cx]
            else:
                total += P_MIN
        out[n] = total / count


@njit(cache=True, nogil=True)
def depth_first(values, base, stack, scores, size, best, limit, nx_poses, ny_poses):  # pragma: no cover
    """Hess et al.'s depth-first branch and bound, run until it has scored `limit` nodes or the stack is empty.

    stack[:size] holds nodes (k, i, j, h) with their scores in scores[:size], the most promising on top (last).
    A node whose score (an upper bound of every pose in it) does not beat best[0] is dropped; a leaf (h = 0)
    that beats it becomes the best (best = [score, k, i, j]); any other node is replaced by its up to four
    children (the offsets {0, 2^(h-1)}^2 that lie in the window), scored and pushed best on top.
    Returns (the new stack size, the nodes scored).
    """
    spent = 0
    children = np.empty((4, 4), dtype=np.int64)
    child_scores = np.empty(4)
    while size > 0:
        top = size - 1
        if scores[top] <= best[0]:
            size -= 1
            continue
        k, i, j, h = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        if h == 0:
            best[0], best[1], best[2], best[3] = scores[top], k, i, j
            size -= 1
            continue
        half = 1 << (h - 1)
        count = 0
        for a in range(2):
            for b in range(2):
                ci, cj = i + a * half, j + b * half
                if ci < nx_poses and cj < ny_poses:
                    children[count, 0], children[count, 1], children[count, 2], children[count, 3] = k, ci, cj, h - 1
                    count += 1
        if spent + count > limit:
            break
        size -= 1
        score_nodes(values, base, children[:count], child_scores[:count])
        spent += count
        # push in ascending order of score (stable), so that the best child is on top
        order = np.argsort(child_scores[:count], kind="mergesort")
        for r in range(count):
            c = order[r]
            stack[size, 0], stack[size, 1], stack[size, 2], stack[size, 3] = (
                children[c, 0],
                children[c, 1],
                children[c, 2],
                children[c, 3],
            )
            scores[size] = child_scores[c]
            size += 1
    return size, spent
