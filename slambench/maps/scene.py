"""The built-in map `artificial`: a synthetic urban scene mapped by a simulated robot, as in the paper.

The scene (about 70 x 60 m) is a street grid with a diagonal avenue; each block holds one to three
buildings of varied outline (rectangles, L shapes, chamfered corners, courtyards, slanted facades)
set back behind sidewalks, with poles and trees on the sidewalks and cars parked at the curbs. All of
it is drawn from one seed. The map is made the way the robot made the paper's: a route drives every
street end to end, scanning about every metre; the scans are merged in the world frame and thinned to
5 cm. The query scan is taken at the paper's pose Q*, which is never a route pose, or at the pose given
by the `query: [x, y, alpha]` option (the instances of a suite, see `maps.suites`); the map is the same.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.maps.base import MapData, register_source
from slambench.maps.laser import Laser, polygon_segments, thin_to_grid
from slambench.maps.options import check_counts, check_numbers, with_defaults
from slambench.store.cache import cache_dir, content_hash, load_arrays, save_arrays_atomically

# Bump when the scene, the route or the map building changes: cached maps of other versions are ignored.
GENERATOR_VERSION = "scene-3"

QUERY_POSE = np.array([18.06, -0.84, 2.21])  # the paper's Q*
BOUNDS = (-17.0, 53.0, -32.0, 28.0)  # x_min, x_max, y_min, y_max: 70 x 60 m around Q*
DEFAULT_OPTIONS = {"seed": 0, "noise": 0.01, "spacing": 1.0, "cell": 0.05, "query": None}
QUERY_CLEARANCE = 2.5  # no obstacle this close to Q*, so the query pose stays in open street
ROUTE_CLEARANCE = 0.6  # no obstacle this close to a route pose
ROUTE_QUERY_GAP = 0.5  # no route pose this close to Q*: the query scan is never part of the map


@dataclass(frozen=True)
class Street:
    """A straight street: its centre line from `start` to `end` (scene edge to scene edge) and width."""

    start: np.ndarray
    end: np.ndarray
    width: float
    tree_row: bool = False  # evenly spaced trees along both sidewalks (an avenue), else scattered poles

    @property
    def direction(self) -> np.ndarray:
        delta = self.end - self.start
        return delta / np.linalg.norm(delta)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Distance of points (n, 2) from the centre line, a segment."""
        delta = self.end - self.start
        along = np.clip((np.atleast_2d(points) - self.start) @ delta / (delta @ delta), 0.0, 1.0)
        return np.hypot(*(np.atleast_2d(points) - self.start - along[:, None] * delta).T)


@dataclass(frozen=True)
class Scene:
    polygons: list[np.ndarray]  # closed outlines (v, 2), buildings and obstacles
    segments: np.ndarray  # every outline edge (s, 4)
    streets: list[Street]
    route: np.ndarray  # (n, 3) poses the map is scanned from


def generate_scene(seed: int, spacing: float = 1.0) -> Scene:
    """The scene and the mapping route drawn from `seed`; the streets through Q* are the same for every seed."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    streets = _streets(rng)
    buildings = [shape for block in _blocks(streets) for shape in _block_buildings(rng, block, streets)]
    route = _route(rng, streets, spacing)
    obstacles = [shape for shape in _street_furniture(rng, streets) if _clear_of(shape, route)]
    polygons = buildings + obstacles
    segments = np.concatenate([polygon_segments(polygon) for polygon in polygons])
    return Scene(polygons=polygons, segments=segments, streets=streets, route=route)


def build_map(scene: Scene, laser: Laser, rng: np.random.Generator, cell: float, poses: np.ndarray) -> np.ndarray:
    """The map a robot builds by scanning from `poses`: the scans merged in the world frame, thinned to `cell`."""
    return thin_to_grid(laser.world_scans(poses, scene.segments, rng), cell)


def point_in_polygon(point: np.ndarray, polygon: np.ndarray) -> bool:
    """Even-odd rule: does a horizontal ray from `point` cross the outline an odd number of times?"""
    x, y = point[0], point[1]
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddles = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing_x = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return bool(np.count_nonzero(straddles & (crossing_x > x)) % 2)


@register_source(
    "artificial",
    "synthetic urban scene, 70 x 60 m, 270 degree 0.25 degree 30 m laser, pose Q*",
    version=GENERATOR_VERSION,
)
def artificial(options: dict[str, Any], base_dir: Path) -> MapData:
    resolved = _resolve_options(options)
    arrays = scene_arrays(resolved)
    laser = Laser(noise_sigma=resolved["noise"])
    field_reach = None  # Q*: the field of its own reach, as always
    if resolved["query"] is None:
        truth, scan_points = QUERY_POSE.copy(), arrays["scan_points"]
    else:
        truth = np.array(resolved["query"], dtype=float)
        scan_points = laser.scan(truth, arrays["segments"], _rngs(resolved)[1])
        if len(scan_points) == 0:
            raise InputError("the query pose sees nothing within the laser's range", key="maps.artificial.query")
        field_reach = laser.max_range + 1.0  # beyond any noisy return: every query shares one field
    return MapData(
        name="artificial",
        map_points=arrays["map_points"],
        scan_points=scan_points,
        truth=truth,
        description=builtin_description(resolved),
        options=resolved,
        field_reach=field_reach,
    )


def scene_arrays(options: dict[str, Any]) -> dict[str, np.ndarray]:
    """The map, the route, the scene's segments and the scan at Q* for these options, built once and cached."""
    scene_options = {key: value for key, value in options.items() if key != "query"}
    key = content_hash(GENERATOR_VERSION, json.dumps(scene_options, sort_keys=True))
    path = cache_dir() / f"map-artificial-{key}.npz"
    arrays = load_arrays(path)
    if arrays is None:
        arrays = _build_arrays(scene_options)
        save_arrays_atomically(path, **arrays)
    return arrays


def builtin_description(options: dict[str, Any]) -> str:
    if options.get("query") is not None:
        x, y, alpha = options["query"]
        return f"synthetic urban scene (seed {options['seed']}), query scan at ({x:.2f}, {y:.2f}, {alpha:.2f})"
    return f"synthetic urban scene (seed {options['seed']}), query scan at Q* = (18.06, -0.84, 2.21)"


def _rngs(options: dict[str, Any]) -> tuple[np.random.Generator, np.random.Generator]:
    """The route's and the query's noise generators."""
    route_rng, query_rng = (np.random.default_rng(s) for s in np.random.SeedSequence([options["seed"], 2]).spawn(2))
    return route_rng, query_rng


def _build_arrays(options: dict[str, Any]) -> dict[str, np.ndarray]:
    scene = generate_scene(options["seed"], options["spacing"])
    laser = Laser(noise_sigma=options["noise"])
    route_rng, query_rng = _rngs(options)
    map_points = build_map(scene, laser, route_rng, options["cell"], scene.route)
    scan_points = laser.scan(QUERY_POSE, scene.segments, query_rng)
    return {"map_points": map_points, "scan_points": scan_points, "route": scene.route, "segments": scene.segments}


def _resolve_options(options: dict[str, Any]) -> dict[str, Any]:
    resolved = with_defaults("artificial", options, DEFAULT_OPTIONS)
    check_counts("artificial", resolved, ["seed"])
    check_numbers("artificial", resolved, {"noise": (0.0, 1.0), "spacing": (0.1, 10.0), "cell": (0.001, 1.0)})
    if resolved["query"] is not None:
        query = resolved["query"]
        if (
            not isinstance(query, list | tuple)
            or len(query) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v) for v in query)
        ):
            raise InputError("'query' must be three finite numbers [x, y, alpha]", key="maps.artificial.query")
        resolved["query"] = [float(v) for v in query]
    return resolved


# --- the layout -----------------------------------------------------------------------------------


def _streets(rng: np.random.Generator) -> list[Street]:
    x_min, x_max, y_min, y_max = BOUNDS
    # The two streets crossing at Q* are fixed, so Q* stands in the open crossing for every seed.
    columns = [(rng.uniform(-2.0, 2.0), rng.uniform(8.0, 10.0)), (22.0, 9.0)]
    streets = [Street(np.array([x, y_min]), np.array([x, y_max]), width) for x, width in columns]
    streets.append(Street(np.array([x_min, -1.0]), np.array([x_max, -1.0]), 12.0, tree_row=True))  # the avenue
    # Two side streets end at the avenue: one running south, one diagonal to the north edge. They are
    # carved out of the large eastern blocks, which leaves irregular lots along them.
    junction = np.array([rng.uniform(36.0, 42.0), -1.0])
    streets.append(Street(np.array([junction[0] + rng.uniform(-3.0, 3.0), y_min]), junction, rng.uniform(7.0, 8.0)))
    streets.append(Street(junction, np.array([junction[0] - rng.uniform(6.0, 12.0), y_max]), rng.uniform(7.0, 8.0)))
    return streets


def _blocks(streets: list[Street]) -> list[tuple[float, float, float, float]]:
    """The rectangles between the grid streets (the diagonal is cut out of them later)."""
    x_min, x_max, y_min, y_max = BOUNDS
    columns = sorted((s.start[0], s.width) for s in _grid_streets(streets) if s.start[0] == s.end[0])
    rows = sorted((s.start[1], s.width) for s in _grid_streets(streets) if s.start[1] == s.end[1])
    x_edges = [x_min] + [v for x, w in columns for v in (x - w / 2, x + w / 2)] + [x_max]
    y_edges = [y_min] + [v for y, w in rows for v in (y - w / 2, y + w / 2)] + [y_max]
    return [
        (x_edges[i], y_edges[j], x_edges[i + 1], y_edges[j + 1])
        for i in range(0, len(x_edges), 2)
        for j in range(0, len(y_edges), 2)
    ]


def _grid_streets(streets: list[Street]) -> list[Street]:
    """The streets that run from one scene edge to the opposite one along an axis: they bound the blocks."""
    x_min, x_max, y_min, y_max = BOUNDS
    spans = {(x_min, x_max), (y_min, y_max)}
    return [
        s
        for s in streets
        if (s.start[0] == s.end[0] and (s.start[1], s.end[1]) in spans)
        or (s.start[1] == s.end[1] and (s.start[0], s.end[0]) in spans)
    ]


def _block_buildings(
    rng: np.random.Generator, block: tuple[float, float, float, float], streets: list[Street]
) -> list[np.ndarray]:
    """Buildings along the block's long sides: lots of 7 to 13 m, some with shared walls, some with alleys.

    A block deeper than 18 m gets two rows of lots back to back (each facing its own street); each
    building keeps its own setback from the street, so the facade line steps as in a real street.
    """
    x0, y0, x1, y1 = block
    along_x = (x1 - x0) >= (y1 - y0)
    depth = (y1 - y0) if along_x else (x1 - x0)
    rows = [(0.0, 1.0)] if depth < 18.0 else [(0.0, 0.5), (0.5, 1.0)]
    grid = _grid_streets(streets)
    cutting = [s for s in streets if all(s is not g for g in grid)]
    shapes = []
    for row_low, row_high in rows:
        for lot in _lots(rng, block, along_x, row_low, row_high):
            rectangle = _shape("rectangle", lot, rng)
            parts = [rectangle]
            for street in cutting:
                parts = [piece for part in parts for piece in _cut_by_street(part, street)]
            if len(parts) == 1 and parts[0] is rectangle:
                shapes.append(_shape(rng.choice(SHAPES), lot, rng))
            else:
                shapes += parts  # a lot cut by a street keeps its convex parts, without a fancy outline
    return [shape for shape in shapes if _area(shape) > 6.0]


def _lots(
    rng: np.random.Generator, block: tuple[float, float, float, float], along_x: bool, row_low: float, row_high: float
) -> list[tuple[float, float, float, float]]:
    """Lot rectangles of one row of the block, less the sidewalk, alleys and each building's own setback."""
    x0, y0, x1, y1 = block
    length, depth = ((x1 - x0), (y1 - y0)) if along_x else ((y1 - y0), (x1 - x0))
    count = max(1, int(round(length / rng.uniform(6.0, 11.0))))
    edges = np.concatenate([[0.0], np.sort(rng.uniform(0.0, length, size=count - 1)), [length]])
    edges[1:-1] = np.clip(edges[1:-1], 0.0, length)  # sorted uniform cuts; tiny lots are dropped by area
    lots = []
    for low, high in zip(edges[:-1], edges[1:], strict=True):
        shared_wall = rng.random() < 0.45
        gap = 0.0 if shared_wall else rng.uniform(0.6, 1.5)  # half an alley on each side
        a = low + (SIDEWALK if low == 0.0 else gap)
        b = high - (SIDEWALK if high == length else gap)
        front, back = rng.uniform(0.0, 1.5, size=2)
        near = row_low * depth + (SIDEWALK + front if row_low == 0.0 else 0.5)
        far = row_high * depth - (SIDEWALK + back if row_high == 1.0 else 0.5)
        if b - a < 3.0 or far - near < 3.0:
            continue
        lots.append((x0 + a, y0 + near, x0 + b, y0 + far) if along_x else (x0 + near, y0 + a, x0 + far, y0 + b))
    return lots


SIDEWALK = 1.5
SHAPES = ("rectangle", "l_shape", "chamfer", "courtyard", "slanted", "l_shape", "courtyard")


def _shape(kind: str, lot: tuple[float, float, float, float], rng: np.random.Generator) -> np.ndarray:
    """A building outline inside `lot`, drawn in the unit square and then flipped and stretched onto it."""
    if kind == "rectangle":
        unit = [(0, 0), (1, 0), (1, 1), (0, 1)]
    elif kind == "l_shape":
        nx, ny = rng.uniform(0.25, 0.45, size=2)
        unit = [(0, 0), (1, 0), (1, 1 - ny), (1 - nx, 1 - ny), (1 - nx, 1), (0, 1)]
    elif kind == "chamfer":
        cx, cy = rng.uniform(0.15, 0.35, size=2)
        unit = [(0, 0), (1, 0), (1, 1 - cy), (1 - cx, 1), (0, 1)]
    elif kind == "courtyard":
        u0 = rng.uniform(0.25, 0.45)
        u1 = u0 + rng.uniform(0.15, 0.3)
        depth = rng.uniform(0.2, 0.4)
        unit = [(0, 0), (1, 0), (1, 1), (u1, 1), (u1, 1 - depth), (u0, 1 - depth), (u0, 1), (0, 1)]
    else:  # slanted: one facade at an angle
        unit = [(0, 0), (1, 0), (1 - rng.uniform(0.1, 0.3), 1), (0, 1)]
    unit = np.array(unit, dtype=float)
    if kind != "rectangle":
        if rng.random() < 0.5:
            unit = unit[:, ::-1]
        unit = np.where(rng.random(2) < 0.5, 1.0 - unit, unit)
    x0, y0, x1, y1 = lot
    return np.column_stack([x0 + unit[:, 0] * (x1 - x0), y0 + unit[:, 1] * (y1 - y0)])


def _crosses_street(polygon: np.ndarray, street: Street) -> bool:
    """Does the convex outline reach into the street or its sidewalks?"""
    direction = street.direction
    normal = np.array([-direction[1], direction[0]])
    offsets = (polygon - street.start) @ normal
    along = (polygon - street.start) @ direction
    half = street.width / 2 + SIDEWALK
    length = float(np.linalg.norm(street.end - street.start))
    return bool(offsets.min() < half and offsets.max() > -half and along.max() > 0.0 and along.min() < length)


def _cut_by_street(polygon: np.ndarray, street: Street) -> list[np.ndarray]:
    """The parts of a convex outline outside the street and its sidewalks, on either side."""
    if not _crosses_street(polygon, street):
        return [polygon]
    normal = np.array([-street.direction[1], street.direction[0]])
    half = street.width / 2 + SIDEWALK
    parts = []
    for side in (1.0, -1.0):
        part = _clip_half_plane(polygon, side * normal, side * (street.start @ normal) + half)
        if len(part) >= 3:
            parts.append(part)
    return parts


def _clip_half_plane(polygon: np.ndarray, normal: np.ndarray, offset: float) -> np.ndarray:
    """Sutherland-Hodgman: the part of a convex polygon where point @ normal >= offset."""
    kept = []
    values = polygon @ normal - offset
    for i in range(len(polygon)):
        j = (i + 1) % len(polygon)
        if values[i] >= 0:
            kept.append(polygon[i])
        if (values[i] >= 0) != (values[j] >= 0):
            t = values[i] / (values[i] - values[j])
            kept.append(polygon[i] + t * (polygon[j] - polygon[i]))
    return np.array(kept).reshape(-1, 2)


def _area(polygon: np.ndarray) -> float:
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * abs(float(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


def _street_furniture(rng: np.random.Generator, streets: list[Street]) -> list[np.ndarray]:
    """Cars parked at both curbs and poles or trees on both sidewalks, never in a crossing or near Q*."""
    shapes = []
    for street in streets:
        direction = street.direction
        normal = np.array([-direction[1], direction[0]])
        length = float(np.linalg.norm(street.end - street.start))
        for side in (1.0, -1.0):
            curb = side * street.width / 2
            position = rng.uniform(3.0, 8.0)  # a car centre 3 m in keeps the whole car inside the scene
            while position < length - 3.0:
                car_length, car_width = rng.uniform(4.0, 4.8), rng.uniform(1.7, 1.9)
                centre = street.start + direction * position + normal * (curb - side * (0.25 + car_width / 2))
                if rng.random() < 0.7 and not _in_crossing(centre, street, streets, margin=car_length / 2 + 1.0):
                    shapes.append(_box(centre, direction, car_length, car_width, corner=0.3))
                position += car_length + rng.uniform(0.8, 5.0)
            tree_spacing = rng.uniform(5.0, 7.0)
            position = rng.uniform(1.0, tree_spacing if street.tree_row else 10.0)
            while position < length - 1.0:
                centre = street.start + direction * position + normal * (curb + side * 0.7)
                if not _in_crossing(centre, street, streets, margin=0.3):
                    size = 0.5 if street.tree_row else rng.choice([0.2, 0.3, 0.6])  # tree trunks, poles
                    shapes.append(_box(centre, direction, size, size, corner=size / 4))
                position += tree_spacing if street.tree_row else rng.uniform(7.0, 15.0)
    return [shape for shape in shapes if np.min(np.hypot(*(shape - QUERY_POSE[:2]).T)) > QUERY_CLEARANCE]


def _in_crossing(point: np.ndarray, own: Street, streets: list[Street], margin: float) -> bool:
    """Is `point` on another street's carriageway or sidewalk (within `margin` of it)?"""
    return any(s is not own and s.distance(point)[0] < s.width / 2 + SIDEWALK + margin for s in streets)


def _box(centre: np.ndarray, direction: np.ndarray, length: float, width: float, corner: float) -> np.ndarray:
    """A rectangle with cut corners (an octagon), aligned with `direction`."""
    a, b, c = length / 2, width / 2, corner
    local = np.array(
        [(-a + c, -b), (a - c, -b), (a, -b + c), (a, b - c), (a - c, b), (-a + c, b), (-a, b - c), (-a, -b + c)]
    )
    normal = np.array([-direction[1], direction[0]])
    return centre + local[:, :1] * direction + local[:, 1:] * normal


def _route(rng: np.random.Generator, streets: list[Street], spacing: float) -> np.ndarray:
    """Poses every `spacing` metres along every street, driving on the right with a slight weave."""
    poses = []
    for index, street in enumerate(streets):
        start, end = (street.start, street.end) if index % 2 == 0 else (street.end, street.start)
        length = float(np.linalg.norm(end - start))
        direction = (end - start) / length
        normal = np.array([-direction[1], direction[0]])
        along = np.arange(0.5, length - 0.5, spacing) + rng.uniform(0.0, spacing)
        along = along[along < length - 0.5]
        phase, period = rng.uniform(0, 2 * np.pi), rng.uniform(15, 30)
        lateral = -0.8 + 0.3 * np.sin(phase + 2 * np.pi * along / period)  # right of the centre line
        points = start + along[:, None] * direction + lateral[:, None] * normal
        heading = np.arctan2(direction[1], direction[0]) + rng.normal(0.0, 0.03, size=len(along))
        poses.append(np.column_stack([points, heading]))
    route = np.concatenate(poses)
    return route[np.hypot(*(route[:, :2] - QUERY_POSE[:2]).T) > ROUTE_QUERY_GAP]


def _clear_of(shape: np.ndarray, route: np.ndarray) -> bool:
    gaps = np.hypot(shape[:, None, 0] - route[None, :, 0], shape[:, None, 1] - route[None, :, 1])
    return bool(gaps.min() > ROUTE_CLEARANCE)
