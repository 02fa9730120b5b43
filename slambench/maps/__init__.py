"""Map sources behind one registry: a map entry (a name, or a mapping with options) -> MapData.

A map entry is what a grid file's `maps:` list and `slambench.load_problem` accept:
- a built-in name: "artificial", "real";
- a mapping {name: NAME, ...options}: options of a built-in source (e.g. {name: real, scan: 1200}),
  or files ({name: LABEL, map: PATH, scan: PATH}) read by `maps.files` (a ROS map_server YAML as the map
  is read by `maps.ros`), or a CARMEN log ({name: LABEL, log: PATH, scan: INDEX}) read by `maps.killian`;
- `queries: N` (a built-in map or a log) or `scans: [PATH, ...]` (a file map) make an entry a suite of
  instances (`maps.suites`), each loaded as an entry of its own;
- common options for every source: `box` (the global search box, {x: [lo, hi], y: [lo, hi],
  alpha: [lo, hi]}), `local_box` (the local box, same form) and `start` ([x, y, alpha], the centre
  of the local box when it should not be the ground truth).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError

COMMON_OPTIONS = ("name", "box", "local_box", "start")


@dataclass(frozen=True)
class MapData:
    """A map and one query scan on it.

    map_points: (m, 2) world frame; scan_points: (k, 2) robot frame; truth: (3,) the scan's pose.
    global_box / local_box: (lower, upper) pairs of shape (3,) when the source or entry fixes them.
    field_reach: the reach the distance field is built for when the source knows its sensor's (the
    instances of a suite on one map then share one field); None: the scan's own reach.
    """

    name: str
    map_points: np.ndarray
    scan_points: np.ndarray
    truth: np.ndarray
    global_box: tuple[np.ndarray, np.ndarray] | None = None
    local_box: tuple[np.ndarray, np.ndarray] | None = None
    start: np.ndarray | None = None
    description: str = ""
    options: dict[str, Any] = field(default_factory=dict)
    field_reach: float | None = None


# A source builds MapData from its options (the entry less the common keys) and the folder that
# relative paths are resolved against.
MapSource = Callable[[dict[str, Any], Path], MapData]


@dataclass(frozen=True)
class _Source:
    build: MapSource
    description: str
    version: str  # the generator's behaviour version: part of every run id on this map


_SOURCES: dict[str, _Source] = {}


def register_source(name: str, description: str, *, version: str) -> Callable[[MapSource], MapSource]:
    """Register a built-in map source under `name`; a name registered twice is a programming error.

    `version` names the behaviour of the source's generator (its GENERATOR_VERSION): bump it whenever the
    same options could give another map, so that the runs on it get new ids (and cached maps are rebuilt).
    """

    def decorator(source: MapSource) -> MapSource:
        if name in _SOURCES:
            raise ValueError(f"map source {name!r} is already registered")
        _SOURCES[name] = _Source(source, description, version)
        return source

    return decorator


def builtin_maps() -> dict[str, str]:
    """Names and one-line descriptions of the built-in maps."""
    _load_builtin_sources()
    return {name: source.description for name, source in sorted(_SOURCES.items())}


def source_version(name: str) -> str | None:
    """The generator version of the built-in map source `name`, None when there is no such source."""
    _load_builtin_sources()
    source = _SOURCES.get(name)
    return None if source is None else source.version


def normalise_entry(entry: str | Mapping[str, Any]) -> dict[str, Any]:
    """A map entry as a plain dict with at least `name`."""
    if isinstance(entry, str):
        return {"name": entry}
    if isinstance(entry, Mapping):
        if "name" not in entry:
            raise InputError("a map entry needs a 'name'", key="maps")
        return dict(entry)
    raise InputError(f"a map entry is a name or a mapping, not {type(entry).__name__}", key="maps")


def load_map(entry: str | Mapping[str, Any], base_dir: str | Path = ".") -> MapData:
    """Build the MapData of a map entry; relative file paths are resolved against `base_dir`."""
    _load_builtin_sources()
    entry = normalise_entry(entry)
    name = str(entry["name"])
    options = {k: v for k, v in entry.items() if k not in COMMON_OPTIONS}
    if "queries" in options or "scans" in options:
        raise InputError(
            "an entry with 'queries:' or 'scans:' is a suite: load one of its instances (slambench.maps.suites)",
            key=f"maps.{name}",
        )
    if "map" in options:
        from slambench.maps import files

        data = files.load_file_map(name, options, Path(base_dir))
    elif "log" in options:
        from slambench.maps import killian

        data = killian.log_map(name, options, Path(base_dir))
    elif name in _SOURCES:
        data = _SOURCES[name].build(options, Path(base_dir))
    else:
        known = ", ".join(sorted(_SOURCES))
        raise InputError(
            f"unknown map {name!r}; built-in maps are {known}, or give files with 'map:' and 'scan:'",
            key="maps",
        )
    return _with_common_options(data, entry)


def _with_common_options(data: MapData, entry: dict[str, Any]) -> MapData:
    from dataclasses import replace

    changes: dict[str, Any] = {"name": str(entry["name"])}
    if "box" in entry:
        changes["global_box"] = parse_box(entry["box"], "box")
    if "local_box" in entry:
        changes["local_box"] = parse_box(entry["local_box"], "local_box")
    if "start" in entry:
        start = np.asarray(entry["start"], dtype=float)
        if start.shape != (3,) or not np.all(np.isfinite(start)):
            raise InputError("'start' must be three finite numbers [x, y, alpha]", key="maps.start")
        changes["start"] = start
    return replace(data, **changes)


def parse_box(box: Any, key: str) -> tuple[np.ndarray, np.ndarray]:
    """{x: [lo, hi], y: [lo, hi], alpha: [lo, hi]} -> (lower, upper)."""
    if not isinstance(box, Mapping) or set(box) != {"x", "y", "alpha"}:
        raise InputError("a box is a mapping with exactly the keys x, y and alpha", key=f"maps.{key}")
    try:
        bounds = np.array([[float(v) for v in box[axis]] for axis in ("x", "y", "alpha")])
    except (TypeError, ValueError):
        raise InputError("each box axis is a pair of numbers [low, high]", key=f"maps.{key}") from None
    if bounds.shape != (3, 2) or not np.all(np.isfinite(bounds)) or np.any(bounds[:, 0] >= bounds[:, 1]):
        raise InputError("each box axis is a pair of finite numbers with low < high", key=f"maps.{key}")
    return bounds[:, 0].copy(), bounds[:, 1].copy()


def _load_builtin_sources() -> None:
    # Imported lazily so that `slambench --help` does not pay for the scene generator.
    from slambench.maps import killian, scene  # noqa: F401
