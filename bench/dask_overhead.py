"""The cost of Dask per run: a 2000-run grid of short runs on `--scheduler local:2` against the local pool.

    .venv/bin/python bench/dask_overhead.py [--repeat R] [--batch N ...]      (3 repetitions; Dask batches of MAX_BATCH)

The grid is configs/smoke.yaml widened to 2000 runs (the five methods, both problems, 200 seeds; 5
generations of 10): runs of a few milliseconds, so that what is measured is the engine, not the search.
A fresh disk cache is filled first (one run). Then, R times in alternating order, the whole command as a
new process, `--quiet`, into a new folder: `--workers 2` (the pool) and `--scheduler local:2` (Dask: starting
its LocalCluster included), plus, separately, the start and stop of a LocalCluster of 2 processes alone.
The same for a 400-run grid: a line through the two medians separates a fixed cost (Dask: starting the
cluster, the fresh workers importing and loading the problems) from a cost per run. The machine's
load average is printed before and after: on a shared machine the figures are only as quiet as it was.
(Not bench/dask.py: a script's folder comes first on sys.path, and that name would shadow the dask package.)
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

import yaml

ROOT = Path(__file__).resolve().parents[1]
RUNS_PER_SEED = 2 * 5
SMALL_SEEDS = 40  # 400 runs: with the 2000-run grid, separates a fixed cost from a cost per run
GRID = {
    "name": "dask-bench",
    "seeds": 200,
    "generations": 5,
    "population": 10,
    "objective": "field",
    "maps": ["artificial"],
    "problems": ["local", "global"],
    "algorithms": ["icp", "sga", "pso", "qiga", "gaqpr"],
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--batch", type=int, nargs="*", default=[], help="also Dask with these batch sizes")
    parser.add_argument("--driver", type=int, help=argparse.SUPPRESS)  # as a process: the CLI with MAX_BATCH set
    args, rest = parser.parse_known_args()
    if args.driver is not None:
        from slambench.engine.executors import dask

        dask.MAX_BATCH = args.driver
        sys.argv = ["slambench", *rest]
        from slambench.cli import entry_point

        entry_point()
        return

    with tempfile.TemporaryDirectory(prefix="slambench-dask-bench-") as scratch:
        os.environ["SLAMBENCH_CACHE"] = str(Path(scratch) / "cache")
        configs = {}
        for seeds in (SMALL_SEEDS, GRID["seeds"]):
            configs[seeds] = Path(scratch) / f"grid-{seeds}.yaml"
            configs[seeds].write_text(yaml.safe_dump({**GRID, "seeds": seeds}, sort_keys=False))
        warm = Path(scratch) / "warm.yaml"
        warm.write_text(yaml.safe_dump({**GRID, "seeds": 1}, sort_keys=False))
        command(["--workers", "1"], warm, Path(scratch) / "warm")  # the field built, the kernels cached
        from slambench.engine.executors.dask import MAX_BATCH

        variants = {
            "pool (--workers 2)": ["--workers", "2"],
            f"dask local:2, batch {MAX_BATCH}": ["--scheduler", "local:2"],
        }
        for size in args.batch:
            variants[f"dask local:2, batch {size}"] = ["--scheduler", "local:2", f"--batch={size}"]
        print(f"{RUNS_PER_SEED * SMALL_SEEDS} and {RUNS_PER_SEED * GRID['seeds']} runs, {args.repeat} repetitions;"
              f" load average {load_average()}; {os.cpu_count()} CPUs")  # fmt: skip
        seconds = {(name, seeds): [] for name in variants for seeds in configs}
        cluster: list[float] = []
        for repetition in range(args.repeat):
            keys = list(seconds) if repetition % 2 == 0 else list(reversed(seconds))
            for name, seeds in keys:
                out = Path(scratch) / f"out-{len(os.listdir(scratch))}"
                seconds[name, seeds].append(command(variants[name], configs[seeds], out))
            cluster.append(cluster_start_stop())
        print(f"load average {load_average()}")
        print(f"LocalCluster(2) start + stop alone, as a new process: median {statistics.median(cluster):.2f} s")
        fits = {}
        for name in variants:
            small, large = (statistics.median(seconds[name, seeds]) for seeds in configs)
            per_run = (large - small) / (RUNS_PER_SEED * (GRID["seeds"] - SMALL_SEEDS))
            fits[name] = (small - per_run * RUNS_PER_SEED * SMALL_SEEDS, per_run)
            times = "; ".join(f"{RUNS_PER_SEED * seeds} runs {', '.join(f'{v:.2f}' for v in seconds[name, seeds])} s"
                              for seeds in configs)  # fmt: skip
            print(f"{name:26s} {times}")
            print(f"{'':26s} fixed {fits[name][0]:.2f} s + {1000 * per_run:.2f} ms/run (medians)")
        pool_fixed, pool_per_run = fits["pool (--workers 2)"]
        for name, (fixed, per_run) in fits.items():
            if name != "pool (--workers 2)":
                extra = 1000 * (per_run - pool_per_run)
                print(f"{name}: Dask costs {extra:+.2f} ms/run and {fixed - pool_fixed:+.2f} s once (cluster start,"
                      " workers importing and loading the problems) against the pool")  # fmt: skip


def command(options: list[str], config: Path, out: Path) -> float:
    batch = next((int(o.split("=")[1]) for o in options if o.startswith("--batch=")), None)
    options = [o for o in options if not o.startswith("--batch=")]
    if batch is None:
        prefix = [sys.executable, "-m", "slambench.cli"]
    else:
        prefix = [sys.executable, __file__, f"--driver={batch}"]
    started = time.perf_counter()
    subprocess.run(
        [*prefix, "run", str(config), "--out", str(out), "--quiet", *options], check=True, stdout=subprocess.DEVNULL
    )
    return time.perf_counter() - started


def cluster_start_stop() -> float:
    code = (
        "import logging, time; t = time.perf_counter(); from distributed import LocalCluster, Client\n"
        "c = LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=':0',"
        " silence_logs=logging.ERROR); k = Client(c); k.close(); c.close(); print(time.perf_counter() - t)"
    )
    started = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - started


def load_average() -> str:
    return ", ".join(f"{value:.2f}" for value in os.getloadavg())


if __name__ == "__main__":
    main()
