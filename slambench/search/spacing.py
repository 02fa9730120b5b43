"""A point map's resolution: the median distance from each point to its nearest other point.

Methods that grid or downsample a map (Open3D's voxels, Karto's reference rays, mcl's free cells) size their
cells by it, so it is computed the same way for all of them.
"""

from __future__ import annotations

import numpy as np

FALLBACK_SPACING_M = 0.05  # for a map whose points all coincide (no spacing to measure)


def median_spacing(points: np.ndarray) -> float:
    """The median nearest-neighbour distance of `points` (m, 2), or FALLBACK_SPACING_M when it is zero."""
    from scipy.spatial import cKDTree  # only the methods that need it pay for scipy's import

    points = np.asarray(points, dtype=float)
    distances, _ = cKDTree(points).query(points, k=2)
    spacing = float(np.median(distances[:, 1]))
    return spacing if spacing > 0.0 else FALLBACK_SPACING_M
