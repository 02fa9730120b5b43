"""The rule that picks the artificial scene's query poses: uniform draws kept where a robot can stand.

Poses (x, y uniform in the scene's bounds less EDGE_MARGIN_M, beyond which there is nothing to see; alpha
uniform; rounded to 1 mm and 1e-4 rad) are drawn in batches of DRAW_BATCH from the suite's seeded generator
(maps.suites); a pose is kept when it is on a street (carriageway or sidewalk), outside every building and
obstacle, at least ROBOT_CLEARANCE_M from every outline (a robot stands there) and has no route pose within
ROUTE_GAP_M (the query scan is no part of the map). The first N kept, in draw order, are the suite:
`{name: artificial, query: [x, y, alpha]}`, ids `q00`, `q01`, ...
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slambench.errors import InputError

DRAW_BATCH = 256
ROBOT_CLEARANCE_M = 0.6
ROUTE_GAP_M = 0.5
EDGE_MARGIN_M = 5.0
MAX_DRAWS = 2000  # batches before a suite that cannot be filled is refused


def free_space_poses(options: dict[str, Any], count: int, rng: np.random.Generator) -> np.ndarray:
    """The first `count` poses of the rule (module docstring) drawn from `rng`, (count, 3)."""
    from slambench.maps import scene as scenes

    scene = scenes.generate_scene(options["seed"], options["spacing"])
    x_min, x_max, y_min, y_max = scenes.BOUNDS
    kept: list[np.ndarray] = []
    for _ in range(MAX_DRAWS):
        draws = np.column_stack(
            [
                np.round(rng.uniform(x_min + EDGE_MARGIN_M, x_max - EDGE_MARGIN_M, DRAW_BATCH), 3),
                np.round(rng.uniform(y_min + EDGE_MARGIN_M, y_max - EDGE_MARGIN_M, DRAW_BATCH), 3),
                np.round(rng.uniform(-np.pi, np.pi, DRAW_BATCH), 4),
            ]
        )
        kept += list(draws[robot_can_stand(scene, draws[:, :2])])
        if len(kept) >= count:
            return np.array(kept[:count])
    raise InputError(f"cannot find {count} free-space query poses in the scene", key="maps.artificial.queries")


def robot_can_stand(scene: Any, points: np.ndarray) -> np.ndarray:
    """Which points (n, 2) are on a street, outside every outline, clear of it and off the route."""
    from slambench.maps.scene import SIDEWALK

    on_street = np.zeros(len(points), dtype=bool)
    for street in scene.streets:
        on_street |= street.distance(points) <= street.width / 2 + SIDEWALK
    from scipy.spatial import cKDTree  # imported on use: scipy is slow to import (`slambench status`)

    route_gap = cKDTree(scene.route[:, :2]).query(points)[0]
    clearance = segment_distances(points, scene.segments).min(axis=1)
    inside = np.zeros(len(points), dtype=bool)
    for polygon in scene.polygons:
        inside |= points_in_polygon(points, polygon)
    return on_street & ~inside & (clearance >= ROBOT_CLEARANCE_M) & (route_gap > ROUTE_GAP_M)


def segment_distances(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance (n, s) of each point to each segment (s, 4)."""
    start, edge = segments[:, :2], segments[:, 2:] - segments[:, :2]
    relative = points[:, None, :] - start[None, :, :]
    length_squared = np.maximum(np.einsum("sj,sj->s", edge, edge), 1e-24)
    t = np.clip(np.einsum("nsj,sj->ns", relative, edge) / length_squared, 0.0, 1.0)
    return np.hypot(*np.moveaxis(relative - t[..., None] * edge, -1, 0))


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """The even-odd rule of maps.scene.point_in_polygon, for many points at once."""
    x, y = points[:, 0:1], points[:, 1:2]
    x0, y0 = polygon[None, :, 0], polygon[None, :, 1]
    x1, y1 = np.roll(polygon[:, 0], -1)[None, :], np.roll(polygon[:, 1], -1)[None, :]
    straddles = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing_x = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(straddles & (crossing_x > x), axis=1) % 2 == 1
