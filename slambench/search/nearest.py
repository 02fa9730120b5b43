"""Exact nearest map points through a map's bound grids: the structures of the exact objective's pairing and of bnb.

Owns the map points sorted into buckets (`Buckets`, for ring searches), the coarse candidate lists far from the
map (`FarLists`), `GridNearest` (the nearest point of any world point, the same as a KD-tree's up to exact ties),
its per-process cache (`MEMORY`) and the compiled searches that branch and bound and ICP's pairing call. They
are built in the process from the grids (milliseconds): only the grids are worth caching on disk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from slambench.search.bound_grids import BoundGrids, bounding_box
from slambench.store.cache import MemoryCache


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
def nearest_squared(wx, wy, map_x, map_y, bx0, by0, size, nbx, nby, order, start):  # pragma: no cover
    return _nearest_in_buckets(wx, wy, map_x, map_y, bx0, by0, size, nbx, nby, order, start)[0]


@njit(cache=True, nogil=True, inline="always")
def _cell_list(wx, wy, ox, oy, inv, shape_x, shape_y, offsets):  # pragma: no cover - compiled
    # (first, last) of the candidate list of w's cell in a CSR grid; (0, 0) beyond the grid
    i = int(math.floor((wx - ox) * inv))
    j = int(math.floor((wy - oy) * inv))
    if 0 <= i < shape_x and 0 <= j < shape_y:
        at = j * shape_x + i
        return offsets[at], offsets[at + 1]
    return 0, 0


@njit(cache=True, nogil=True, inline="always")
def _nearest_in_list(wx, wy, first, last, candidates, map_x, map_y):  # pragma: no cover - compiled
    # (squared distance, index) of the nearest of candidates[first:last]; ties: the first in the list. Selects,
    # not branches: which entry is the nearest is a coin toss the branch predictor loses
    best = np.inf
    index = -1
    for s in range(first, last):
        p = candidates[s]
        d2 = (wx - map_x[p]) ** 2 + (wy - map_y[p]) ** 2
        index = p if d2 < best else index
        best = d2 if d2 < best else best
    return best, index


@njit(cache=True, nogil=True, inline="always")
def nearest_point(
    wx, wy, ox, oy, inv, shape_x, shape_y, offsets, candidates, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start
):  # pragma: no cover - compiled
    # (squared distance, index) of w's nearest map point: through the candidate list of w's cell, or (no
    # list: far from the map, a dense corner, beyond the grid) the buckets. Ties: the first found. Inlined into
    # its callers' loops, with the list's branch-free minimum (measured: the exact E of a pose of a Killian
    # benchmark scan went from 22.6 to 13.9 us).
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
        bbox = bounding_box(map_points)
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


MEMORY: MemoryCache[GridNearest] = MemoryCache(4, "grid nearest")  # by id of the grids, which each entry keeps alive


def nearest_for(grids: BoundGrids) -> GridNearest:
    """The GridNearest of these grids, made once per process (its far lists depend only on the map)."""
    return MEMORY.get_or_build(id(grids), lambda: GridNearest(grids))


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
    """(n, k) exact distances of the scan points at each pose to the map (`nearest_point`)."""
    inv = 1.0 / cell
    out = np.empty((poses.shape[0], scan_x.shape[0]))
    for n in range(poses.shape[0]):
        cos_a = math.cos(poses[n, 2])
        sin_a = math.sin(poses[n, 2])
        for k in range(scan_x.shape[0]):
            wx = cos_a * scan_x[k] - sin_a * scan_y[k] + poses[n, 0]
            wy = sin_a * scan_x[k] + cos_a * scan_y[k] + poses[n, 1]
            best, _ = nearest_point(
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
