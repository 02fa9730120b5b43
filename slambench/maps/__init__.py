"""Map sources behind one registry: a map entry (a name, or a mapping with options) -> MapData.

A map entry is what a grid file's `maps:` list and `slambench.load_problem` accept:
- a built-in name: "artificial", "real", or a registered dataset ("intel", "aces", ...: maps.datasets, a
  corrected CARMEN log found in $SLAMBENCH_DATA or downloaded, with the options of `real`);
- a mapping {name: NAME, ...options}: options of a built-in source (e.g. {name: real, scan: 1200}),
  or files ({name: LABEL, map: PATH, scan: PATH}) read by `maps.files` (a ROS map_server YAML as the map
  is read by `maps.ros`), or a CARMEN log ({name: LABEL, log: PATH, scan: INDEX}, gzip-compressed or not) read
  by `maps.carmen` and `maps.logs`, or a ROS bag ({name: LABEL, bag: PATH, scan_topic: ..., pose_topic: ...}) read by
  `maps.bags`;
- `queries: N` (a built-in map or a log) or `scans: [PATH, ...]` (a file map) make an entry a suite of
  instances (`maps.suites`), each loaded as an entry of its own;
- common options for every source: `box` (the global search box, {x: [lo, hi], y: [lo, hi],
  alpha: [lo, hi]}), `local_box` (the local box, same form), `start` ([x, y, alpha], the centre
  of the local box), `prior` (`drawn`, the default: the local box is centred on a start drawn by the rule of
  maps.priors; `truth`: centred on the truth, the paper's boxes) and `prior_seed` (the rule's seed, default 0).
`maps.entries` parses an entry once into its typed model (`parse_entry`); everything else reads the model.

The maps layer owns the map sources (scene, laser, logs, files, ROS maps) and the suites and their rule.
May import: store (the disk cache, atomic writes) and the shared leaves (slambench.geometry, slambench.errors).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.maps.base import _SOURCES, COMMON_OPTIONS, MapData, MapSource, parse_box, register_source
from slambench.maps.entries import MapEntry, _load_builtin_sources, parse_entry
from slambench.maps.priors import prior_seed, prior_source
from slambench.maps.sequences import SequenceData, load_window

__all__ = [
    "COMMON_OPTIONS",
    "MapData",
    "MapEntry",
    "MapSource",
    "builtin_maps",
    "load_map",
    "load_sequence",
    "parse_box",
    "parse_entry",
    "register_source",
]


def builtin_maps() -> dict[str, str]:
    """Names and one-line descriptions of the built-in maps."""
    _load_builtin_sources()
    return {name: source.description for name, source in sorted(_SOURCES.items())}


def load_map(entry: str | Mapping[str, Any] | MapEntry, base_dir: str | Path = ".") -> MapData:
    """Build the MapData of a map entry; relative file paths are resolved against `base_dir`."""
    parsed = parse_entry(entry)
    if parsed.is_sequence:
        raise InputError(
            "an entry with 'sequences:' or 'sequence:' is a window of a log's stream: load it with "
            "slambench.maps.load_sequence (the problems tracking and kidnapped)",
            key=f"maps.{parsed.name}",
        )
    if parsed.is_suite:
        raise InputError(
            "an entry with 'queries:' or 'scans:' is a suite: load one of its instances (slambench.maps.suites)",
            key=f"maps.{parsed.name}",
        )
    return _with_common_options(parsed.build(Path(base_dir)), parsed)


def load_sequence(entry: Mapping[str, Any] | MapEntry, base_dir: str | Path = ".") -> SequenceData:
    """The window of a sequence instance's entry ({name, ..., sequence: START, length_m}: maps.sequences)."""
    return load_window(parse_entry(entry), Path(base_dir))


def _with_common_options(data: MapData, entry: MapEntry) -> MapData:
    changes: dict[str, Any] = {"name": entry.name}
    if entry.box is not None:
        changes["global_box"] = parse_box(entry.box, "box")
    if entry.local_box is not None:
        changes["local_box"] = parse_box(entry.local_box, "local_box")
    if entry.start is not None:
        start = np.asarray(entry.start, dtype=float)
        if start.shape != (3,) or not np.all(np.isfinite(start)):
            raise InputError("'start' must be three finite numbers [x, y, alpha]", key="maps.start")
        changes["start"] = start
    changes["prior"] = prior_source(entry.entry)
    changes["prior_seed"] = prior_seed(entry.entry)
    return replace(data, **changes)
