"""Sequence instances: windows of a log's scans with the raw odometry at each scan's stamp and the truth.

A log entry (real, a registered dataset, `log:`, `bag:`) with `sequences: N` (and `length_m`, default 20 m of
travel; `query_seed`, default 0) is a suite of N windows, picked by a rule written here, never by hand:

1. the start candidates are the log's query candidates (maps.log_queries step 1: scans with enough returns, spread
   SPACING_M apart along the trajectory), shuffled by the suite's seeded generator (maps.suites);
2. in that order a candidate starts a window when the log goes on for `length_m` metres of the truth's travel from
   it (the window: its scans up to the first one at or beyond `length_m`), the log has odometry (maps.odometry),
   the start scan is a usable single query (maps.log_queries step 3, so that its truth can be checked), and the
   window's map is usable: built from the scans taken inside the window's area (every window scan's points and
   poses, grown by 1 m) other than the window's own pass (its scans and those within HOLDOUT_TRAVEL_M of travel
   before and after it: the robot's own traversal never maps what the window sees), it has at least
   MIN_MAP_POINTS points and a map point within COVERAGE_M of at least MIN_COVERAGE of the window's scan points at
   their truth (other passes saw what the window sees), and, for a `truth: checked` suite, the instance check
   accepts the window's first scan as a single query (answers.truth);
3. the first N such windows that share no scan with an earlier one are the suite, listed by start index; ids
   `seq-<start>`.

A window's instance entry is the log's entry with `sequence: START` and `length_m`. Its map, scans, odometry and
truth are built once and cached on disk by the log's content and the options (`frame: region`, the default, puts
the origin at the first scan's truth rounded to the metre, as a single query's regional map does).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.geometry import transform_points

SEQUENCE_KEYS = ("sequences", "length_m", "sequence")  # an entry's keys that make it a sequence suite or window

DEFAULT_LENGTH_M = 20.0
LENGTH_LIMITS = (1.0, 1000.0)
AREA_MARGIN = 1.0  # metres around the window's scans and poses that its map covers
# Metres of travel before and after a window held out with it. A single query holds out its whole pass through its
# region; a window's scans see most of a building, so that the pass through its area would be the whole log.
HOLDOUT_TRAVEL_M = 10.0
SEQUENCE_VERSION = "sequences-2"  # bump when the rule or a window's build changes: cached windows are ignored


@dataclass(frozen=True)
class SequenceData:
    """One window of a log: its scans in time order, each with its truth and raw odometry pose, and its map.

    map_points: (m, 2) world frame, built without the window's scans and their pass; scans: each scan's points
    (k_i, 2) in the robot frame, clipped to `reach`; truth, odometry: (n, 3); stamps: (n,) seconds; reach: the
    laser range the scans are clipped to (the distance field's reach).
    """

    name: str
    map_points: np.ndarray
    scans: tuple[np.ndarray, ...]
    truth: np.ndarray
    odometry: np.ndarray
    stamps: np.ndarray
    reach: float
    scan_indices: np.ndarray  # (n,) the scans' indices in the log
    description: str = ""

    def travelled(self) -> np.ndarray:
        """(n,) the truth's path length from the first scan to each scan, metres."""
        steps = np.hypot(*np.diff(self.truth[:, :2], axis=0).T)
        return np.concatenate([[0.0], np.cumsum(steps)])


def sequence_options(entry: dict[str, Any]) -> tuple[dict[str, Any], float]:
    """The log entry without its sequence keys (what the log's source reads), and the window length, checked."""
    name = str(entry["name"])
    length = entry.get("length_m", DEFAULT_LENGTH_M)
    low, high = LENGTH_LIMITS
    if isinstance(length, bool) or not isinstance(length, int | float) or not low <= length <= high:
        raise InputError(
            f"'length_m' must be a number in [{low:g}, {high:g}], not {length!r}", key=f"maps.{name}.length_m"
        )
    return {k: v for k, v in entry.items() if k not in SEQUENCE_KEYS}, float(length)


def check_sequence_keys(entry: dict[str, Any]) -> None:
    """Refuse a bad `sequences:` / `sequence:` entry in one line (called when the entry is parsed)."""
    name = str(entry["name"])
    for key in ("sequences", "sequence"):
        value = entry.get(key)
        if key in entry and (
            isinstance(value, bool) or not isinstance(value, int) or value < (1 if key == "sequences" else 0)
        ):
            what = "a positive integer" if key == "sequences" else "a scan index (a non-negative integer)"
            raise InputError(f"'{key}' must be {what}, not {value!r}", key=f"maps.{name}.{key}")
    if "sequences" in entry and "sequence" in entry:
        raise InputError(
            "give 'sequence:' (one window) or 'sequences:' (a suite), not both", key=f"maps.{name}.sequence"
        )
    for other in ("queries", "scan", "query_skip"):
        if other in entry:
            raise InputError(
                f"a sequence entry picks its windows by its own rule: leave out '{other}:'", key=f"maps.{name}.{other}"
            )
    sequence_options(entry)


def window_end(travelled: np.ndarray, start: int, length_m: float) -> int | None:
    """The index of the first scan at least `length_m` of travel after `start`, None when the log ends before."""
    reached = np.flatnonzero(travelled[start:] - travelled[start] >= length_m)
    return None if len(reached) == 0 else start + int(reached[0])


def build_window(
    graph: Any, odometry: np.ndarray, start: int, length_m: float, resolved: dict[str, Any]
) -> dict[str, np.ndarray] | None:
    """The arrays of the window from `start` (map, scans, truth, odometry, stamps), None when it is not usable."""
    from scipy.spatial import cKDTree

    from slambench.maps.laser import thin_to_grid
    from slambench.maps.log_queries import COVERAGE_M, MIN_COVERAGE, MIN_MAP_POINTS, usable_regional_map
    from slambench.maps.logs import MAP_CELL
    from slambench.maps.odometry import travelled

    scans = graph.scans
    end = window_end(travelled(scans.pose), start, length_m)
    if end is None or usable_regional_map(graph, {**resolved, "scan": start, "holdout": "pass"}) is None:
        return None
    window = np.arange(start, end + 1)
    query_range = resolved["query_range"]
    world, counts = scans.world_points_by_scan(window, query_range)
    if np.any(counts == 0):
        return None
    corners = np.vstack([world, scans.pose[window, :2]])
    low, high = corners.min(axis=0) - AREA_MARGIN, corners.max(axis=0) + AREA_MARGIN
    order = np.arange(len(scans))
    inside = np.all((scans.pose[:, :2] >= low) & (scans.pose[:, :2] <= high), axis=1)
    along = travelled(scans.pose)
    held_out = (along >= along[start] - HOLDOUT_TRAVEL_M) & (along <= along[end] + HOLDOUT_TRAVEL_M)
    if graph.map_points is None:
        points = scans.world_points(order[inside & ~held_out], query_range)
    else:
        points = graph.map_points
    points = points[np.all((points >= low) & (points <= high), axis=1)] if len(points) else points
    if len(points) < MIN_MAP_POINTS:
        return None
    map_points = thin_to_grid(points, MAP_CELL)
    distances, _ = cKDTree(map_points).query(world, distance_upper_bound=COVERAGE_M)
    if np.mean(np.isfinite(distances)) < MIN_COVERAGE:
        return None
    robot = [scans.robot_points(int(index), query_range) for index in window]
    return {
        "map_points": map_points,
        "scan_points": np.vstack(robot),
        "scan_counts": np.array([len(points) for points in robot], dtype=np.int64),
        "truth": scans.pose[window].copy(),
        "odometry": odometry[window].copy(),
        "stamps": (scans.stamp[window] if scans.stamp is not None else np.full(len(window), np.nan)).astype(float),
        "scan_indices": window,
    }


def sequence_data(name: str, arrays: dict[str, np.ndarray], resolved: dict[str, Any], label: str) -> SequenceData:
    """SequenceData from a window's arrays, in the region frame unless `frame: log`."""
    shift = np.zeros(3)
    if resolved.get("frame", "region") == "region":
        shift[:2] = np.round(arrays["truth"][0, :2])
    scans = tuple(np.split(arrays["scan_points"], np.cumsum(arrays["scan_counts"])[:-1]))
    indices = arrays["scan_indices"]
    return SequenceData(
        name=name,
        map_points=arrays["map_points"] - shift[:2],
        scans=scans,
        truth=arrays["truth"] - shift,
        odometry=arrays["odometry"],
        stamps=arrays["stamps"],
        reach=float(resolved["query_range"]),
        scan_indices=indices,
        description=f"{Path(label).name}, scans {int(indices[0])}..{int(indices[-1])} ({len(indices)} scans)",
    )


def window_cache_path(resolved: dict[str, Any], raw: Any, start: int, length_m: float) -> Path:
    from slambench.store.cache import cache_dir, content_hash

    options = {k: v for k, v in resolved.items() if k not in ("file", "log", "poses", "bag", "map", "scan")}
    key = content_hash(SEQUENCE_VERSION, raw.digest, json.dumps(options, sort_keys=True), f"{start}:{length_m!r}")
    return cache_dir() / f"sequence-{key}.npz"


def window_arrays(
    graph_source: Any, resolved: dict[str, Any], start: int, length_m: float, key: str
) -> dict[str, np.ndarray] | None:
    """The window's arrays from the disk cache, or built (and cached); None when the rule finds it unusable."""
    from slambench.maps.odometry import scan_odometry
    from slambench.store.cache import load_arrays, save_arrays_atomically

    path = window_cache_path(resolved, graph_source, start, length_m)
    arrays = load_arrays(path)
    if arrays is not None:
        return arrays
    graph = graph_source.graph()
    if start >= len(graph.scans):
        raise InputError(f"'sequence' must be below {len(graph.scans)}, the number of scans", key=f"{key}.sequence")
    odometry = scan_odometry(graph)
    if odometry is None:
        raise InputError("the log has no odometry (ODOM lines, consecutive EDGE_SE2, or a bag's odom_topic)", key=key)
    arrays = build_window(graph, odometry, start, length_m, resolved)
    if arrays is not None:
        save_arrays_atomically(path, **arrays)
    return arrays


def load_window(parsed: Any, base_dir: Path) -> SequenceData:
    """The window of a parsed instance entry ({name, ..., sequence: START, length_m}; maps.entries.parse_entry)."""
    entry = parsed.entry
    name = parsed.name
    if "sequence" not in entry:
        raise InputError("a sequence instance needs 'sequence:' (its first scan's index)", key=f"maps.{name}")
    base, length = sequence_options(parsed.loadable().entry)
    resolved, raw = parsed.with_entry(base).log_source(Path(base_dir))
    arrays = window_arrays(raw, resolved, int(entry["sequence"]), length, f"maps.{name}")
    if arrays is None:
        raise InputError(
            f"the window from scan {entry['sequence']} over {length:g} m is not usable by the sequence rule",
            key=f"maps.{name}.sequence",
        )
    return sequence_data(name, arrays, resolved, raw.label)


def sequence_suite(
    entry: dict[str, Any], parsed: Any, base_dir: Path, seeded: Any, check: Any = None
) -> list[tuple[str, dict[str, Any]]]:
    """The (id, entry) pairs of a `sequences:` suite by the rule of the module docstring (uncached)."""
    from slambench.maps.log_queries import query_candidates

    name = str(entry["name"])
    count, seed = int(entry["sequences"]), int(entry.get("query_seed", 0))
    base, length = sequence_options(entry)
    base.pop("query_seed", None)
    resolved, raw = parsed.with_entry(base).log_source(base_dir)
    graph = raw.graph()
    candidates = query_candidates(graph.scans, resolved["query_range"])
    chosen: list[int] = []
    taken: list[np.ndarray] = []  # the scans of the windows chosen so far: windows never share a scan
    for start in seeded(seed).permutation(candidates):
        arrays = window_arrays(raw, resolved, int(start), length, f"maps.{name}")
        if arrays is None or any(np.intersect1d(arrays["scan_indices"], scans).size for scans in taken):
            continue
        if check is not None and not check({**base, "scan": int(start), "holdout": "pass"}, base_dir):
            continue
        chosen.append(int(start))
        taken.append(arrays["scan_indices"])
        if len(chosen) == count:
            break
    if len(chosen) < count:
        raise InputError(
            f"asked for {count} sequences of {length:g} m, but the rule finds only {len(chosen)} usable windows "
            f"in {Path(raw.label).name} (of {len(candidates)} candidate starts)",
            key=f"maps.{name}.sequences",
        )
    instance = {k: v for k, v in entry.items() if k not in ("sequences", "query_seed")}
    instance["length_m"] = length
    return [(f"seq-{start}", {**instance, "sequence": start}) for start in sorted(chosen)]


def window_coverage(data: SequenceData) -> float:
    """The share of the window's scan points with a map point within the rule's coverage distance, at the truth."""
    from scipy.spatial import cKDTree

    from slambench.maps.log_queries import COVERAGE_M

    world = np.vstack([transform_points(pose, scan)[0] for pose, scan in zip(data.truth, data.scans, strict=True)])
    distances, _ = cKDTree(data.map_points).query(world, distance_upper_bound=COVERAGE_M)
    return float(np.mean(np.isfinite(distances)))
