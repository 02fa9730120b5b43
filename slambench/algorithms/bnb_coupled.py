"""Branch and bound's coupled bound: a lower bound of the squared-distance E over a small node that keeps the scan
points together.

`bnb_bounds.node_bounds` bounds each point's distance over the node on its own, so a node of half-width h loses
about 2 h sum(d_i) below E: near the optimum, where the residuals point every way and cancel in E's gradient, that
forces nodes of a fraction of a millimetre. Here each point's squared distance over the node is bounded below by a
convex quadratic of u = (dx, dy, dalpha), the offset from the node's centre, and their sum is minimised over the
node's box, rigorously from below.

Per point at w (its position at the centre), the node moves it within its reach box w + z, |z_x| <= ex, |z_y| <= ey
(the translation's half-widths plus the rotation's displacement), and the cells that box overlaps hold in their
candidate lists the nearest map point of every position in it (one list when the box lies in a block of up to 3 x 3
cells: slambench.search.block_lists). So d^2(w + z) = min_q |w + z - q|^2 over the lists,
and d^2(w + z) - |z|^2 = min_q (|w - q|^2 + 2 z . (w - q)) is concave in z (a minimum of affine functions). A
concave function lies above the plane through the box's lower diagonal of corners (the pair of opposite corners
with the smaller sum; the plane's tilt across it the middle of what the other two corners allow). Hence
d^2(w + z) >= |z|^2 + a + b . z = |z + b / 2|^2 + a - |b|^2 / 4, from the squared distances at w's four corners:
exact (|w + z - p|^2) where one map point p is the nearest everywhere in the box, and the convex envelope's plane
where the nearest point changes within it (a wall sampled every few centimetres). A point whose plane lies below
its box distance (the least d^2 over the box) at the centre, or at the last quadratic's minimum, adds that
distance as a constant instead; a point whose box reaches a cell with no list adds the distance at w less its
reach.

The rotation is linearised, R(alpha + da) s = R(alpha) s + da J R(alpha) s + e with |e| <= r da^2 / 2, and each
quadratic loses at most 2 |e| (|b / 2| + |B u|). The quadratics' sum Q is convex, so from any u0 of the box
Q(u) >= Q(u0) + grad Q(u0) . (u - u0) >= Q(u0) - grad Q(u0) . u0 - sum_j |grad_j| h_j; u0 comes from exact
coordinate steps, so the bound is Q's minimum to rounding.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slambench.search.block_lists import BLOCK_SIZES

# block_offsets' row of a box of s cells a side is s - 2; read from its shape in the kernel, which numba's cache
# would not recompile for a change in another module
assert tuple(range(2, len(BLOCK_SIZES) + 2)) == BLOCK_SIZES
MAX_CELLS = 9  # the coupled bound reads the lists of at most this many cells per point (else a constant)
COORDINATE_SWEEPS = 12  # exact coordinate steps per quadratic
SELECTIONS = 2  # the points' planes chosen at the centre, then at the quadratic's minimum


@njit(cache=True, nogil=True)
def _box_minimum(const, g0, g1, g2, h00, h02, h12, h22, hx, hy, ha):  # pragma: no cover - compiled
    """A lower bound of Q(u) = const + 2 g . u + u' H u over |u| <= (hx, hy, ha), H = [[h00, 0, h02], [0, h00, h12],
    [h02, h12, h22]], h00 > 0: Q's tangent plane at u0 (exact coordinate steps), least over the box; and u0."""
    u0 = 0.0
    u1 = 0.0
    u2 = 0.0
    for _ in range(COORDINATE_SWEEPS):
        u0 = min(max(-(g0 + h02 * u2) / h00, -hx), hx)
        u1 = min(max(-(g1 + h12 * u2) / h00, -hy), hy)
        if h22 > 0.0:
            u2 = min(max(-(g2 + h02 * u0 + h12 * u1) / h22, -ha), ha)
    r0 = g0 + h00 * u0 + h02 * u2  # half the gradient
    r1 = g1 + h00 * u1 + h12 * u2
    r2 = g2 + h02 * u0 + h12 * u1 + h22 * u2
    quadratic = (
        const
        + 2.0 * (g0 * u0 + g1 * u1 + g2 * u2)
        + (h00 * (u0 * u0 + u1 * u1) + h22 * u2 * u2 + 2.0 * (h02 * u0 * u2 + h12 * u1 * u2))
    )
    minimum = quadratic - 2.0 * (r0 * u0 + r1 * u1 + r2 * u2) - 2.0 * (abs(r0) * hx + abs(r1) * hy + abs(r2) * ha)
    return minimum, u0, u1, u2


@njit(cache=True, nogil=True, inline="always")
def _read_list(candidates, lo, hi, map_x, map_y, wx, wy, ex, ey, reach):  # pragma: no cover - compiled
    """The least squared distance from w, from the box w +- (ex, ey) and from its four corners (low x low y, high x
    low y, low x high y, high x high y) to the list entries lo..hi, folded into `reach` (the same six)."""
    best, best_box, low_low, high_low, low_high, high_high = reach
    for s in range(lo, hi):
        p = candidates[s]
        dx = wx - map_x[p]
        dy = wy - map_y[p]
        best = min(best, dx * dx + dy * dy)
        gx = max(abs(dx) - ex, 0.0)
        gy = max(abs(dy) - ey, 0.0)
        best_box = min(best_box, gx * gx + gy * gy)
        low_low = min(low_low, (dx - ex) ** 2 + (dy - ey) ** 2)
        high_low = min(high_low, (dx + ex) ** 2 + (dy - ey) ** 2)
        low_high = min(low_high, (dx - ex) ** 2 + (dy + ey) ** 2)
        high_high = min(high_high, (dx + ex) ** 2 + (dy + ey) ** 2)
    return best, best_box, low_low, high_low, low_high, high_high


@njit(cache=True, nogil=True)
def coupled_bounds(
    nodes,
    threshold,
    scan_x,
    scan_y,
    scan_r,
    ox,
    oy,
    cell,
    nx,
    ny,
    offsets,
    candidates,
    block_offsets,
    block_candidates,
    map_x,
    map_y,
):  # pragma: no cover - compiled
    """Per small node (cx, cy, alpha, hx, hy, half_angle): the coupled lower bound of the squared-distance E over it
    (the larger of it and the per-point one: each point's own box distance, summed), E at the centre, and whether
    every point's cell had a list (else that E is not exact: the caller reads `node_bounds`'s there).

    A node whose per-point partial sum reaches `threshold` stops there, as in `node_bounds`: it is pruned, its bound
    is that sum (still a lower bound) and its centre's E is +inf."""
    n_nodes = nodes.shape[0]
    lower = np.zeros(n_nodes)
    upper = np.zeros(n_nodes)
    complete = np.ones(n_nodes, dtype=np.bool_)
    inv = 1.0 / cell
    n_points = scan_x.shape[0]
    max_block = block_offsets.shape[0] + 1  # a box of up to this many cells a side reads one list
    plane = np.empty((n_points, 6))  # per point: a, b / 2 (x, y), q (x, y), its slack; box distance in `boxed`
    boxed = np.empty(n_points)
    for n in range(n_nodes):
        cx, cy, ca, hx, hy, ha = nodes[n, 0], nodes[n, 1], nodes[n, 2], nodes[n, 3], nodes[n, 4], nodes[n, 5]
        cos_a = math.cos(ca)
        sin_a = math.sin(ca)
        sin_half = math.sin(min(ha, 0.5 * math.pi))
        one_minus_cos = 1.0 - math.cos(min(ha, math.pi))
        diagonal = math.hypot(hx, hy)
        apart = 0.0  # the points bounded on their own
        per_point = 0.0  # every point bounded on its own: the box's distance to the lists (the per-point bound)
        centre = 0.0  # E at the centre, exact where every point's cell has a list (`complete`)
        planes = 0
        stopped = False
        for k in range(n_points):
            if per_point >= threshold:
                stopped = True
                break
            qx = cos_a * scan_x[k] - sin_a * scan_y[k]
            qy = sin_a * scan_x[k] + cos_a * scan_y[k]
            wx = qx + cx
            wy = qy + cy
            ex = hx + one_minus_cos * abs(qx) + sin_half * abs(qy)
            ey = hy + one_minus_cos * abs(qy) + sin_half * abs(qx)
            # the cells the reach box overlaps: their lists hold the nearest map point of every position in it
            i0 = int(math.floor((wx - ex - ox) * inv))
            i1 = int(math.floor((wx + ex - ox) * inv))
            j0 = int(math.floor((wy - ey - oy) * inv))
            j1 = int(math.floor((wy + ey - oy) * inv))
            # one list when the box lies in a cell or a block (`block_lists`), else each cell's (at most MAX_CELLS)
            # (a block can lack a list where the box's own cells have theirs: it reaches further, or beyond the area)
            span = max(i1 - i0, j1 - j0) + 1
            first = j0 * nx + i0
            inside = i0 >= 0 and j0 >= 0 and i1 < nx and j1 < ny
            single = inside and span == 1  # its cell's list
            row = span - 2
            block = inside and 1 < span <= max_block and block_offsets[row, first + 1] > block_offsets[row, first]
            listed = single or block or (inside and (i1 - i0 + 1) * (j1 - j0 + 1) <= MAX_CELLS)
            if listed and not block:
                for jj in range(j0, j1 + 1):
                    for ii in range(i0, i1 + 1):
                        if offsets[jj * nx + ii + 1] <= offsets[jj * nx + ii]:
                            listed = False
            if not listed:  # some position has no list to read: the distance at w less the reach, if w has one
                i = int(math.floor((wx - ox) * inv))
                j = int(math.floor((wy - oy) * inv))
                if 0 <= i < nx and 0 <= j < ny:
                    at = j * nx + i
                    best = np.inf
                    for s in range(offsets[at], offsets[at + 1]):
                        best = min(best, (wx - map_x[candidates[s]]) ** 2 + (wy - map_y[candidates[s]]) ** 2)
                    if best < np.inf:
                        b = max(math.sqrt(best) - math.sqrt(ex * ex + ey * ey), 0.0)
                        apart += b * b
                        per_point += b * b
                        centre += best
                    else:
                        complete[n] = False
                else:
                    complete[n] = False
                continue
            # one pass over the lists: the squared distance at w, at the reach box's corners, and from the box
            reach = (np.inf, np.inf, np.inf, np.inf, np.inf, np.inf)
            if single:
                reach = _read_list(candidates, offsets[first], offsets[first + 1], map_x, map_y, wx, wy, ex, ey, reach)
            elif block:
                lo, hi = block_offsets[row, first], block_offsets[row, first + 1]
                reach = _read_list(block_candidates, lo, hi, map_x, map_y, wx, wy, ex, ey, reach)
            else:
                for jj in range(j0, j1 + 1):
                    for ii in range(i0, i1 + 1):
                        at = jj * nx + ii
                        lo, hi = offsets[at], offsets[at + 1]
                        reach = _read_list(candidates, lo, hi, map_x, map_y, wx, wy, ex, ey, reach)
            best, best_box, low_low, high_low, low_high, high_high = reach
            per_point += best_box
            centre += best
            # d^2(w + z) >= |z|^2 + a + b . z: the plane through the lower diagonal's corners (module docstring)
            a = 0.5 * min(low_low + high_high, high_low + low_high) - (ex * ex + ey * ey)
            rise = 0.5 * (high_high - low_low)  # b . (ex, ey)
            tilt = 0.5 * (high_low - low_high)  # b . (ex, -ey)
            bx = 0.5 * (rise + tilt) / ex if ex > 0.0 else 0.0
            by = 0.5 * (rise - tilt) / ey if ey > 0.0 else 0.0
            error = 0.5 * scan_r[k] * ha * ha  # the linearised rotation's error on this point's position
            plane[planes, 0] = a
            plane[planes, 1] = 0.5 * bx
            plane[planes, 2] = 0.5 * by
            plane[planes, 3] = qx
            plane[planes, 4] = qy
            plane[planes, 5] = 2.0 * error * (0.5 * math.sqrt(bx * bx + by * by) + diagonal + scan_r[k] * ha)
            boxed[planes] = best_box
            planes += 1
        if stopped:
            lower[n] = per_point * (1.0 - 1e-9)
            upper[n] = np.inf
            continue
        upper[n] = centre
        # the quadratic of the points whose plane is above their box distance at the centre, then at the last
        # quadratic's minimum: const + 2 g . u + u' H u, H = [[h00, 0, h02], [0, h00, h12], [h02, h12, h22]]
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        lb = per_point
        for _ in range(SELECTIONS):
            const = 0.0
            g0 = 0.0
            g1 = 0.0
            g2 = 0.0
            h00 = 0.0
            h02 = 0.0
            h12 = 0.0
            h22 = 0.0
            slack = 0.0
            rest = apart
            for m in range(planes):
                a, ax, ay, qx, qy = plane[m, 0], plane[m, 1], plane[m, 2], plane[m, 3], plane[m, 4]
                zx = u0 - u2 * qy  # B u = (u0 - u2 qy, u1 + u2 qx): J R s = (-qy, qx)
                zy = u1 + u2 * qx
                if a + 2.0 * (ax * zx + ay * zy) + zx * zx + zy * zy <= boxed[m]:
                    rest += boxed[m]
                    continue
                const += a
                g0 += ax
                g1 += ay
                g2 += -ax * qy + ay * qx
                h00 += 1.0
                h02 += -qy
                h12 += qx
                h22 += qx * qx + qy * qy
                slack += plane[m, 5]
            if h00 == 0.0:
                break
            minimum, u0, u1, u2 = _box_minimum(const, g0, g1, g2, h00, h02, h12, h22, hx, hy, ha)
            lb = max(lb, max(minimum - slack, 0.0) + rest)
        lower[n] = lb * (1.0 - 1e-9)  # rounding of the sums: a bound, never above
    return lower, upper, complete
