"""How well a scan pins its pose down on a map: the weakest direction of its point-to-line constraints.

At the ground truth each scan point p_i (world frame) lies near a wall; the wall's normal n_i is the
direction of least spread of the map points within NEIGHBOURHOOD_M of p_i (principal components of up
to NEIGHBOURS of them), weighted by how line-like they are, w_i = 1 - (least / largest variance):
1 on a thin wall, 0 in an isotropic blob (clutter, a pole); a point with fewer than 3 map points there
constrains nothing. Real maps merged from many passes have walls a few cells thick, so a hard
line / not-a-line cut would drop most of them. Moving the pose by (dx, dy, dalpha) moves the point by
(dx, dy) + dalpha J (p_i - t) (J the quarter turn, t the position), so its point-to-line residual changes by
g_i = (n_i, n_i . J (p_i - t)). The information matrix is H = (1 / k) sum_i w_i g_i g_i^T over all k scan
points, with rotation measured as arc length at the scan's mean range rho (the third column of g_i is
divided by rho), so that a metre and a radian at rho metres weigh the same.

`degeneracy` is the smallest eigenvalue of H: between 0 and 1 (1 / k per unit-normal constraint),
about 0 when some direction is unconstrained (a long straight corridor: the scan slides along it)
and large when walls face every way (a room corner, a crossing). It is normalised per scan point, so
instances with scans of different sizes compare.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from slambench.geometry import transform_points

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

NEIGHBOURHOOD_M = 0.3
NEIGHBOURS = 64


def information_matrix(
    map_points: np.ndarray, scan_points: np.ndarray, truth: np.ndarray, tree: cKDTree | None = None
) -> np.ndarray:
    """H (3, 3) of the module docstring, coordinates (x, y, rho alpha)."""
    truth = np.asarray(truth, dtype=float)
    world = transform_points(truth, np.asarray(scan_points, dtype=float))[0]
    # imported on use: scipy is slow to import, and `slambench status` imports every algorithm module
    from scipy.spatial import cKDTree

    tree = cKDTree(map_points) if tree is None else tree
    count = min(NEIGHBOURS, len(map_points))
    distances, indices = tree.query(world, k=count, distance_upper_bound=NEIGHBOURHOOD_M)
    distances, indices = distances.reshape(len(world), count), indices.reshape(len(world), count)
    found = np.isfinite(distances)
    neighbours = np.asarray(map_points, dtype=float)[np.where(found, indices, 0)]  # (k, n, 2)
    weight = found[..., None].astype(float)
    counts = found.sum(axis=1)
    mean = (neighbours * weight).sum(axis=1) / np.maximum(counts, 1)[:, None]
    centred = (neighbours - mean[:, None, :]) * weight
    covariance = np.einsum("kni,knj->kij", centred, centred) / np.maximum(counts, 1)[:, None, None]
    spreads, axes = np.linalg.eigh(covariance)  # ascending: axes[..., 0] is the normal
    line_like = np.where(counts >= 3, 1.0 - spreads[:, 0] / np.maximum(spreads[:, 1], 1e-12), 0.0)
    normals = axes[:, :, 0] * np.sqrt(np.clip(line_like, 0.0, 1.0))[:, None]  # g_i g_i^T carries w_i
    lever = world - truth[:2]
    rho = max(float(np.mean(np.hypot(*np.asarray(scan_points, dtype=float).T))), 1e-9)
    turn = (normals[:, 0] * -lever[:, 1] + normals[:, 1] * lever[:, 0]) / rho
    gradients = np.column_stack([normals, turn])
    return gradients.T @ gradients / len(world)


def degeneracy(
    map_points: np.ndarray, scan_points: np.ndarray, truth: np.ndarray, tree: cKDTree | None = None
) -> float:
    """The smallest eigenvalue of the information matrix: about 0 for a corridor, large for a corner."""
    return float(np.linalg.eigvalsh(information_matrix(map_points, scan_points, truth, tree))[0])
