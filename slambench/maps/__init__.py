"""Map sources behind one registry: a map entry (a name, or a mapping with options) -> MapData.

A map entry is what a grid file's `maps:` list and `slambench.load_problem` accept:
- a built-in name: "artificial", "real", or a registered dataset ("intel", "aces", ...: maps.datasets, a
  corrected CARMEN log found in $SLAMBENCH_DATA or downloaded, with the options of `real`);
- a mapping {name: NAME, ...options}: options of a built-in source (e.g. {name: real, scan: 1200}),
  or files ({name: LABEL, map: PATH, scan: PATH}) read by `maps.files` (a ROS map_server YAML as the map
  is read by `maps.ros`), or a CARMEN log ({name: LABEL, log: PATH, scan: INDEX}, gzip-compressed or not) read
  by `maps.killian`, or a ROS bag ({name: LABEL, bag: PATH, scan_topic: ..., pose_topic: ...}) read by
  `maps.bags`;
- `queries: N` (a built-in map or a log) or `scans: [PATH, ...]` (a file map) make an entry a suite of
  instances (`maps.suites`), each loaded as an entry of its own;
- common options for every source: `box` (the global search box, {x: [lo, hi], y: [lo, hi],
  alpha: [lo, hi]}), `local_box` (the local box, same form) and `start` ([x, y, alpha], the centre
  of the local box when it should not be the ground truth).

The maps layer owns the map sources (scene, laser, logs, files, ROS maps) and the suites and their rule.
May import: store (the disk cache, atomic writes) and the shared leaves (slambench.geometry, slambench.errors).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.maps.base import _SOURCES, COMMON_OPTIONS, MapData, MapSource, parse_box, register_source

__all__ = [
    "COMMON_OPTIONS",
    "MapData",
    "MapSource",
    "builtin_maps",
    "load_map",
    "normalise_entry",
    "parse_box",
    "register_source",
    "source_version",
]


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
    from slambench.maps.suites import without_truth_mode

    _load_builtin_sources()
    entry = without_truth_mode(normalise_entry(entry))  # a log's `truth: log|checked` is the engine's, not the map's
    name = str(entry["name"])
    options = {k: v for k, v in entry.items() if k not in COMMON_OPTIONS}
    if "queries" in options or "scans" in options:
        raise InputError(
            "an entry with 'queries:' or 'scans:' is a suite: load one of its instances (slambench.maps.suites)",
            key=f"maps.{name}",
        )
    if "bag" in options:  # before `map:`, which a bag entry may give (its map_server map)
        from slambench.maps import bags

        data = bags.bag_map(name, options, Path(base_dir))
    elif "map" in options:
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


def _load_builtin_sources() -> None:
    # Imported lazily so that `slambench --help` does not pay for the scene generator.
    from slambench.maps import killian, scene  # noqa: F401
