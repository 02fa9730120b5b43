"""Preparing many problems before a grid: the parent alone, serially, against the pool's workers.

    .venv/bin/python bench/prepare.py [--maps N] [--repeat R]      (40 file maps, 3 repetitions)

Writes N file maps (a 40 x 40 m floor of random walls, about 4000 points each, and a scan from a pose
inside it) and a grid of N map entries x 2 problems x 1 short run (pso, 2 generations of 10) on the field
objective, so that the grid's time is its preparation: every distance field built from a cold disk cache
(a fresh SLAMBENCH_CACHE each time). Then, R times in alternating order, `slambench run --workers 2 --quiet`
as a new process, with executors.pool.PRELOAD_KEYS set to N x 2 (every pair loaded by the parent before
forking) and to its default (beyond it, the workers prepare the pairs in parallel).
The load average is printed before and after: the machine may be shared.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--maps", type=int, default=40)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--driver", type=int, help=argparse.SUPPRESS)  # as a process: the CLI with PRELOAD_KEYS set
    args, rest = parser.parse_known_args()
    if args.driver is not None:
        from slambench.engine.executors import pool

        pool.PRELOAD_KEYS = args.driver
        sys.argv = ["slambench", *rest]
        from slambench.cli import entry_point

        entry_point()
        return

    from slambench.engine.executors.pool import PRELOAD_KEYS

    with tempfile.TemporaryDirectory(prefix="slambench-prepare-bench-") as scratch:
        config = write_grid(Path(scratch), args.maps)
        variants = {"parent preloads all": 2 * args.maps, f"PRELOAD_KEYS = {PRELOAD_KEYS} (default)": PRELOAD_KEYS}
        print(f"{args.maps} file maps x 2 problems, {args.repeat} repetitions; load average {load_average()}")
        seconds: dict[str, list[float]] = {name: [] for name in variants}
        for repetition in range(args.repeat):
            names = list(variants) if repetition % 2 == 0 else list(reversed(variants))
            for name in names:
                trial = Path(scratch) / f"trial-{repetition}-{len(seconds[name])}-{variants[name]}"
                seconds[name].append(timed_run(config, trial, variants[name]))
        print(f"load average {load_average()}")
        for name, values in seconds.items():
            print(f"{name:30s} median {statistics.median(values):6.2f} s  ({', '.join(f'{v:.2f}' for v in values)})")


def write_grid(folder: Path, count: int) -> Path:
    rng = np.random.default_rng(0)
    entries = []
    for index in range(count):
        starts = rng.uniform(0, 40, (80, 2))
        ends = starts + rng.uniform(-6, 6, (80, 2))
        t = np.linspace(0, 1, 50)[:, None, None]
        walls = (starts + t * (ends - starts)).reshape(-1, 2)
        pose = np.array([20.0, 20.0, 0.3])
        near = walls[np.linalg.norm(walls - pose[:2], axis=1) < 15][::4]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        scan = (near - pose[:2]) @ np.array([[c, -s], [s, c]])
        np.savetxt(folder / f"map{index}.txt", walls, delimiter=", ")
        lines = [f"{pose[0]}, {pose[1]}, {pose[2]}", str(len(scan))] + [f"{x!r}, {y!r}" for x, y in scan.tolist()]
        (folder / f"scan{index}.txt").write_text("\n".join(lines) + "\n")
        entries.append({"name": f"m{index}", "map": f"map{index}.txt", "scan": f"scan{index}.txt"})
    grid = {
        "name": "prepare-bench",
        "seeds": 1,
        "generations": 2,
        "population": 10,
        "objective": "field",
        "maps": entries,
        "problems": ["local", "global"],
        "algorithms": ["pso"],
    }
    path = folder / "grid.yaml"
    path.write_text(yaml.safe_dump(grid, sort_keys=False))
    return path


def timed_run(config: Path, trial: Path, preload: int) -> float:
    env = {**os.environ, "SLAMBENCH_CACHE": str(trial / "cache")}  # cold: every field is built
    command = [sys.executable, __file__, f"--driver={preload}", "run", str(config), "--out", str(trial / "out")]
    started = time.perf_counter()
    subprocess.run([*command, "--workers", "2", "--quiet"], check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def load_average() -> str:
    return ", ".join(f"{value:.2f}" for value in os.getloadavg())


if __name__ == "__main__":
    main()
