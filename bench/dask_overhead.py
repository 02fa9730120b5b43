"""The cost of Dask per run: a 2000-run grid of short runs on `--scheduler local:2` against the local pool.

    .venv/bin/python bench/dask_overhead.py [--repeat R] [--batch N ...]      (3 repetitions; Dask batches of MAX_BATCH)

The grid is configs/smoke.yaml widened to 2000 runs (the five methods, both problems, 200 seeds; 5
generations of 10): runs of a few milliseconds, so that what is measured is the engine, not the search.
A fresh disk cache is filled first (one run). Then, R times in alternating order, the whole command as a
new process, `--quiet`, into a new folder: `--workers 2` (the pool) and `--scheduler local:2` (Dask: starting
its LocalCluster included), plus, separately, the start and stop of a LocalCluster of 2 processes alone.
Overhead per run = (median Dask - median pool) / runs, with and without the cluster's start. The machine's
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
        from slambench.executors import dask

        dask.MAX_BATCH = args.driver
        sys.argv = ["slambench", *rest]
        from slambench.cli import entry_point

        entry_point()
        return

    with tempfile.TemporaryDirectory(prefix="slambench-dask-bench-") as scratch:
        os.environ["SLAMBENCH_CACHE"] = str(Path(scratch) / "cache")
        config = Path(scratch) / "grid.yaml"
        config.write_text(yaml.safe_dump(GRID, sort_keys=False))
        runs = 200 * 2 * 5
        warm = Path(scratch) / "warm.yaml"
        warm.write_text(yaml.safe_dump({**GRID, "seeds": 1}, sort_keys=False))
        command(["--workers", "1"], warm, Path(scratch) / "warm")  # the field built, the kernels cached
        from slambench.executors.dask import MAX_BATCH

        variants = {
            "pool (--workers 2)": ["--workers", "2"],
            f"dask local:2, batch {MAX_BATCH}": ["--scheduler", "local:2"],
        }
        for size in args.batch:
            variants[f"dask local:2, batch {size}"] = ["--scheduler", "local:2", f"--batch={size}"]
        print(f"{runs} runs, {args.repeat} repetitions; load average {load_average()}; {os.cpu_count()} CPUs")
        seconds: dict[str, list[float]] = {name: [] for name in variants}
        cluster: list[float] = []
        for repetition in range(args.repeat):
            names = list(variants) if repetition % 2 == 0 else list(reversed(variants))
            for name in names:
                out = Path(scratch) / f"out-{len(os.listdir(scratch))}"
                seconds[name].append(command(variants[name], config, out))
            cluster.append(cluster_start_stop())
        print(f"load average {load_average()}")
        pool = statistics.median(seconds["pool (--workers 2)"])
        start = statistics.median(cluster)
        print(f"LocalCluster(2) start + stop alone: median {start:.2f} s")
        for name, values in seconds.items():
            line = f"{name:28s} median {statistics.median(values):6.2f} s  ({', '.join(f'{v:.2f}' for v in values)})"
            if name != "pool (--workers 2)":
                extra = statistics.median(values) - pool
                line += f"; Dask overhead {1000 * extra / runs:.2f} ms/run, {1000 * (extra - start) / runs:.2f} ms/run"
                line += " without the cluster's start"
            print(line)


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
