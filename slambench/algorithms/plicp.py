"""Point-to-line ICP (Censi 2008, "An ICP variant using a point-to-line metric"), from a uniformly random pose.

Each iteration pairs every transformed scan point with the line through its two nearest map points (Censi's
j1, j2; one KD-tree pass, counted as one evaluation as icp's nearest-neighbour pass is), then moves the pose by
the rigid motion minimising the squared point-to-line distances in Censi's exact closed form
(`point_to_line_motion`), not the linearised least squares: one iteration lands exactly on a pose that puts
every scan point on its line. Everything else is icp's `variant: standard` (slambench.algorithms.icp): the
random start, the two evaluations per iteration, the composed pose update and the stopping rule.

By default every pair counts (the paper's ICP trims nothing either). `outliers: censi` applies Censi's outlier
rules with his csm's defaults (sm_options.c, icp_outliers.c): a pair only within `max_correspondence_dist`
(2 m) of its nearest map point; of several scan points paired with one map point only those within 3 times the
nearest one's distance (`outliers_remove_doubles`); then trimming: the distances to the pairs' segments above
the 95th order statistic (`outliers_maxPerc` 0.95) or above 2 times the 70th (`outliers_adaptive_order` 0.7,
`outliers_adaptive_mult` 2) are dropped; fewer than 20 % of the scan's points left ends the descent, as csm
stops its loop. Either way a point's line runs through its two nearest map points (a point map has no rays for
csm's adjacent-ray j2), not csm's consecutive rays.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Literal

import numpy as np
from numpy.polynomial import polynomial
from pydantic import Field

from slambench.algorithms.base import AlgorithmParams, register
from slambench.algorithms.icp import Descent, IterativeClosestPoint, updated_pose

DEGENERATE_M = 1e-12  # two nearest map points closer than this give no line: point-to-point for that pair
# Censi's csm defaults (sm_options.c; kill_outliers_double's fixed threshold; icp_loop's 20 % floor)
CENSI_MAX_CORRESPONDENCE_M = 2.0
CENSI_MAX_PERC = 0.95
CENSI_ADAPTIVE_ORDER = 0.7
CENSI_ADAPTIVE_MULT = 2.0
CENSI_DOUBLE_THRESHOLD = 3.0
CENSI_LEAST_VALID = 0.2


def segment_distances(world: np.ndarray, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The distance of each world point to the segment (first_i, second_i) (csm's dist_to_segment_d)."""
    direction = second - first
    squared = np.einsum("ij,ij->i", direction, direction)
    along = np.einsum("ij,ij->i", world - first, direction) / np.maximum(squared, DEGENERATE_M**2)
    closest = first + np.clip(along, 0.0, 1.0)[:, None] * direction
    return np.hypot(*(world - closest).T)


def censi_kept(
    world: np.ndarray, first: np.ndarray, second: np.ndarray, distance: np.ndarray, j1: np.ndarray
) -> np.ndarray:
    """Which pairs Censi's rules keep (a boolean mask), given each point's distance to its nearest map point j1.

    csm's order: the correspondence distance, then double correspondences, then the adaptive trimming of the
    distances to the segments.
    """
    kept = distance <= CENSI_MAX_CORRESPONDENCE_M
    nearest = np.full(int(j1.max()) + 1 if j1.size else 0, np.inf)
    np.minimum.at(nearest, j1[kept], np.square(distance[kept]))
    kept &= np.square(distance) <= CENSI_DOUBLE_THRESHOLD**2 * nearest[j1]
    dist = segment_distances(world, first, second)
    valid = np.sort(dist[kept])
    if valid.size:
        order = min(max(math.floor(valid.size * CENSI_MAX_PERC), 0), valid.size - 1)
        order2 = min(max(math.floor(valid.size * CENSI_ADAPTIVE_ORDER), 0), valid.size - 1)
        kept &= dist <= min(valid[order], CENSI_ADAPTIVE_MULT * valid[order2])
    return kept


def line_normals(world: np.ndarray, first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """Unit normals of the lines through each pair of map points (first_i, second_i).

    Where the two points coincide there is no line: the normal then points from first_i to w_i, which makes
    the pair's residual its point-to-point distance along that direction.
    """
    direction = second - first
    length = np.hypot(direction[:, 0], direction[:, 1])
    normals = np.column_stack([-direction[:, 1], direction[:, 0]])
    degenerate = length < DEGENERATE_M
    fallback = world - first
    fallback_length = np.hypot(fallback[:, 0], fallback[:, 1])
    normals[degenerate] = fallback[degenerate]
    length = np.where(degenerate, fallback_length, length)
    return normals / np.maximum(length, DEGENERATE_M)[:, None]


def point_to_line_motion(world: np.ndarray, points: np.ndarray, normals: np.ndarray) -> tuple[float, np.ndarray]:
    """The rotation theta and translation t minimising sum_i (normals_i . (R(theta) world_i + t - points_i))^2.

    Exact (Censi 2008): the cost is x^T M x + g^T x + c in x = (t_x, t_y, cos, sin) under the constraint
    cos^2 + sin^2 = 1; t is eliminated in closed form, which leaves a quadratic on the unit circle whose
    stationary points are the real roots of a quartic (here in tan(theta / 2), plus theta = pi; Censi writes
    the same quartic in the Lagrange multiplier). The root of least cost is the global minimiser.
    """
    wx, wy, nx, ny = world[:, 0], world[:, 1], normals[:, 0], normals[:, 1]
    # n . (R w + t) = a . x with a = (nx, ny, nx wx + ny wy, ny wx - nx wy); the target is b = n . m
    a = np.column_stack([nx, ny, nx * wx + ny * wy, ny * wx - nx * wy])
    b = np.einsum("ij,ij->i", normals, points)
    quadratic = a.T @ a  # M
    linear = -2.0 * (a.T @ b)  # g
    block_t, block_tr, block_r = quadratic[:2, :2], quadratic[:2, 2:], quadratic[2:, 2:]
    inverse_t = np.linalg.pinv(block_t)  # singular only when every normal is parallel (a corridor)
    # t(r) = -A^-1 (B r + g_t / 2); the cost in r = (cos, sin): r^T S r + h^T r + const
    s = block_r - block_tr.T @ inverse_t @ block_tr
    h = linear[2:] - block_tr.T @ inverse_t @ linear[:2]
    theta = _circle_minimum(s, h)
    r = np.array([math.cos(theta), math.sin(theta)])
    translation = -inverse_t @ (block_tr @ r + 0.5 * linear[:2])
    return theta, translation


def _circle_minimum(s: np.ndarray, h: np.ndarray) -> float:
    """The angle minimising f = r^T s r + h . r over r = (cos theta, sin theta).

    f' = (s11 - s22) (-sin 2theta) + 2 s12 cos 2theta - h1 sin + h2 cos; with u = tan(theta / 2)
    (cos = (1 - u^2) / (1 + u^2), sin = 2u / (1 + u^2)), (1 + u^2)^2 f' is a quartic in u. Its real roots and
    theta = pi (u infinite) are every stationary point of f.
    """
    one_minus, one_plus, two_u = [1.0, 0.0, -1.0], [1.0, 0.0, 1.0], [0.0, 2.0]
    sin_cos = polynomial.polymul(two_u, one_minus)  # (1 + u^2)^2 sin cos
    cos2_minus_sin2 = polynomial.polysub(polynomial.polymul(one_minus, one_minus), polynomial.polymul(two_u, two_u))
    derivative = polynomial.polyadd(
        polynomial.polyadd(2.0 * (s[1, 1] - s[0, 0]) * sin_cos, 2.0 * s[0, 1] * cos2_minus_sin2),
        polynomial.polymul(one_plus, polynomial.polyadd(-h[0] * np.array(two_u), h[1] * np.array(one_minus))),
    )
    candidates = [math.pi]
    if np.any(derivative != 0.0):
        roots = polynomial.polyroots(polynomial.polytrim(derivative))
        candidates += [2.0 * math.atan(root.real) for root in roots if abs(root.imag) <= 1e-9 * (1 + abs(root))]
    else:  # f is constant on the circle
        return 0.0

    def cost(theta: float) -> float:
        r = np.array([math.cos(theta), math.sin(theta)])
        return float(r @ s @ r + h @ r)

    return min(candidates, key=cost)


class LineDescent(Descent):
    """icp's Descent with the point-to-line move: lines through the two nearest map points, Censi's step."""

    def __init__(self, problem: Any, pose: np.ndarray, tolerance: float, outliers: str = "none") -> None:
        super().__init__(problem, pose, "standard", tolerance)
        self.outliers = outliers

    def moved(self, pose: np.ndarray, world: np.ndarray) -> np.ndarray | None:
        distances, pair = self.problem.exact.tree.query(world, k=2, workers=1)
        first, second = self.problem.map_points[pair[:, 0]], self.problem.map_points[pair[:, 1]]
        if self.outliers == "censi":
            kept = censi_kept(world, first, second, distances[:, 0], pair[:, 0])
            if kept.sum() < CENSI_LEAST_VALID * len(world):  # csm: "Failed: after trimming, only n correspondences"
                return None
            world, first, second = world[kept], first[kept], second[kept]
        theta, translation = point_to_line_motion(world, first, line_normals(world, first, second))
        return updated_pose(pose, theta, translation, "standard")


@register("plicp")
class PointToLineICP(IterativeClosestPoint):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        added_later: ClassVar[tuple[str, ...]] = ("outliers",)
        tolerance: float = Field(5e-4, ge=0.0, description="stop when successive errors differ by less")
        outliers: Literal["none", "censi"] = Field("none", description="every pair, or Censi's csm outlier rules")

    def descent_from(self, start: np.ndarray) -> Descent:
        return LineDescent(self.problem, start, self.config.tolerance, self.config.outliers)
