"""Instances: a map entry expands into the problem instances it stands for (a query scan with its truth on a map).

An entry without `queries` or `scans` is one instance, as before suites existed. A suite is picked by
a rule, never by hand, and without looking at how hard an instance is:

- `{name: real, queries: N, query_seed: S}` (or a CARMEN log, `{name: NAME, log: FILE, queries: N}`):
  1. candidates: walking the log in time order, a scan is a candidate when it has at least
     MIN_QUERY_POINTS returns within the query range and its pose is at least SPACING_M from every
     earlier candidate (so the candidates spread along the trajectory, one per place);
  2. the candidates are shuffled by `numpy.random.default_rng(SeedSequence([S, SUITE_STREAM]))`;
  3. in that order a candidate becomes an instance when its map is usable: its regional map, built with
     `holdout: pass` (the query's whole pass through the region and its time neighbours left out, see
     maps.killian), has at least MIN_MAP_POINTS points and a map point within COVERAGE_M of at least
     MIN_COVERAGE of the query's points at the truth (the other passes saw what the query sees, and the
     log's corrected poses agree there). Corridors, clutter and all other shapes stay in. The first N
     such candidates are the suite, listed by scan index; ids `scan-<index>`.
- `{name: artificial, queries: N, query_seed: S}`: poses (x, y uniform in the scene's bounds less
  EDGE_MARGIN_M, beyond which there is nothing to see; alpha uniform; rounded to 1 mm and 1e-4 rad)
  drawn in batches of DRAW_BATCH from the same kind of generator; a pose is kept when it is on a
  street (carriageway or sidewalk), outside every building and obstacle, at least ROBOT_CLEARANCE_M
  from every outline (a robot stands there) and has no route pose within ROUTE_GAP_M (the query scan
  is no part of the map). The first N kept, in draw order, are the suite:
  `{name: artificial, query: [x, y, alpha]}`, ids `q00`, `q01`, ...
- A file map with `scans: [file, ...]`: one instance per scan file, on the same map; id the file's stem.

A log's entry (real, a registered dataset, `log:`, `bag:`) may say `truth: log` or `truth: checked`
(`truth_mode`; the default: `log` for real and `log:`, `checked` for datasets and bags). `instances` strips it
from the instances' entries (they load as before, their run ids unchanged) and, for a checked suite, takes
an instance check (engine.truth.CheckedTruth: maps cannot solve for a reference pose) that step 3 asks too:
refused candidates are skipped like unusable ones. A caller that gives no check gets the one engine.truth
registers on import (`register_truth_check`: the report draws a checked suite's own instances); with none
registered, a checked entry gives log's suite.

Both rules take the first N of one seeded sequence, so a larger N extends a smaller one. A suite is
built once and cached on disk (cache.py) by the content of its definition and of the log it reads;
the same definition gives the same instances on every machine.
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from slambench.errors import InputError
from slambench.geometry import transform_points
from slambench.store.atomic import atomic_path
from slambench.store.cache import cache_dir, content_hash

SUITE_VERSION = "suites-2"  # bump when a rule changes: cached suites of other versions are ignored
SUITE_KEYS = ("queries", "query_seed")
SUITE_STREAM = 8  # the spawn key that separates query draws from every other use of the seed

# Killian-like logs
SPACING_M = 5.0
MIN_QUERY_POINTS = 60
MIN_MAP_POINTS = 200
COVERAGE_M = 0.3
MIN_COVERAGE = 0.7

# The artificial scene
DRAW_BATCH = 256
ROBOT_CLEARANCE_M = 0.6
ROUTE_GAP_M = 0.5
EDGE_MARGIN_M = 5.0
MAX_DRAWS = 2000  # batches before a suite that cannot be filled is refused


TRUTH_MODES = ("log", "checked")
# The truth check's bounds on an instance's offset (engine.truth; README "A ground truth checked against the data":
# the 95th percentile of the offsets measured over the logs' instances lies near them): beyond, the instance is
# refused. Here, below the engine that measures the offsets, so that the report can count refusals from the rows.
TRUTH_MAX_OFFSET_M = 0.3
TRUTH_MAX_OFFSET_RAD = math.radians(3.0)


def truth_refused(offset_m: float, offset_rad: float) -> bool:
    """Whether the truth check refuses an instance of these offsets. A reference pose on the small box's boundary
    (engine.truth) lies at least 0.45 m or 4.5 degrees from the log's pose: beyond these bounds too."""
    return bool(offset_m > TRUTH_MAX_OFFSET_M or offset_rad > TRUTH_MAX_OFFSET_RAD)


class InstanceCheck(Protocol):
    """Whether a usable candidate's entry becomes an instance; `key` names the rule in the suite's cache key.
    Hashable (a frozen dataclass): suites are cached per check."""

    key: str

    def __call__(self, entry: dict[str, Any], base_dir: str | Path) -> bool: ...


def truth_mode(entry: Mapping[str, Any]) -> str | None:
    """`log` or `checked` for a log's entry (its `truth:` or the source's default), None for any other entry (a
    file map's `truth:` is its given truth, the artificial scene's is exact)."""
    if not is_log_entry(entry) or ("map" in entry and "bag" not in entry):
        return None
    from slambench.maps.datasets import DATASETS

    default = "checked" if "bag" in entry or (entry.get("name") in DATASETS and "log" not in entry) else "log"
    mode = entry.get("truth", default)
    if mode not in TRUTH_MODES:
        raise InputError(
            f"'truth' must be one of {', '.join(TRUTH_MODES)}, not {mode!r}", key=f"maps.{entry['name']}.truth"
        )
    return mode


def without_truth_mode(entry: Mapping[str, Any]) -> dict[str, Any]:
    """The entry as its source reads it: a log's `truth:` removed (a file map's kept: it is the truth)."""
    entry = dict(entry)
    if truth_mode(entry) is not None:
        entry.pop("truth", None)
    return entry


@dataclass(frozen=True)
class Instance:
    """One instance of a map entry: a stable id and the entry that loads exactly it (file paths absolute)."""

    id: str
    entry: dict[str, Any]


_REGISTERED_CHECKS: list[InstanceCheck] = []


def register_truth_check(check: InstanceCheck) -> None:
    """The check a `truth: checked` suite is built with when the caller gives none (engine.truth's, on import)."""
    _REGISTERED_CHECKS[:] = [check]


def instances(
    entry: Mapping[str, Any], base_dir: str | Path = ".", check: InstanceCheck | None = None
) -> list[Instance]:
    """The instances of a (resolved) map entry, in a stable order; `check` applies to a `truth: checked` suite."""
    if truth_mode(entry) != "checked" or not is_suite(entry):
        check = None
    elif check is None and _REGISTERED_CHECKS:
        check = _REGISTERED_CHECKS[0]
    entry_json = json.dumps(without_truth_mode(entry), sort_keys=True, default=str)
    return [Instance(i, json.loads(e)) for i, e in _instances(entry_json, str(Path(base_dir).resolve()), check)]


def is_suite(entry: Mapping[str, Any]) -> bool:
    return any(key in entry for key in (*SUITE_KEYS, "scans"))


def single_instance_id(entry: Mapping[str, Any]) -> str:
    """The id of an entry that is one instance: its scan file's stem for a file map, else the entry's name."""
    scan = entry.get("scan")
    if "map" in entry and isinstance(scan, str):
        return Path(scan).stem
    return str(entry["name"])


@functools.lru_cache(maxsize=64)
def _instances(entry_json: str, base_dir: str, check: InstanceCheck | None = None) -> tuple[tuple[str, str], ...]:
    """(id, entry JSON) pairs: plain strings, so that no caller can change the cached suite."""
    entry = json.loads(entry_json)
    if "scans" in entry:
        found = scan_file_suite(entry)
    elif "queries" in entry or "query_seed" in entry:
        found = query_suite(entry, Path(base_dir), check)
    else:
        found = [Instance(single_instance_id(entry), entry)]
    return tuple((instance.id, json.dumps(instance.entry, sort_keys=True)) for instance in found)


# --------------------------------------------------------------------------------------------- file maps


def scan_file_suite(entry: dict[str, Any]) -> list[Instance]:
    name = str(entry["name"])
    key = f"maps.{name}.scans"
    if "map" not in entry:
        raise InputError("'scans:' belongs to a file map (beside 'map:')", key=key)
    for other in ("scan", "truth", *SUITE_KEYS):
        if other in entry:
            raise InputError(f"give 'scans:' (one instance per scan file) without '{other}:'", key=key)
    scans = entry["scans"]
    if not isinstance(scans, list) or not scans or not all(isinstance(scan, str) for scan in scans):
        raise InputError("'scans' must be a non-empty list of scan file paths", key=key)
    stems: dict[str, str] = {}
    for scan in scans:
        stem = Path(scan).stem
        if stem in stems:
            raise InputError(f"{scan} and {stems[stem]} have the same stem {stem!r}; ids must be unique", key=key)
        stems[stem] = scan
    base = {k: v for k, v in entry.items() if k != "scans"}
    return [Instance(stem, {**base, "scan": scan}) for stem, scan in stems.items()]


# ------------------------------------------------------------------------------------------ query suites


def suite_size(entry: Mapping[str, Any]) -> tuple[int, int]:
    """(queries, query_seed) of a suite entry, checked."""
    name = str(entry["name"])
    queries, seed = entry.get("queries"), entry.get("query_seed", 0)
    if isinstance(queries, bool) or not isinstance(queries, int) or queries < 1:
        raise InputError(f"'queries' must be a positive integer, not {queries!r}", key=f"maps.{name}.queries")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"'query_seed' must be a non-negative integer, not {seed!r}", key=f"maps.{name}.query_seed")
    return queries, seed


def query_suite(entry: dict[str, Any], base_dir: Path, check: InstanceCheck | None = None) -> list[Instance]:
    name = str(entry["name"])
    queries, seed = suite_size(entry)
    base = {k: v for k, v in entry.items() if k not in SUITE_KEYS}
    if is_log_entry(entry):
        build = _log_suite
        if "scan" in entry:
            raise InputError("give 'scan:' (one instance) or 'queries:' (a suite), not both", key=f"maps.{name}.scan")
        if entry.get("holdout", "pass") != "pass":
            raise InputError("a suite holds out each query's whole pass: 'holdout' must be pass", key=f"maps.{name}")
        base["holdout"] = "pass"
    elif name == "artificial":
        build = _artificial_suite
        if "query" in entry:
            raise InputError("give 'query:' (one instance) or 'queries:' (a suite), not both", key=f"maps.{name}.query")
    else:
        raise InputError(
            "'queries:' makes a suite of a built-in map (real, artificial, a registered dataset) or of a 'log:' entry; "
            "a file map takes 'scans: [file, ...]'",
            key=f"maps.{name}.queries",
        )
    source_digest, resolve = _source(base, base_dir)
    # A checked suite is cached apart (its key names the check); an unchecked one keeps its key of before.
    parts = (SUITE_VERSION, source_digest, json.dumps(entry, sort_keys=True)) + (() if check is None else (check.key,))
    path = cache_dir() / f"suite-{content_hash(*parts)}.json"
    cached = _read_suite(path)
    if cached is None:
        built = build(base, resolve, queries, seed, base_dir, check)
        cached = [(instance.id, instance.entry) for instance in built]
        with atomic_path(path) as temporary:
            Path(temporary).write_text(json.dumps({"version": SUITE_VERSION, "instances": cached}, indent=1))
    return [Instance(identifier, instance_entry) for identifier, instance_entry in cached]


def is_log_entry(entry: Mapping[str, Any]) -> bool:
    """Whether the entry's instances are drawn from a log's scans: a `log:` or `bag:` entry, `real` or a dataset."""
    from slambench.maps.datasets import DATASETS

    return "log" in entry or "bag" in entry or entry.get("name") == "real" or entry.get("name") in DATASETS


def _source(base: dict[str, Any], base_dir: Path) -> tuple[str, Any]:
    """The digest of what the suite is drawn from (for its cache key) and the resolved options."""
    from slambench.maps import killian, scene
    from slambench.maps.base import COMMON_OPTIONS

    if "bag" in base:  # a bag's scans are a log's (maps.bags reads them into the same PoseGraph)
        from slambench.maps import bags

        name = str(base["name"])
        resolved, raw = bags.resolve_bag_options(
            name, {k: v for k, v in base.items() if k not in COMMON_OPTIONS}, base_dir
        )
        return raw.digest, (resolved, raw)
    if is_log_entry(base):
        resolved, raw = killian.log_source(base, base_dir)
        return raw.digest, (resolved, raw)
    resolved = scene._resolve_options({k: v for k, v in base.items() if k not in COMMON_OPTIONS})
    return scene.GENERATOR_VERSION, resolved


def _read_suite(path: Path) -> list[tuple[str, dict[str, Any]]] | None:
    try:
        data = json.loads(path.read_text())
        if data["version"] != SUITE_VERSION:
            return None
        return [(str(identifier), dict(entry)) for identifier, entry in data["instances"]]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def capacity(entry: Mapping[str, Any], base_dir: str | Path = ".") -> int | None:
    """The largest `queries` the rule can give for this entry (its options), or None when unbounded (artificial).

    The usable candidates of a log are counted once and cached on disk beside its suites.
    """

    base = {k: v for k, v in without_truth_mode(entry).items() if k not in SUITE_KEYS}
    if not is_log_entry(base):
        return None
    base["holdout"] = "pass"
    source_digest, (resolved, raw) = _source(base, Path(base_dir))
    path = cache_dir() / f"capacity-{content_hash(SUITE_VERSION, source_digest, json.dumps(base, sort_keys=True))}.json"
    try:
        return int(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):
        pass
    graph = raw.graph()
    candidates = query_candidates(graph.scans, resolved["query_range"])
    count = sum(usable_regional_map(graph, {**resolved, "scan": int(i)}) is not None for i in candidates)
    with atomic_path(path) as temporary:
        Path(temporary).write_text(str(count))
    return count


def _seeded(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, SUITE_STREAM]))


def _log_suite(
    base: dict[str, Any], resolve: Any, queries: int, seed: int, base_dir: Path, check: InstanceCheck | None = None
) -> list[Instance]:
    from slambench.maps import killian
    from slambench.store.cache import save_arrays_atomically

    resolved, raw = resolve
    name = str(base["name"])
    graph = raw.graph()
    candidates = query_candidates(graph.scans, resolved["query_range"])
    chosen: dict[int, dict[str, np.ndarray]] = {}
    refused = 0
    for index in _seeded(seed).permutation(candidates):
        options = {**resolved, "scan": int(index), "holdout": "pass"}
        arrays = usable_regional_map(graph, options)
        if arrays is not None:
            # The instance's own load then finds its map in the cache.
            save_arrays_atomically(killian.map_cache_path(options, raw), **arrays)
            if check is not None and not check({**base, "scan": int(index)}, base_dir):
                refused += 1
                continue
            chosen[int(index)] = arrays
            if len(chosen) == queries:
                break
    if len(chosen) < queries:
        checked = f", {refused} usable ones refused by truth: checked" if check is not None else ""
        raise InputError(
            f"asked for {queries} queries, but the rule finds only {len(chosen)} usable query scans "
            f"in {Path(raw.label).name} (of {len(candidates)} candidates{checked})",
            key=f"maps.{name}.queries",
        )
    return [Instance(f"scan-{index}", {**base, "scan": index}) for index in sorted(chosen)]


def query_candidates(scans: Any, query_range: float) -> np.ndarray:
    """Step 1 of the rule: scans with enough returns, each at least SPACING_M from every earlier one."""
    ranges = scans.ranges
    returns = np.isfinite(ranges) & (ranges < scans.max_range[:, None]) & (ranges <= query_range) & (ranges > 0.0)
    enough = np.flatnonzero(returns.sum(axis=1) >= MIN_QUERY_POINTS)
    kept: list[int] = []
    kept_xy = np.empty((len(enough), 2))
    for index in enough:
        xy = scans.pose[index, :2]
        if kept and np.min(np.hypot(*(kept_xy[: len(kept)] - xy).T)) < SPACING_M:
            continue
        kept_xy[len(kept)] = xy
        kept.append(int(index))
    return np.array(kept, dtype=np.int64)


def usable_regional_map(graph: Any, options: dict[str, Any]) -> dict[str, np.ndarray] | None:
    """Step 3 of the rule: the candidate's regional map when it is usable, else None."""
    from slambench.maps import killian

    try:
        arrays = killian.regional_map(
            graph, options["scan"], options["region"], options["exclude"], options["query_range"], "pass"
        )
    except InputError:
        return None  # no other scan sees its surroundings
    if len(arrays["map_points"]) < MIN_MAP_POINTS:
        return None
    world = transform_points(arrays["truth"], arrays["scan_points"])[0]
    from scipy.spatial import cKDTree  # imported on use: scipy is slow to import (`slambench status`)

    distances, _ = cKDTree(arrays["map_points"]).query(world, distance_upper_bound=COVERAGE_M)
    return arrays if np.mean(np.isfinite(distances)) >= MIN_COVERAGE else None


def _artificial_suite(
    base: dict[str, Any], resolved: Any, queries: int, seed: int, base_dir: Path, check: Any = None
) -> list[Instance]:
    poses = free_space_poses(resolved, queries, seed)
    # Two digits at least, never more for a larger suite: q07 is q07 whatever N.
    return [Instance(f"q{n:02d}", {**base, "query": [float(v) for v in pose]}) for n, pose in enumerate(poses)]


def free_space_poses(options: dict[str, Any], count: int, seed: int) -> np.ndarray:
    """The first `count` poses of the artificial rule (module docstring), (count, 3)."""
    from slambench.maps import scene as scenes

    scene = scenes.generate_scene(options["seed"], options["spacing"])
    rng = _seeded(seed)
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
