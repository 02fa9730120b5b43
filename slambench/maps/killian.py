"""The built-in map `real`: a region of MIT Killian Court, from rtb-data's killian.g2o (or any g2o file, `file:`).

The file is a g2o pose graph with CARMEN laser lines (maps.carmen reads it); the map is a log's regional map
around one held-out scan (maps.logs), by default scan 1480 in a 20 x 20 m region.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Any

from slambench.maps.base import MapData, register_source
from slambench.maps.carmen import PoseGraph
from slambench.maps.logs import (
    GENERATOR_VERSION,
    REGIONAL_OPTIONS,
    SourceBytes,
    check_regional_options,
    file_bytes,
    file_path,
    parsed_graph,
    regional_map_data,
)
from slambench.maps.options import with_defaults
from slambench.store.cache import MemoryCache

EMBEDDED = "rtbdata:data/killian.g2o.zip"
# Scan 1480 stands where a side corridor crosses a main one: it sees both corridors both ways, door
# recesses and the crossing's corners (walls in every direction, 24 x 11 m of extent), the robot passed
# there on other occasions (221 other scans within reach), and its corrected pose is consistent with
# them: the minimum of E lies 5 mm and 0.23 degrees from it. Many other candidates were corridors,
# clutter, or had poses 10 to 20 cm off the other passes.
DEFAULT_OPTIONS: dict[str, Any] = {"file": EMBEDDED, "scan": 1480, **REGIONAL_OPTIONS}

# The package's archive, read once per process (its bytes' identity keeps their digest cached in maps.logs).
_EMBEDDED: MemoryCache[bytes] = MemoryCache(1, "embedded Killian log")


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


def resolve_options(options: dict[str, Any], base_dir: Path) -> tuple[dict[str, Any], SourceBytes]:
    """The `real` options with defaults filled in and checked, and the bytes of the file (for the cache key)."""
    resolved = with_defaults("real", options, DEFAULT_OPTIONS)
    if resolved["file"] == EMBEDDED:
        raw = SourceBytes(EMBEDDED, _embedded_bytes())
    else:
        path = file_path(resolved["file"], base_dir, "maps.real.file")
        raw = SourceBytes(str(path), file_bytes(path, "maps.real.file"))
        resolved["file"] = str(path)
    check_regional_options("real", resolved)
    return resolved, raw


def _embedded_bytes() -> bytes:
    package, _, name = EMBEDDED.partition(":")
    return _EMBEDDED.get_or_build(EMBEDDED, importlib.resources.files(package).joinpath(name).read_bytes)
