"""Branch and bound's bounds: a lower bound of E over a box of poses, and the exact E, through the bound grids.

Owns `node_bounds` (the compiled pass over a batch of nodes that bnb's certificate rests on) and `ExactEnergy`,
which binds a problem's scan and kernel to a map's grids and nearest-point buckets for it. Apart from bnb's
search loop, so that the bound can be read and tested on its own.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slambench.algorithms.bnb_coupled import coupled_bounds
from slambench.algorithms.bnb_refine import icp_refine, least_energies, pose_energy
from slambench.search.bound_grids import MARGIN_M, MM, BoundGrids
from slambench.search.kernels import SQUARED
from slambench.search.nearest import Buckets, nearest_squared, point_distances
from slambench.search.problem import Problem
from slambench.search.rho import rho_at

FINE_LEVEL = 2  # nodes up to this level (side <= 2 cells) also use the exact distance at each point
COUPLED_MAX_HALF_RAD = 0.02  # the coupled bound's linearised rotation: nodes up to this half-angle (1.1 deg)
COUPLED_MAX_HALF_CELLS = 2.0  # and up to this half-width in cells (measured: 1 and 2 with block lists, 2 the faster)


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
                        nearest_squared(wx, wy, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start)
                    )
                    point_upper = point_lower
                else:
                    p = nearest[j, i]
                    # sqrt, not math.hypot: numba's hypot was two thirds of this pass (8.9 to 3.0 us a node, in cache)
                    point_upper = math.sqrt((wx - map_x[p]) ** 2 + (wy - map_y[p]) ** 2)
                    missing += 1
                    point_lower = 0.0
            elif fine:
                point_lower = math.sqrt(nearest_squared(wx, wy, map_x, map_y, bx0, by0, bucket, nbx, nby, order, start))
                point_upper = point_lower
            else:
                point_lower = math.hypot(max(bbox[0] - wx, 0.0, wx - bbox[2]), max(bbox[1] - wy, 0.0, wy - bbox[3]))
                p = nearest[min(max(j, 0), ny - 1), min(max(i, 0), nx - 1)]
                point_upper = math.sqrt((wx - map_x[p]) ** 2 + (wy - map_y[p]) ** 2)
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


class ExactEnergy:
    """Exact E of poses through the bound grids' candidate lists (all map points where a cell has none),
    and the bounds of nodes (`bounds`)."""

    def __init__(self, problem: Problem, grids: BoundGrids, *, coupled: bool = True) -> None:
        self.problem = problem
        self.coupled = coupled and problem.kernel.code == SQUARED  # the coupled bound is the squared kernel's
        self.grids = grids
        # Points in a spread-out order, so that a node's partial sum grows fast and it stops early.
        scan = problem.scan_points[np.argsort((np.arange(len(problem.scan_points)) * 0.6180339887498949) % 1.0)]
        self.scan_x = np.ascontiguousarray(scan[:, 0])
        self.scan_y = np.ascontiguousarray(scan[:, 1])
        self.scan_r = np.hypot(self.scan_x, self.scan_y)
        self.map_x = np.ascontiguousarray(grids.map_points[:, 0])
        self.map_y = np.ascontiguousarray(grids.map_points[:, 1])
        self.buckets = Buckets.of(grids.map_points)
        self.kernel = problem.kernel
        self.kernel_constants = self.kernel.constants
        g, b = grids, self.buckets
        # the exact nearest-point searches' arguments (`nearest.nearest_point`), in the order every caller takes them
        self.exact_args = (
            self.scan_x, self.scan_y, *g.origin, g.cell, g.shape[1], g.shape[0], g.offsets, g.candidates, self.map_x,
            self.map_y, *b.origin, b.size, b.shape[1], b.shape[0], b.order, b.start,
        )  # fmt: skip

    def bounds(self, nodes: np.ndarray, threshold: float = math.inf) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lower bounds over the nodes (a node stops summing at `threshold`), upper bounds at their centres; under
        the squared kernel, small nodes that the per-point bound keeps get the coupled bound too (the larger)."""
        nodes = np.ascontiguousarray(nodes, dtype=float)
        if not self.coupled:
            return self._per_point_bounds(nodes, threshold)
        cell = COUPLED_MAX_HALF_CELLS * self.grids.cell
        small = (np.maximum(nodes[:, 3], nodes[:, 4]) <= cell) & (nodes[:, 5] <= COUPLED_MAX_HALF_RAD)
        lower, upper = np.zeros(len(nodes)), np.zeros(len(nodes))
        inexact = np.zeros(len(nodes), dtype=np.int64)
        complete = np.zeros(len(nodes), dtype=bool)
        if small.any():  # the coupled pass reads each point's lists: it gives the per-point bound and E too
            lower[small], upper[small], complete[small] = self._coupled_bounds(nodes[small], threshold)
        rest = ~complete
        if rest.any():
            rest_lower, upper[rest], inexact[rest] = self._per_point_bounds(nodes[rest], threshold)
            lower[rest] = np.where(small[rest], np.maximum(lower[rest], rest_lower), rest_lower)
        return lower, upper, inexact

    def _coupled_bounds(
        self, nodes: np.ndarray, threshold: float = math.inf
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g = self.grids
        ny, nx = g.shape
        return coupled_bounds(
            nodes, float(threshold), self.scan_x, self.scan_y, self.scan_r, g.origin[0], g.origin[1], g.cell, nx, ny,
            g.offsets, g.candidates, g.block_offsets, g.block_candidates, self.map_x, self.map_y,
        )  # fmt: skip

    def _per_point_bounds(self, nodes: np.ndarray, threshold: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g = self.grids
        return node_bounds(
            nodes,
            threshold,
            self.scan_x,
            self.scan_y,
            self.scan_r,
            g.origin[0],
            g.origin[1],
            g.cell,
            g.levels,
            g.nearest,
            g.offsets,
            g.candidates,
            self.map_x,
            self.map_y,
            g.bbox,
            *self.buckets.origin,
            self.buckets.size,
            self.buckets.shape[1],
            self.buckets.shape[0],
            self.buckets.order,
            self.buckets.start,
            self.kernel.code,
            self.kernel_constants,
        )

    def refine(
        self, pose: np.ndarray, lower: np.ndarray, upper: np.ndarray, limit: int, tolerance: float
    ) -> tuple[np.ndarray, float, int]:
        """IRLS ICP on the exact E from `pose` within [lower, upper] (`bnb_refine.icp_refine`): the best pose, its E
        and the evaluations spent (at most `limit`)."""
        pose, value, spent = icp_refine(
            np.asarray(pose, dtype=float), np.asarray(lower, dtype=float), np.asarray(upper, dtype=float),
            *self.exact_args, self.kernel.code, self.kernel_constants, int(limit), float(tolerance),
        )  # fmt: skip
        return pose, float(value), int(spent)

    def at(self, pose: np.ndarray) -> float:
        """The exact E at one pose (3,), in one compiled call (`bnb_refine.pose_energy`)."""
        return pose_energy(
            np.asarray(pose, dtype=float), np.inf, *self.exact_args, self.kernel.code, self.kernel_constants
        )

    def least(self, poses: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
        """The indices of the `count` poses of (n, 3) with the least exact E, least first (ties: the earlier), and
        their E (`bnb_refine.least_energies`)."""
        poses = np.ascontiguousarray(np.atleast_2d(poses), dtype=float)
        return least_energies(poses, int(count), *self.exact_args, self.kernel.code, self.kernel_constants)

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        poses = np.ascontiguousarray(np.atleast_2d(poses), dtype=float)
        return self.kernel.rho(point_distances(poses, *self.exact_args)).sum(axis=1)
