"""Maps cut from a log: the regional map around a held-out scan, the query's pass, and the log sources behind them.

A log (a CARMEN file, a registered dataset's file or a robot's bag) is a sequence of scans at corrected poses.
The map of one instance is the neighbourhood of one held-out scan: the points of the scans taken from inside
the area that scan can see, except the scan itself and its neighbours in time (`holdout: index`, the default:
scans query - exclude .. query + exclude), thinned to 5 cm. `holdout: pass` also leaves out the query's whole
pass: the longest run of consecutive scans, the query among them, whose poses all lie inside the area grown by
PASS_MARGIN, so the robot's own traversal of the region never maps the query's surroundings, however slowly it
drove. The query is that scan, clipped to the query range, at its corrected pose. A log given with a map (a
bag's map_server map) has its regional maps cut from that map instead.

A log source is the log's bytes with their digest (SourceBytes; BagSource in maps.bags): regional maps are
cached on disk by that digest and the options, and the bytes and parsed scans are kept per process.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.geometry import transform_points
from slambench.maps import datasets
from slambench.maps.base import MapData, ReferenceScans, register_source
from slambench.maps.carmen import PoseGraph, decode, read_g2o, read_g2o_vertices, with_poses
from slambench.maps.laser import thin_to_grid
from slambench.maps.options import check_counts, check_numbers, with_defaults
from slambench.store.cache import MemoryCache, cache_dir, content_hash, load_arrays, save_arrays_atomically

# Bump when parsing or the regional map changes: cached maps of other versions are ignored.
GENERATOR_VERSION = "killian-2"
# The options of every regional map, with their defaults (the `real` source's, less its file and scan).
REGIONAL_OPTIONS: dict[str, Any] = {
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
LOG_OPTIONS: dict[str, Any] = {"log": None, "poses": None, "scan": None, **REGIONAL_OPTIONS}
# A registered dataset ({name: intel, ...}, maps.datasets): the same options on the dataset's own log.
DATASET_OPTIONS: dict[str, Any] = {"scan": None, **REGIONAL_OPTIONS}
# `frame: region` expresses the regional map in a frame whose origin is the region's centre rounded to
# the metre, as a robot's own map of one building would be (the paper's real map has its scan pose 3 m
# from the origin). Killian's log frame puts the default region 49 m from the origin, and the authors'
# additive ICP update (variant paper) is not frame-invariant: its error per iteration is
# (R(theta) - I)(x, y), about 0.5 m at 49 m for theta = 0.01. `frame: log` keeps the log's coordinates.
FRAMES = ("region", "log")
MAP_CELL = 0.05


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


def regional_map_data(name: str, resolved: dict[str, Any], raw: SourceBytes) -> MapData:
    arrays = load_arrays(map_cache_path(resolved, raw))
    if arrays is None or "reference_counts" not in arrays:  # not cached, or cached before maps kept their scans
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
        reference_scans=ReferenceScans(
            arrays["reference_viewpoints"], arrays["reference_points"], arrays["reference_counts"]
        )
        if len(arrays["reference_counts"])
        else None,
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
        points, counts = scans.world_points_by_scan(sources, query_range)
        viewpoints = scans.sensor_poses(sources)[:, :2]
    else:
        sources, points, counts, viewpoints = order[:0], graph.map_points, np.zeros(0, np.int64), np.zeros((0, 2))
    in_area = np.all((points >= low) & (points <= high), axis=1)
    points = points[in_area]
    if len(points) == 0:
        raise InputError(f"no other scan sees the surroundings of scan {query}", key=f"{key}.scan")
    # each source scan's points inside the area: the same points as the map's, before thinning
    owner = np.repeat(np.arange(len(counts)), counts)
    counts = np.bincount(owner[in_area], minlength=len(counts)) if len(counts) else counts
    return {
        "map_points": thin_to_grid(points, MAP_CELL),
        "scan_points": scan_points,
        "truth": truth,
        "box_lower": box_lower,
        "box_upper": box_upper,
        "sources": sources,
        # float32: millimetres are kept to 100 km, at half the size on disk (Killian's regions: ~1 MB)
        "reference_points": (points if len(counts) else np.zeros((0, 2))).astype(np.float32),
        "reference_counts": counts,
        "reference_viewpoints": viewpoints,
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
        "reference_points": arrays["reference_points"] - origin.astype(np.float32),
        "reference_viewpoints": arrays["reference_viewpoints"] - origin,
        "truth": arrays["truth"] - shift,
        "box_lower": arrays["box_lower"] - shift,
        "box_upper": arrays["box_upper"] - shift,
    }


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


# Per process: a log's bytes while its file is unchanged, the digest of those bytes (by their identity: the bytes
# are kept with it) and the parsed graph by digest. A suite loads many instances of one 10 MB log: each is read,
# hashed and parsed once.
_BYTES: MemoryCache[bytes] = MemoryCache(8, "log bytes")
_DIGESTS: MemoryCache[tuple[bytes, str]] = MemoryCache(8, "log digests")
_GRAPHS: MemoryCache[PoseGraph] = MemoryCache(8, "log graphs")


def _digest(raw: bytes) -> str:
    known = _DIGESTS.get(id(raw))
    if known is None or known[0] is not raw:
        known = _DIGESTS.put(id(raw), (raw, content_hash(raw)))
    return known[1]


def parsed_graph(source: SourceBytes) -> PoseGraph:
    """The pose graph of a log, parsed once per process (a suite builds many regional maps from one log)."""

    def parse() -> PoseGraph:
        graph = read_g2o(source.label, decode(source.raw, source.label))
        if source.poses_raw is not None:
            text = decode(source.poses_raw, source.poses_label)
            graph = with_poses(graph, read_g2o_vertices(source.poses_label, text))
        return graph

    return _GRAPHS.get_or_build(source.digest, parse)


def resolve_log_options(name: str, options: dict[str, Any], base_dir: Path) -> tuple[dict[str, Any], SourceBytes]:
    """The options of a `log:` entry with defaults filled in and checked, and the bytes of its files."""
    resolved = with_defaults(name, options, LOG_OPTIONS)
    log = file_path(resolved["log"], base_dir, f"maps.{name}.log")
    resolved["log"] = str(log)
    poses_label, poses_raw = None, None
    if resolved["poses"] is not None:
        poses = file_path(resolved["poses"], base_dir, f"maps.{name}.poses")
        resolved["poses"] = poses_label = str(poses)
        poses_raw = file_bytes(poses, f"maps.{name}.poses")
    if resolved["scan"] is not None:
        check_counts(name, resolved, ["scan"])
    check_regional_options(name, {**resolved, "scan": resolved["scan"] or 0})
    return resolved, SourceBytes(str(log), file_bytes(log, f"maps.{name}.log"), poses_label, poses_raw)


def resolve_dataset_options(name: str, options: dict[str, Any]) -> tuple[dict[str, Any], SourceBytes]:
    """The options of a registered dataset's entry, checked, and the bytes of its file (local, else downloaded)."""
    resolved = with_defaults(name, options, DATASET_OPTIONS)
    if resolved["scan"] is not None:
        check_counts(name, resolved, ["scan"])
    check_regional_options(name, {**resolved, "scan": resolved["scan"] or 0})
    path = datasets.path(name)
    return resolved, SourceBytes(str(path), file_bytes(path, f"maps.{name}"))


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


def file_path(value: Any, base_dir: Path, key: str) -> Path:
    if not isinstance(value, str | Path):
        raise InputError("must be a path to a file", key=key)
    path = Path(value).expanduser()
    return path if path.is_absolute() else base_dir / path


def file_bytes(path: Path, key: str) -> bytes:
    try:
        status = path.stat()
        return _BYTES.get_or_build((str(path), status.st_mtime_ns, status.st_size), path.read_bytes)
    except OSError:
        raise InputError("file not found", source=path, key=key) from None
