"""What every map source shares: MapData (a map and one query scan on it), the common entry options, and the
registry of built-in sources (register_source). Sources import this module, never the package's __init__, so the
package can import its sources lazily without an import circle."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError

COMMON_OPTIONS = ("name", "box", "local_box", "start", "prior", "prior_seed")


@dataclass(frozen=True)
class ReferenceScans:
    """The log's own scans that a map was made of: each one's laser position and its points, in the map's frame.

    What a matcher of one scan against other scans takes as its reference (Karto's list of localised range
    scans): `points` holds the scans' points one scan after another, `counts[i]` of them for scan i.
    """

    viewpoints: np.ndarray  # (n, 2) the laser's position of each scan
    points: np.ndarray  # (m, 2), m = counts.sum()
    counts: np.ndarray  # (n,)

    def __len__(self) -> int:
        return len(self.counts)

    def scan_points(self) -> list[np.ndarray]:
        """The points of each scan, in order."""
        return np.split(np.asarray(self.points, dtype=float), np.cumsum(self.counts)[:-1])


@dataclass(frozen=True)
class MapData:
    """A map and one query scan on it.

    map_points: (m, 2) world frame; scan_points: (k, 2) robot frame; truth: (3,) the scan's pose.
    global_box / local_box: (lower, upper) pairs of shape (3,) when the source or entry fixes them.
    field_reach: the reach the distance field is built for when the source knows its sensor's (the
    instances of a suite on one map then share one field); None: the scan's own reach.
    reference_scans: the log's scans the map points came from, for a map cut from a log; None otherwise.
    prior, prior_seed: where the local box comes from (maps.priors): `drawn` (centred on a start the rule draws
    from the truth and `prior_seed`, the default), `start` or `box` (the entry's own `start:` or `local_box:`), or
    `truth` (centred on the truth: the paper's boxes).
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
    reference_scans: ReferenceScans | None = None
    prior: str = "drawn"
    prior_seed: int = 0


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
