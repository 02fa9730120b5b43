"""Branch and bound's local refinement: iteratively reweighted ICP on the exact E, compiled, inside the box.

bnb refines a centre that improves on its incumbent, and the best poses of the final lattice in the ball, so that
pruning starts early and the returned E is the basin's minimum. Each iteration pairs the scan points at the
current pose with their exact nearest map points (the bound grids' candidate lists, else the buckets), which gives
E there (one evaluation), then moves the pose to the weighted closed-form alignment of the pairs (weights
rho'(d) / (2 d), `slambench.search.rho.weight_at`: 1 under the squared kernel), clipped to the box. Every kernel's
rho is a concave function of d^2, so rho(d^2) <= rho(d0^2) + weight (d^2 - d0^2): each unclipped step minimises a
majorant of E that touches it at the current pose, and E does not increase. The refinement stops at the first
iteration that does not lower E by more than `tolerance` times E (a clipped step, or convergence) or after `limit`
evaluations, and returns the best pose seen.

Compiled, one call per refinement: a Nelder-Mead on E through Python cost about 90 microseconds per evaluation,
ten times the evaluation itself (bench/bnb.py prints the refinement's share of bnb's time).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from slambench.search.nearest import nearest_point
from slambench.search.rho import rho_at, weight_at


@njit(cache=True, nogil=True)
def least_energies(
    poses,
    count,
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
    kernel_code,
    kernel_constants,
):  # pragma: no cover - compiled
    """The `count` poses of (n, 3) with the least exact E, least first (ties: the earlier pose), and their E: what
    sorting every pose's E gives, where a pose stops summing once it cannot enter the `count` best (the final
    lattice's poses, mostly)."""
    count = min(count, poses.shape[0])
    best = np.full(count, np.inf)
    chosen = np.full(count, -1, dtype=np.int64)
    for n in range(poses.shape[0]):
        value = pose_energy(
            poses[n], best[count - 1], scan_x, scan_y, ox, oy, cell, shape_x, shape_y, offsets, candidates, map_x,
            map_y, bx0, by0, bucket, nbx, nby, order, start, kernel_code, kernel_constants,
        )  # fmt: skip
        if value < best[count - 1]:
            at = count - 1
            while at > 0 and best[at - 1] > value:  # after the earlier poses of the same E
                best[at] = best[at - 1]
                chosen[at] = chosen[at - 1]
                at -= 1
            best[at] = value
            chosen[at] = n
    return chosen, best


@njit(cache=True, nogil=True, inline="always")
def pose_energy(
    pose,
    stop,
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
    kernel_code,
    kernel_constants,
):  # pragma: no cover - compiled
    """The exact E at one pose (3,): the scan points' rho of the distance to their nearest map point, summed; +inf
    once the partial sum reaches `stop` (+inf: never)."""
    inv = 1.0 / cell
    cos_a = math.cos(pose[2])
    sin_a = math.sin(pose[2])
    value = 0.0
    for k in range(scan_x.shape[0]):
        wx = cos_a * scan_x[k] - sin_a * scan_y[k] + pose[0]
        wy = sin_a * scan_x[k] + cos_a * scan_y[k] + pose[1]
        squared, _ = nearest_point(
            wx, wy, ox, oy, inv, shape_x, shape_y, offsets, candidates, map_x, map_y, bx0, by0, bucket, nbx, nby,
            order, start,
        )  # fmt: skip
        value += rho_at(math.sqrt(squared), kernel_code, kernel_constants)
        if value >= stop:
            return np.inf
    return value


@njit(cache=True, nogil=True)
def icp_refine(
    pose,
    lower,
    upper,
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
    kernel_code,
    kernel_constants,
    limit,
    tolerance,
):  # pragma: no cover - compiled
    """(best pose, its E, evaluations spent) of IRLS ICP from `pose` (3,) within [lower, upper]."""
    inv = 1.0 / cell
    n_points = scan_x.shape[0]
    world_x = np.empty(n_points)
    world_y = np.empty(n_points)
    matched_x = np.empty(n_points)
    matched_y = np.empty(n_points)
    weights = np.empty(n_points)
    current = pose.copy()
    best_pose = pose.copy()
    best_value = np.inf
    evaluations = 0
    while evaluations < limit:
        cos_a = math.cos(current[2])
        sin_a = math.sin(current[2])
        value = 0.0
        for k in range(n_points):
            wx = cos_a * scan_x[k] - sin_a * scan_y[k] + current[0]
            wy = sin_a * scan_x[k] + cos_a * scan_y[k] + current[1]
            squared, index = nearest_point(
                wx, wy, ox, oy, inv, shape_x, shape_y, offsets, candidates, map_x, map_y, bx0, by0, bucket, nbx, nby,
                order, start,
            )  # fmt: skip
            distance = math.sqrt(squared)
            value += rho_at(distance, kernel_code, kernel_constants)
            world_x[k] = wx
            world_y[k] = wy
            matched_x[k] = map_x[index]
            matched_y[k] = map_y[index]
            weights[k] = weight_at(distance, kernel_code, kernel_constants)
        evaluations += 1
        if not value < best_value:
            break  # a step that did not lower E (clipped, or converged): the best pose is the answer
        moved = abs(current[0] - best_pose[0]) + abs(current[1] - best_pose[1]) + abs(current[2] - best_pose[2])
        best_value = value
        best_pose[:] = current
        if evaluations > 1 and moved <= tolerance:
            break  # converged
        # the weighted rigid alignment of the pairs: means, then the rotation from the cross terms
        total = 0.0
        sx = 0.0
        sy = 0.0
        mx = 0.0
        my = 0.0
        for k in range(n_points):
            total += weights[k]
            sx += weights[k] * world_x[k]
            sy += weights[k] * world_y[k]
            mx += weights[k] * matched_x[k]
            my += weights[k] * matched_y[k]
        if not total > 0.0:
            break  # no pair carries weight (truncated kernel): nothing pulls the pose
        sx /= total
        sy /= total
        mx /= total
        my /= total
        cross = 0.0
        dot = 0.0
        for k in range(n_points):
            dx = world_x[k] - sx
            dy = world_y[k] - sy
            ex = matched_x[k] - mx
            ey = matched_y[k] - my
            cross += weights[k] * (dx * ey - dy * ex)
            dot += weights[k] * (dx * ex + dy * ey)
        theta = math.atan2(cross, dot)
        cos_t = math.cos(theta)
        sin_t = math.sin(theta)
        # the pose composed with the increment: R(theta) (position - s_mean) + m_mean, alpha + theta
        px = cos_t * (current[0] - sx) - sin_t * (current[1] - sy) + mx
        py = sin_t * (current[0] - sx) + cos_t * (current[1] - sy) + my
        current[0] = min(max(px, lower[0]), upper[0])
        current[1] = min(max(py, lower[1]), upper[1])
        current[2] = min(max(current[2] + theta, lower[2]), upper[2])
    return best_pose, best_value, evaluations
