"""Reference seconds against load: the same small grid run idle and under load, in CPU and in reference seconds.

Run: .venv/bin/python bench/machine.py [--runs 20]

The grid (pso and de on the artificial map's local and global problems, one instance, `--runs` seeds, 3900
evaluations) is run twice with `--workers 1` pinned to CPU 0 (taskset): once alone, once with a competing busy
loop pinned to the same CPU, then to the other CPU as well, at the same priority (the shared machine of a
cluster). Each folder is reported with and without `--per-reference-second`; printed: the median search CPU of
each cell, its ratio loaded / idle in CPU seconds and in reference seconds, and the calibrations. No timing is
asserted anywhere; the ratios are what `slambench report --per-reference-second` corrects and what it cannot.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GRID = """name: machine-bench
seeds: {runs}
budget: 3900
population: 30
objective: field
maps: [artificial]
problems: [local, global]
algorithms: [pso, de]
optimum: false
"""


def busy(stop_at: float) -> None:
    while time.monotonic() < stop_at:
        sum(i * i for i in range(10_000))


def run(grid: Path, out: Path, load: list[int]) -> float:
    """Run the grid pinned to CPU 0 with busy loops pinned to `load`; wall seconds."""
    stop_at = time.monotonic() + 3600
    competitors = []
    for cpu in load:
        process = multiprocessing.Process(target=busy, args=(stop_at,))
        process.start()
        os.sched_setaffinity(process.pid, {cpu})
        competitors.append(process)
    started = time.monotonic()
    try:
        command = ["taskset", "-c", "0", sys.executable, "-m", "slambench.cli", "run", str(grid), "--out", str(out)]
        subprocess.run([*command, "--workers", "1"], check=True, capture_output=True)
    finally:
        for process in competitors:
            process.terminate()
            process.join()
    return time.monotonic() - started


def medians(folder: Path, per_reference_second: bool) -> dict[tuple[str, str, str], float]:
    from slambench.analysis.tables import build_report

    summary = build_report(folder, per_reference_second=per_reference_second).summary
    return {(row.map, row.problem, row.algorithm): row.cpu_median_s for row in summary.itertuples()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=20)
    args = parser.parse_args()
    import pandas as pd

    with tempfile.TemporaryDirectory() as scratch:
        grid = Path(scratch) / "grid.yaml"
        grid.write_text(GRID.format(runs=args.runs))
        conditions = {"idle": [], "same CPU busy": [0], "both CPUs busy": [0, 1]}
        folders = {}
        for name, load in conditions.items():
            folders[name] = Path(scratch) / name.replace(" ", "-")
            wall = run(grid, folders[name], load)
            calibration = pd.read_parquet(folders[name] / "runs", columns=["machine_calibration_s"])
            print(f"{name}: {wall:.1f} s wall; calibration {calibration['machine_calibration_s'].median():.4f} s")
        idle = {kind: medians(folders["idle"], kind) for kind in (False, True)}
        for name in list(conditions)[1:]:
            for kind, unit in ((False, "CPU s"), (True, "ref. s")):
                loaded = medians(folders[name], kind)
                cells = ", ".join(f"{'/'.join(key)} {loaded[key] / idle[kind][key]:.2f}" for key in sorted(idle[kind]))
                print(f"{name}, median {unit} loaded / idle: {cells}")


if __name__ == "__main__":
    main()
