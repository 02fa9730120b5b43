"""The built-in map `real`: a region of MIT Killian Court, from a g2o pose graph with CARMEN laser lines.

The file (killian.g2o in the rtb-data package, or any such file given with `file:`) holds
- `VERTEX_SE2 id x y theta`: the SLAM-corrected robot poses;
- `EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33`: the constraints between them;
- `ROBOTLASER1 laser_type start_angle fov resolution max_range accuracy remission_mode n r_1..r_n
  m e_1..e_m laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv forward_safety
  side_safety turn_axis timestamp host logger_timestamp`: one scan, written right after the vertex
  it was taken at. Readings at or beyond max_range are no-returns.
The laser pose in a CARMEN line may differ from the robot pose (a sensor mounted off centre); the
offset between them is applied on top of the vertex pose. A file without vertices (a plain CARMEN
log) uses the robot poses of its laser lines.

Plain CARMEN logs (Intel, ACES, FR079, MIT CSAIL, ...) hold `FLASER n r_1..r_n x y theta odom_x
odom_y odom_theta timestamp host logger_timestamp` lines: a 180 degree front laser whose first beam
points at -90 degrees (n readings pi / n apart for even n, pi / (n - 1) for odd n, so that 181 or 361
readings span 180 degrees inclusive), with no maximum range (the query range clips them), taken at
the pose x y theta. A map entry `{name: NAME, log: FILE, poses: G2O}` reads such a log; `poses:` (a
g2o file whose VERTEX_SE2 lines, in file order, are the poses of the log's laser lines, in order)
replaces the log's own poses.

The map is the neighbourhood of one held-out scan: the points of the scans taken from inside the area
that scan can see, except the scan itself and its neighbours in time (`holdout: index`, the default:
scans query - exclude .. query + exclude), thinned to 5 cm. `holdout: pass` also leaves out the query's
whole pass: the longest run of consecutive scans, the query among them, whose poses all lie inside the
area grown by PASS_MARGIN, so the robot's own traversal of the region never maps the query's
surroundings, however slowly it drove. The query is that scan, clipped to 30 m like the paper's
rangefinder, at its corrected pose.
"""

from __future__ import annotations

import functools
import gzip
import importlib.resources
import io
import json
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.geometry import compose, transform_points, wrap_angle
from slambench.maps import datasets
from slambench.maps.base import MapData, register_source
from slambench.maps.laser import thin_to_grid
from slambench.maps.options import check_counts, check_numbers, with_defaults
from slambench.store.cache import cache_dir, content_hash, load_arrays, save_arrays_atomically

# Bump when parsing or the regional map changes: cached maps of other versions are ignored.
GENERATOR_VERSION = "killian-2"
EMBEDDED = "rtbdata:data/killian.g2o.zip"
# Scan 1480 stands where a side corridor crosses a main one: it sees both corridors both ways, door
# recesses and the crossing's corners (walls in every direction, 24 x 11 m of extent), the robot passed
# there on other occasions (221 other scans within reach), and its corrected pose is consistent with
# them: the minimum of E lies 5 mm and 0.23 degrees from it. Many other candidates were corridors,
# clutter, or had poses 10 to 20 cm off the other passes.
DEFAULT_OPTIONS: dict[str, Any] = {
    "file": EMBEDDED,
    "scan": 1480,
    "region": 20.0,
    "exclude": 10,
    "query_range": 30.0,
    "frame": "region",
    "holdout": "index",
}
HOLDOUTS = ("index", "pass")
PASS_MARGIN = 5.0  # metres around the area within which the robot is still on the query's pass
# A `log:` entry: a CARMEN log (FLASER or ROBOTLASER1 lines, with or without g2o vertices), the same
# regional map around its scan `scan`; `scan` is required unless the entry is a suite (`queries:`).
LOG_OPTIONS: dict[str, Any] = {
    "log": None,
    "poses": None,
    **{key: value for key, value in DEFAULT_OPTIONS.items() if key != "file"},
    "scan": None,
}
# A registered dataset ({name: intel, ...}, maps.datasets): real's options on the dataset's own log.
DATASET_OPTIONS: dict[str, Any] = {key: value for key, value in LOG_OPTIONS.items() if key not in ("log", "poses")}
# `frame: region` expresses the regional map in a frame whose origin is the region's centre rounded to
# the metre, as a robot's own map of one building would be (the paper's real map has its scan pose 3 m
# from the origin). Killian's log frame puts the default region 49 m from the origin, and the authors'
# additive ICP update (variant paper) is not frame-invariant: its error per iteration is
# (R(theta) - I)(x, y), about 0.5 m at 49 m for theta = 0.01. `frame: log` keeps the log's coordinates.
FRAMES = ("region", "log")
MAP_CELL = 0.05
# ROBOTLASER1 fields after the readings and the remissions: laser pose (3), robot pose (3),
# tv, rv, forward_safety, side_safety, turn_axis, timestamp; then host and logger_timestamp.
_LASER_TAIL = 12


@dataclass(frozen=True)
class Scans:
    """Laser scans, one row each; `ranges` is padded with NaN when scans have different beam counts."""

    ranges: np.ndarray  # (n, beams)
    start_angle: np.ndarray  # (n,) first beam, laser frame
    resolution: np.ndarray  # (n,) angle between beams
    max_range: np.ndarray  # (n,) readings at or beyond it are no-returns
    offset: np.ndarray  # (n, 3) the laser's pose in the robot frame
    pose: np.ndarray  # (n, 3) the robot pose of each scan (its vertex, or the line's own robot pose)
    vertex: np.ndarray  # (n,) index of the scan's vertex, -1 in a file without vertices
    line: np.ndarray  # (n,) line numbers, for messages

    def __len__(self) -> int:
        return len(self.ranges)

    def robot_points(self, index: int, max_range: float = np.inf) -> np.ndarray:
        """Points (k, 2) of one scan in its robot frame, no-returns dropped, readings beyond `max_range` too."""
        ranges = self.ranges[index]
        angles = self.start_angle[index] + self.resolution[index] * np.arange(len(ranges))
        keep = np.isfinite(ranges) & (ranges < self.max_range[index]) & (ranges <= max_range) & (ranges > 0.0)
        laser_points = np.column_stack([ranges[keep] * np.cos(angles[keep]), ranges[keep] * np.sin(angles[keep])])
        return transform_points(self.offset[index], laser_points)[0]

    def world_points(self, indices: np.ndarray, max_range: float = np.inf) -> np.ndarray:
        """All points of the scans `indices` in the world frame, merged (m, 2), vectorised over scans and beams."""
        indices = np.asarray(indices, dtype=np.int64)
        ranges = self.ranges[indices]
        beams = np.arange(ranges.shape[1])
        angles = self.start_angle[indices, None] + self.resolution[indices, None] * beams
        keep = np.isfinite(ranges) & (ranges < self.max_range[indices, None]) & (ranges <= max_range) & (ranges > 0)
        sensor = compose(self.pose[indices], self.offset[indices])  # (s, 3) laser poses in the world
        heading = sensor[:, 2:3] + angles
        x = sensor[:, 0:1] + ranges * np.cos(heading)
        y = sensor[:, 1:2] + ranges * np.sin(heading)
        return np.column_stack([x[keep], y[keep]])


@dataclass(frozen=True)
class PoseGraph:
    ids: np.ndarray  # (v,) vertex ids in file order
    poses: np.ndarray  # (v, 3)
    edges: np.ndarray  # (e, 2) vertex ids
    measurements: np.ndarray  # (e, 3) relative pose of j in the frame of i
    scans: Scans
    # A map given with the scans (a robot's map_server map or OccupancyGrid, maps.bags), world frame (m, 2): the
    # regional maps are then cut from it instead of being built from the other passes.
    map_points: np.ndarray | None = None


LASER_TAGS = ("ROBOTLASER1", "FLASER")


def read_g2o(source: str | Path, text: str | None = None) -> PoseGraph:
    """Parse a g2o file or CARMEN log with laser lines; `text` gives the content when it is not a plain file."""
    if text is None:
        text = _decode(_read_file(Path(source)), source)
    vertex_rows: list[list[str]] = []
    vertex_lines: list[int] = []
    edge_rows: list[list[str]] = []
    edge_lines: list[int] = []
    laser_rows: list[list[str]] = []
    laser_lines: list[int] = []
    laser_vertex: list[int] = []
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        tag = tokens[0]
        if tag == "VERTEX_SE2":
            _expect_fields(tokens, 5, source, number)
            vertex_rows.append(tokens[1:5])
            vertex_lines.append(number)
        elif tag == "EDGE_SE2":
            _expect_fields(tokens, 12, source, number)
            edge_rows.append(tokens[1:6])
            edge_lines.append(number)
        elif tag in LASER_TAGS:
            if vertex_rows and laser_vertex and laser_vertex[-1] == len(vertex_rows) - 1:
                raise InputError(f"a second {tag} line for the same vertex", source=source, line=number)
            laser_rows.append(tokens)
            laser_lines.append(number)
            laser_vertex.append(len(vertex_rows) - 1)
        # Other record types (VERTEX_XY, FIX, PARAMS_..., CARMEN odometry, ...) carry nothing we use.
    if laser_rows and vertex_rows and laser_vertex[0] < 0:
        raise InputError("a laser line before any VERTEX_SE2", source=source, line=laser_lines[0])
    if not laser_rows:
        raise InputError("no laser scans (ROBOTLASER1 or FLASER lines) in the file", source=source)
    vertices = _numbers(vertex_rows, vertex_lines, source, 4)
    edges = _numbers(edge_rows, edge_lines, source, 5)
    ids = vertices[:, 0].astype(np.int64)
    if np.any(vertices[:, 0] != ids):
        bad = int(np.argmax(vertices[:, 0] != ids))
        raise InputError("a vertex id must be an integer", source=source, line=vertex_lines[bad])
    unknown = ~np.isin(edges[:, :2], ids).all(axis=1)
    if unknown.any():
        raise InputError(
            "EDGE_SE2 refers to a vertex id not in the file", source=source, line=edge_lines[int(np.argmax(unknown))]
        )
    scans = _scans(laser_rows, laser_lines, np.array(laser_vertex), vertices[:, 1:], source)
    return PoseGraph(
        ids=ids,
        poses=vertices[:, 1:].copy(),
        edges=edges[:, :2].astype(np.int64),
        measurements=edges[:, 2:].copy(),
        scans=scans,
    )


def read_embedded() -> PoseGraph:
    return parsed_graph(SourceBytes(EMBEDDED, _embedded_bytes()))


@register_source(
    "real",
    "MIT Killian Court (rtb-data killian.g2o): 20 x 20 m region, a held-out real scan",
    version=GENERATOR_VERSION,
)
def real(options: dict[str, Any], base_dir: Path) -> MapData:
    resolved, raw = resolve_options(options, base_dir)
    return regional_map_data("real", resolved, raw)


def log_map(name: str, options: dict[str, Any], base_dir: Path) -> MapData:
    """The map entry {name: NAME, log: FILE, [poses: G2O], scan: INDEX, ...}: a CARMEN log's regional map."""
    resolved, raw = resolve_log_options(name, options, base_dir)
    if resolved["scan"] is None:
        raise InputError(
            "a log entry needs 'scan:' (the query scan's index) or 'queries:' (a suite)", key=f"maps.{name}"
        )
    return regional_map_data(name, resolved, raw)


def dataset_map(name: str, options: dict[str, Any], base_dir: Path) -> MapData:
    """The map entry {name: DATASET, scan: INDEX, ...}: the regional map of a registered dataset's log."""
    resolved, raw = resolve_dataset_options(name, options)
    if resolved["scan"] is None:
        raise InputError(
            f"the dataset {name!r} needs 'scan:' (the query scan's index) or 'queries:' (a suite)", key=f"maps.{name}"
        )
    return regional_map_data(name, resolved, raw)


def _register_datasets() -> None:
    # One built-in source per registered dataset; its version carries the file's hash, so a run id names the data.
    for entry in datasets.DATASETS.values():
        register_source(
            entry.name,
            f"{entry.building} ({entry.filename}, {entry.flaser} FLASER scans): corrected CARMEN log",
            version=f"{GENERATOR_VERSION}+{entry.sha256[:16]}",
        )(functools.partial(dataset_map, entry.name))


_register_datasets()


def log_source(entry: dict[str, Any], base_dir: Path) -> tuple[dict[str, Any], Any] | None:
    """The resolved options and source of an entry read from a log (`log:`, `real`, a dataset), else None.

    What every log-backed suite needs (maps.suites): its scans (parsed from the bytes) and the options of
    its regional maps. `scan` is resolved as given (None in a suite entry).
    """
    from slambench.maps.base import COMMON_OPTIONS

    name = str(entry["name"])
    options = {k: v for k, v in entry.items() if k not in COMMON_OPTIONS}
    if "log" in entry:
        return resolve_log_options(name, options, base_dir)
    if name == "real":
        return resolve_options({**options, "scan": options.get("scan", 0)}, base_dir)
    if name in datasets.DATASETS:
        return resolve_dataset_options(name, options)
    return None


def regional_map_data(name: str, resolved: dict[str, Any], raw: SourceBytes) -> MapData:
    arrays = load_arrays(map_cache_path(resolved, raw))
    if arrays is None:
        arrays = regional_map(
            raw.graph(),
            resolved["scan"],
            resolved["region"],
            resolved["exclude"],
            resolved["query_range"],
            resolved["holdout"],
            key=f"maps.{name}",
        )
        save_arrays_atomically(map_cache_path(resolved, raw), **arrays)
    if resolved["frame"] == "region":
        arrays = _in_region_frame(arrays)
    held_out = "its pass" if resolved["holdout"] == "pass" else f"+-{resolved['exclude']} scans"
    mapped = f"{len(arrays['sources'])} other scans" if len(arrays["sources"]) else "the given map"
    return MapData(
        name=name,
        map_points=arrays["map_points"],
        scan_points=arrays["scan_points"],
        truth=arrays["truth"],
        global_box=(arrays["box_lower"], arrays["box_upper"]),
        description=(
            f"{Path(raw.label).name.replace('rtbdata:data/', '')}, scan {resolved['scan']} held out ({held_out}), "
            f"{resolved['region']:g} m region, {mapped}"
        ),
        options=resolved,
    )


def map_cache_path(resolved: dict[str, Any], raw: Any) -> Path:
    """Where the regional map of these options is cached: keyed by the file's content and the options."""
    options = {key: value for key, value in resolved.items() if key not in ("file", "log", "poses", "bag", "map")}
    key = content_hash(GENERATOR_VERSION, raw.digest, json.dumps(options, sort_keys=True))
    return cache_dir() / f"map-real-{key}.npz"


def regional_map(
    graph: PoseGraph,
    query: int,
    region: float,
    exclude: int,
    query_range: float,
    holdout: str = "index",
    key: str = "maps.real",
) -> dict[str, np.ndarray]:
    """The map around scan `query` and the query itself, as arrays (see the module docstring).

    Map points come from every scan taken inside the area the query covers (the `region` square around
    its pose, grown to the extent of its points), other than scans query - exclude .. query + exclude
    (and, with holdout "pass", other than the query's pass); they are kept inside that area, so each
    query point has its wall in the map. A graph with a given map (graph.map_points) is cut to that area instead.
    """
    scans = graph.scans
    if query >= len(scans):
        raise InputError(f"'scan' must be below {len(scans)}, the number of scans in the file", key=f"{key}.scan")
    truth = scans.pose[query].copy()
    scan_points = scans.robot_points(query, query_range)
    if len(scan_points) == 0:
        raise InputError(f"scan {query} has no returns within {query_range:g} m", key=f"{key}.scan")
    half = region / 2.0
    box_lower = np.array([truth[0] - half, truth[1] - half, -np.pi])
    box_upper = np.array([truth[0] + half, truth[1] + half, np.pi])
    query_world = transform_points(truth, scan_points)[0]
    low = np.minimum(box_lower[:2], query_world.min(axis=0)) - 1.0
    high = np.maximum(box_upper[:2], query_world.max(axis=0)) + 1.0
    order = np.arange(len(scans))
    inside = np.all((scans.pose[:, :2] >= low) & (scans.pose[:, :2] <= high), axis=1)
    held_out = np.abs(order - query) <= exclude
    if holdout == "pass":
        first, last = query_pass(scans.pose, query, low - PASS_MARGIN, high + PASS_MARGIN)
        held_out |= (order >= first) & (order <= last)
    if graph.map_points is None:
        sources = order[inside & ~held_out]
        points = scans.world_points(sources, query_range)
    else:
        sources, points = order[:0], graph.map_points
    points = points[np.all((points >= low) & (points <= high), axis=1)]
    if len(points) == 0:
        raise InputError(f"no other scan sees the surroundings of scan {query}", key=f"{key}.scan")
    return {
        "map_points": thin_to_grid(points, MAP_CELL),
        "scan_points": scan_points,
        "truth": truth,
        "box_lower": box_lower,
        "box_upper": box_upper,
        "sources": sources,
    }


def query_pass(poses: np.ndarray, query: int, low: np.ndarray, high: np.ndarray) -> tuple[int, int]:
    """First and last index of the run of consecutive poses around `query` that all lie in [low, high]."""
    inside = np.all((poses[:, :2] >= low) & (poses[:, :2] <= high), axis=1)
    outside_before = np.flatnonzero(~inside[:query])
    outside_after = np.flatnonzero(~inside[query + 1 :])
    first = int(outside_before[-1]) + 1 if len(outside_before) else 0
    last = query + int(outside_after[0]) if len(outside_after) else len(poses) - 1
    return first, last


def _in_region_frame(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The regional map translated so that the region's centre (rounded to 1 m) is the origin."""
    origin = np.round(arrays["truth"][:2])
    shift = np.array([origin[0], origin[1], 0.0])
    return {
        **arrays,
        "map_points": arrays["map_points"] - origin,
        "truth": arrays["truth"] - shift,
        "box_lower": arrays["box_lower"] - shift,
        "box_upper": arrays["box_upper"] - shift,
    }


# --- parsing ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SourceBytes:
    """A log's bytes (and those of its poses file), with their digest: the cache key of what is built from them."""

    label: str  # the log's path (or the embedded name), for messages
    raw: bytes
    poses_label: str | None = None
    poses_raw: bytes | None = None

    @property
    def digest(self) -> str:
        return _digest(self.raw) + _digest(self.poses_raw or b"")

    def graph(self) -> PoseGraph:
        """The scans and poses (the contract of every log-like source: a log's bytes here, a bag in maps.bags)."""
        return parsed_graph(self)


# Per process, by the identity of the bytes (which _file_bytes and _embedded_bytes keep alive): the digest
# of a 10 MB log and its parsed graph are computed once however many instances of a suite load it.
_DIGESTS: dict[int, tuple[bytes, str]] = {}
_GRAPHS: dict[str, PoseGraph] = {}
_KEPT = 8


def _digest(raw: bytes) -> str:
    known = _DIGESTS.get(id(raw))
    if known is None or known[0] is not raw:
        if len(_DIGESTS) >= _KEPT:
            _DIGESTS.pop(next(iter(_DIGESTS)))
        known = _DIGESTS[id(raw)] = (raw, content_hash(raw))
    return known[1]


def parsed_graph(source: SourceBytes) -> PoseGraph:
    """The pose graph of a log, parsed once per process (a suite builds many regional maps from one log)."""
    digest = source.digest
    if digest not in _GRAPHS:
        graph = read_g2o(source.label, _decode(source.raw, source.label))
        if source.poses_raw is not None:
            text = _decode(source.poses_raw, source.poses_label)
            graph = _with_poses(graph, read_g2o_vertices(source.poses_label, text))
        if len(_GRAPHS) >= _KEPT:
            _GRAPHS.pop(next(iter(_GRAPHS)))
        _GRAPHS[digest] = graph
    return _GRAPHS[digest]


def read_g2o_vertices(source: str | Path, text: str) -> np.ndarray:
    """The VERTEX_SE2 poses (v, 3) of a g2o file, in file order."""
    rows, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if tokens and tokens[0] == "VERTEX_SE2":
            _expect_fields(tokens, 5, source, number)
            rows.append(tokens[2:5])
            lines.append(number)
    if not rows:
        raise InputError("no VERTEX_SE2 poses in the file", source=source, key="poses")
    return _numbers(rows, lines, source, 3)


def _with_poses(graph: PoseGraph, poses: np.ndarray) -> PoseGraph:
    from dataclasses import replace

    scans = graph.scans
    if len(poses) != len(scans):
        raise InputError(
            f"the poses file has {len(poses)} VERTEX_SE2 poses but the log has {len(scans)} laser lines",
            key="poses",
        )
    return replace(graph, scans=replace(scans, pose=poses.copy()))


@functools.cache
def _embedded_bytes() -> bytes:
    package, _, name = EMBEDDED.partition(":")
    return importlib.resources.files(package).joinpath(name).read_bytes()


def _embedded_text() -> str:
    return _decode(_embedded_bytes(), EMBEDDED)


def _decode(raw: bytes, source: str | Path) -> str:
    """The text of a g2o file or log, gzip-compressed or not, or of the one .g2o file inside a zip archive (such as
    rtb-data's). Compression is told by the content (its magic bytes), never by the file's name."""
    try:
        if raw[:2] == GZIP_MAGIC:
            raw = gzip.decompress(raw)
        if raw[:4] == b"PK\x03\x04":
            with zipfile.ZipFile(io.BytesIO(raw)) as archive:
                # rtb-data's archive also holds a __MACOSX/ folder of resource forks; only the .g2o file is data.
                names = [n for n in archive.namelist() if n.endswith(".g2o") and not n.startswith("__MACOSX")]
                if len(names) != 1:
                    raise InputError(f"expected one .g2o file in the archive, found {len(names)}", source=source)
                raw = archive.read(names[0])
        return raw.decode("utf-8")
    except (zipfile.BadZipFile, gzip.BadGzipFile, EOFError, zlib.error, UnicodeDecodeError) as error:
        raise InputError(f"cannot read the file ({error.__class__.__name__})", source=source) from None


GZIP_MAGIC = b"\x1f\x8b"


def _read_file(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", source=path) from None
    except OSError as error:
        raise InputError(f"cannot read the file ({error.__class__.__name__})", source=path) from None


def _expect_fields(tokens: list[str], count: int, source: str | Path, number: int) -> None:
    if len(tokens) != count:
        raise InputError(f"{tokens[0]} needs {count - 1} values, found {len(tokens) - 1}", source=source, line=number)


def _numbers(rows: list[list[str]], lines: list[int], source: str | Path, width: int) -> np.ndarray:
    """Rows of numeric tokens as a float array, converted in one call; errors name the line at fault."""
    if not rows:
        return np.empty((0, width))
    try:
        values = np.array(rows, dtype=float)
    except ValueError:
        for row, number in zip(rows, lines, strict=True):
            _line_numbers(row, source, number)
        raise  # unreachable: one of the rows failed above
    bad = ~np.all(np.isfinite(values), axis=1)
    if bad.any():
        raise InputError("non-finite value (NaN or inf)", source=source, line=lines[int(np.argmax(bad))])
    return values


def _line_numbers(tokens: list[str], source: str | Path, number: int) -> np.ndarray:
    try:
        values = np.array(tokens, dtype=float)
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise InputError(f"not a number: {bad!r}", source=source, line=number) from None
    if not np.all(np.isfinite(values)):
        raise InputError("non-finite value (NaN or inf)", source=source, line=number)
    return values


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _scans(
    rows: list[list[str]], lines: list[int], vertex: np.ndarray, vertex_poses: np.ndarray, source: str | Path
) -> Scans:
    fields = []
    for tokens, number in zip(rows, lines, strict=True):
        if tokens[0] == "FLASER":
            fields.append(_flaser_values(tokens, source, number))
            continue
        if len(tokens) < 10:
            raise InputError("ROBOTLASER1 line is too short", source=source, line=number)
        values = _line_numbers(tokens[1:-2], source, number)  # less the tag, the host name and logger time
        count = int(values[7])
        if values[7] != count or count < 0:
            raise InputError(f"the reading count must be a whole number, not {values[7]!r}", source=source, line=number)
        if count == 0:
            raise InputError("empty scan: the reading count is 0", source=source, line=number)
        remissions = values[8 + count] if len(values) > 8 + count else -1.0
        if remissions != int(remissions) or remissions < 0 or len(values) != 9 + count + int(remissions) + _LASER_TAIL:
            raise InputError(
                f"the reading count says {count} readings, which does not match the {len(tokens)} fields of the line",
                source=source,
                line=number,
            )
        fields.append(values)
    counts = np.array([int(v[7]) for v in fields])
    ranges = np.full((len(fields), counts.max()), np.nan)
    for row, values in enumerate(fields):
        ranges[row, : counts[row]] = values[8 : 8 + counts[row]]
    header = np.array([v[1:5] for v in fields])  # start_angle, fov, resolution, max_range
    tails = np.array([v[-_LASER_TAIL:] for v in fields])
    laser_pose, robot_pose = tails[:, 0:3], tails[:, 3:6]
    offset = _relative(robot_pose, laser_pose)
    pose = vertex_poses[vertex] if len(vertex_poses) else robot_pose
    return Scans(
        ranges=ranges,
        start_angle=header[:, 0],
        resolution=header[:, 2],
        max_range=header[:, 3],
        offset=offset,
        pose=pose.copy(),
        vertex=vertex if len(vertex_poses) else np.full(len(fields), -1),
        line=np.array(lines),
    )


def _flaser_values(tokens: list[str], source: str | Path, number: int) -> np.ndarray:
    """A FLASER line in the layout of a ROBOTLASER1 line's values (see the module docstring for the beams)."""
    if len(tokens) < 2 or not _is_float(tokens[1]):
        raise InputError("FLASER line without its reading count", source=source, line=number)
    count = float(tokens[1])
    if count != int(count) or count <= 0:
        raise InputError(
            f"the reading count must be a positive whole number, not {tokens[1]!r}", source=source, line=number
        )
    count = int(count)
    if len(tokens) != count + 11:
        raise InputError(
            f"the reading count says {count} readings, which does not match the {len(tokens)} fields of the line",
            source=source,
            line=number,
        )
    values = _line_numbers(tokens[1:-2], source, number)  # count, readings, pose, odometry, timestamp
    ranges, pose = values[1 : 1 + count], values[1 + count : 4 + count]
    resolution = np.pi / count if count % 2 == 0 else np.pi / max(count - 1, 1)
    header = [0.0, -np.pi / 2, np.pi, resolution, np.inf, 0.0, 0.0, float(count)]
    tail = [*pose, *pose, 0.0, 0.0, 0.0, 0.0, 0.0, values[-1]]  # the laser pose is the robot pose
    return np.concatenate([header, ranges, [0.0], tail])


def _relative(base: np.ndarray, other: np.ndarray) -> np.ndarray:
    """The pose of `other` in the frame of `base` (both (n, 3))."""
    delta = other[:, :2] - base[:, :2]
    cos, sin = np.cos(base[:, 2]), np.sin(base[:, 2])
    return np.column_stack(
        [
            cos * delta[:, 0] + sin * delta[:, 1],
            -sin * delta[:, 0] + cos * delta[:, 1],
            wrap_angle(other[:, 2] - base[:, 2]),
        ]
    )


# --- options ---------------------------------------------------------------------------------------


def resolve_options(options: dict[str, Any], base_dir: Path) -> tuple[dict[str, Any], SourceBytes]:
    """The `real` options with defaults filled in and checked, and the bytes of the file (for the cache key)."""
    resolved = with_defaults("real", options, DEFAULT_OPTIONS)
    if resolved["file"] == EMBEDDED:
        raw = SourceBytes(EMBEDDED, _embedded_bytes())
    else:
        path = _path(resolved["file"], base_dir, "maps.real.file")
        raw = SourceBytes(str(path), _read_bytes(path, "maps.real.file"))
        resolved["file"] = str(path)
    check_regional_options("real", resolved)
    return resolved, raw


def resolve_log_options(name: str, options: dict[str, Any], base_dir: Path) -> tuple[dict[str, Any], SourceBytes]:
    """The options of a `log:` entry with defaults filled in and checked, and the bytes of its files."""
    resolved = with_defaults(name, options, LOG_OPTIONS)
    log = _path(resolved["log"], base_dir, f"maps.{name}.log")
    resolved["log"] = str(log)
    poses_label, poses_raw = None, None
    if resolved["poses"] is not None:
        poses = _path(resolved["poses"], base_dir, f"maps.{name}.poses")
        resolved["poses"] = poses_label = str(poses)
        poses_raw = _read_bytes(poses, f"maps.{name}.poses")
    if resolved["scan"] is not None:
        check_counts(name, resolved, ["scan"])
    check_regional_options(name, {**resolved, "scan": resolved["scan"] or 0})
    return resolved, SourceBytes(str(log), _read_bytes(log, f"maps.{name}.log"), poses_label, poses_raw)


def resolve_dataset_options(name: str, options: dict[str, Any]) -> tuple[dict[str, Any], SourceBytes]:
    """The options of a registered dataset's entry, checked, and the bytes of its file (local, else downloaded)."""
    resolved = with_defaults(name, options, DATASET_OPTIONS)
    if resolved["scan"] is not None:
        check_counts(name, resolved, ["scan"])
    check_regional_options(name, {**resolved, "scan": resolved["scan"] or 0})
    path = datasets.path(name)
    return resolved, SourceBytes(str(path), _read_bytes(path, f"maps.{name}"))


def check_regional_options(source: str, resolved: dict[str, Any]) -> None:
    if resolved["frame"] not in FRAMES:
        raise InputError(
            f"'frame' must be one of {', '.join(FRAMES)}, not {resolved['frame']!r}", key=f"maps.{source}.frame"
        )
    if resolved["holdout"] not in HOLDOUTS:
        raise InputError(
            f"'holdout' must be one of {', '.join(HOLDOUTS)}, not {resolved['holdout']!r}",
            key=f"maps.{source}.holdout",
        )
    check_counts(source, resolved, ["scan", "exclude"])
    check_numbers(source, resolved, {"region": (2.0, 200.0), "query_range": (1.0, 100.0)})


def _path(value: Any, base_dir: Path, key: str) -> Path:
    if not isinstance(value, str | Path):
        raise InputError("must be a path to a file", key=key)
    path = Path(value).expanduser()
    return path if path.is_absolute() else base_dir / path


def _read_bytes(path: Path, key: str) -> bytes:
    try:
        return _file_bytes(str(path), *_stamp(path))
    except OSError:
        raise InputError("file not found", source=path, key=key) from None


def _stamp(path: Path) -> tuple[int, int]:
    status = path.stat()
    return status.st_mtime_ns, status.st_size


@functools.lru_cache(maxsize=8)
def _file_bytes(path: str, mtime_ns: int, size: int) -> bytes:
    # Read once per process while the file is unchanged: a suite loads many instances of one log.
    return Path(path).read_bytes()
