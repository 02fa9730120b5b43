"""The text of `slambench maps`: each built-in map, the suites it gives and its truth mode.

Kept apart from the pictures (report.maps) so that listing the maps does not load matplotlib.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

from slambench.maps import builtin_maps, parse_entry
from slambench.maps.datasets import DATASETS, local_path
from slambench.maps.suites import capacity


def map_listing(*, truth: bool = False) -> Iterator[str]:
    """Lines naming each built-in map, its suite's size and, with `truth`, what the truth check refuses."""
    described = builtin_maps()
    width = max(12, *map(len, described))
    for name, description in described.items():
        yield f"{name:{width}s} {description}"
        local = name not in DATASETS or local_path(name) is not None
        if not local:
            size = f"not local (`slambench data fetch {name}`, or SLAMBENCH_DATA=DIR)"
        else:
            largest = capacity({"name": name})
            size = "any N (seeded free-space poses)" if largest is None else f"N up to {largest} (usable query scans)"
        yield f"{'':{width}s} suite {{name: {name}, queries: N, query_seed: S}}: {size}"
        mode = parse_entry(name).truth_mode
        if mode is not None and local:
            counts = truth_counts(name) if truth else "`slambench maps --truth` counts its refusals"
            yield f"{'':{width}s} truth: {mode} by default; {counts}"


def truth_counts(name: str) -> str:
    """What the truth check finds over a log's usable query scans (a bnb solve each, cached)."""
    from slambench.answers.truth import log_truth

    found = log_truth({"name": name})
    return (
        f"{found.checked} usable query scans checked, {found.refused} refused (a checked suite skips them), "
        f"median offset {found.median_offset_m:.3f} m / {math.degrees(found.median_offset_rad):.2f} deg"
    )
