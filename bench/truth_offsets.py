"""The truth check's offsets measured over the logs' instances (answers.truth).

For Killian (`real`) and each registered dataset found locally (SLAMBENCH_DATA=DIR or the download cache), the suite of
min(capacity, --queries) instances in log mode (the rule's instances, none skipped) is checked: each instance's
reference pose, its offset from the log's pose, whether it lies on the small box's boundary. Prints one row per
instance (CSV to --out) and per log: instances, refused under the rule's bounds, median and 95th percentile offset.

    SLAMBENCH_DATA=DIR nice .venv/bin/python bench/truth_offsets.py --queries 30
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time

import numpy as np

from slambench.answers.truth import MAX_OFFSET_M, MAX_OFFSET_RAD, check_instance
from slambench.maps.datasets import DATASETS, local_path
from slambench.maps.suites import capacity, instances


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--queries", type=int, default=30)
    parser.add_argument("--out", default="truth_offsets.csv")
    parser.add_argument("--logs", nargs="*", default=["real", *DATASETS])
    args = parser.parse_args()
    with open(args.out, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["log", "instance", "offset_m", "offset_deg", "on_boundary", "certified", "seconds"])
        for name in args.logs:
            if name != "real" and local_path(name) is None:
                print(f"{name}: not local, skipped", file=sys.stderr)
                continue
            largest = capacity({"name": name})
            entry = {"name": name, "queries": min(largest, args.queries), "truth": "log"}
            rows = []
            for instance in instances(entry):
                started = time.perf_counter()
                check = check_instance(instance.entry)
                seconds = time.perf_counter() - started
                row = [name, instance.id, check.offset_m, math.degrees(check.offset_rad)]
                writer.writerow([*row, check.on_boundary, check.certified, round(seconds, 2)])
                handle.flush()
                rows.append(check)
            offsets_m = np.array([c.offset_m for c in rows])
            offsets_deg = np.degrees([c.offset_rad for c in rows])
            refused = sum(c.refused for c in rows)
            boundary = sum(c.on_boundary for c in rows)
            print(
                f"{name}: {len(rows)} instances (of {largest} usable), refused {refused} ({boundary} on the boundary); "
                f"offset median {np.median(offsets_m):.3f} m / {np.median(offsets_deg):.2f} deg, "
                f"95th percentile {np.percentile(offsets_m, 95):.3f} m / {np.percentile(offsets_deg, 95):.2f} deg "
                f"(bounds {MAX_OFFSET_M} m / {math.degrees(MAX_OFFSET_RAD):.1f} deg)",
                flush=True,
            )


if __name__ == "__main__":
    main()
