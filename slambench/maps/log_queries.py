"""The rule that picks a log's query scans: candidates spread along the trajectory, kept when their map is usable.

1. candidates: walking the log in time order, a scan is a candidate when it has at least MIN_QUERY_POINTS
   returns within the query range and its pose is at least SPACING_M from every earlier candidate (so the
   candidates spread along the trajectory, one per place);
2. the candidates are shuffled by the suite's seeded generator (maps.suites);
3. in that order a candidate becomes an instance when its map is usable: its regional map, built with
   `holdout: pass` (the query's whole pass through the region and its time neighbours left out, maps.logs),
   has at least MIN_MAP_POINTS points and a map point within COVERAGE_M of at least MIN_COVERAGE of the
   query's points at the truth (the other passes saw what the query sees, and the log's corrected poses agree
   there). Corridors, clutter and all other shapes stay in. The first N such candidates are the suite, listed
   by scan index; ids `scan-<index>`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.geometry import transform_points
from slambench.maps.carmen import PoseGraph, Scans
from slambench.maps.logs import regional_map

SPACING_M = 5.0
MIN_QUERY_POINTS = 60
MIN_MAP_POINTS = 200
COVERAGE_M = 0.3
MIN_COVERAGE = 0.7


def query_candidates(scans: Scans, query_range: float) -> np.ndarray:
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


def usable_regional_map(graph: PoseGraph, options: dict[str, Any]) -> dict[str, np.ndarray] | None:
    """Step 3 of the rule: the candidate's regional map when it is usable, else None."""
    try:
        arrays = regional_map(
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
