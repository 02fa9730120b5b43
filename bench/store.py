"""The results store at scale: folders of many runs written by the real writer, and the time of reading them.

    .venv/bin/python bench/store.py [--runs 4 20000] [--generations 5] [--folder DIR] [--keep] [--direct N]

For each size, a grid of that many runs (the artificial map, both problems, 5 algorithms, as many seeds as it
takes) is expanded with the real `expand`, and a synthetic run row (engine.one_run's own row builder: every
column of the real schema) and `--generations` generation rows per run are encoded in the worker's encoding
(store.encoding) and stored by the real writer, ResultsFolder.add_runs: one fsync'd file per table per run into
.pending/, compacted every runner.SEGMENT_EVERY_RUNS runs, as `slambench run` does (with --direct N, folders of
N runs or more skip the per-run files: each batch of 1000 runs is published as the segment the compaction would
write; the folder is the same, built in a fraction of the time).
Then it times, each as its own process as a user would run it: `slambench status` (the median of 3),
`slambench report`, `slambench plot --kind ecdf`, and `pd.read_parquet(folder / "runs")` (in this process).
Every figure is printed; nothing is asserted. The targets, on 2 cores: status of a 4-run folder <= 0.5 s and of
20,000 runs <= 2 s (the defaults measure both), report <= 20 s and reading the runs table <= 2 s at 20,000
runs; at 1,000,000 runs status <= 10 s, report <= 5 min.
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa

ROOT = Path(__file__).resolve().parents[1]
ALGORITHMS = ["pso", "de", "sga", "cmaes", "random"]


def build(folder: Path, runs: int, generations: int, direct: bool = False) -> float:
    """A results folder of `runs` synthetic runs through the real writer; the seconds it took."""
    from slambench.engine import runner
    from slambench.engine.grid import Grid
    from slambench.engine.identity import expand
    from slambench.engine.one_run import Generation, run_generations, run_row
    from slambench.store import schema
    from slambench.store.encoding import encode_run
    from slambench.store.folder import ResultsFolder
    from slambench.store.hitting import target_columns

    seeds = math.ceil(runs / (2 * len(ALGORITHMS)))
    grid = Grid.model_validate(
        {"name": "store-bench", "seeds": seeds, "generations": generations, "population": 10, "optimum": False,
         "maps": [{"name": "artificial"}], "problems": ["local", "global"], "algorithms": ALGORITHMS}
    )  # fmt: skip
    specs = expand(grid)[:runs]
    rng = np.random.default_rng(0)
    batch: list = []

    results = ResultsFolder(folder)

    def publish(batch: list) -> None:  # --direct: what the compaction writes, without the per-run files first
        if batch:
            table = pa.Table.from_pylist([row for row, _ in batch], schema=schema.RUN_SCHEMA)
            results.add_segment(table, pa.concat_tables([generations for _, generations in batch]))
            batch.clear()

    started = time.perf_counter()
    with results.lock():
        results.write_grid(grid.to_yaml())
        writer = results.add_runs(every_runs=runner.SEGMENT_EVERY_RUNS, every_s=runner.SEGMENT_EVERY_S)
        for spec in specs:
            errors = np.sort(rng.exponential(0.3, generations))[::-1]
            rows = [
                Generation(g + 1, 10 * (g + 1), e, e, 2 * e, e, e / 10, 0.01 * (g + 1), 0.005 * (g + 1), 1.0, 2.0, 0.1)
                for g, e in enumerate(errors.tolist())
            ]
            best = float(errors[-1])
            outcome = {"status": "ok", "message": "", "generations_run": generations, "best_error": best,
                       "exact_best_error": best, "truth_error": 0.0, "x": 1.0, "y": 2.0, "alpha": 0.1,
                       "translation_error_m": best, "rotation_error_rad": best / 10,
                       "success": bool(best <= 0.2 and best / 10 <= math.radians(2.0)),
                       "evaluations": 10 * generations, "elapsed_s": 0.01 * generations, "setup_s": 0.001,
                       "cpu_s": 0.005 * generations, "stop": "generations",
                       **target_columns(rows, spec_success(spec), None)}  # fmt: skip
            if direct:
                batch.append((run_row(spec, outcome), run_generations(spec, rows)))
                if len(batch) == runner.SEGMENT_EVERY_RUNS:
                    publish(batch)
                continue
            writer.add(encode_run(run_row(spec, outcome), run_generations(spec, rows)))
        writer.flush()
        publish(batch)
    return time.perf_counter() - started


def spec_success(spec):
    """The run's success thresholds as the worker judges them (engine.one_run)."""
    from slambench.store.targets import PoseTarget

    return PoseTarget(spec.success.translation_m, spec.success.rotation_deg)


def timed_command(*args: str, repeat: int = 1) -> str:
    """`slambench ARGS` as its own process: "wall s (CPU s CPU)", the CPU of the process and its children (on a
    shared machine the wall time is an upper bound, the CPU time what the command itself costs); the median of
    `repeat` processes."""
    walls, cpus = [], []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        completed = subprocess.run(
            [sys.executable, "-m", "slambench.cli", *args], capture_output=True, text=True, cwd=ROOT, env=os.environ
        )
        walls.append(time.perf_counter() - started)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append((after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime))
        if completed.returncode not in (0, 1):
            print(f"    {' '.join(args[:1])} failed ({completed.returncode}): {completed.stderr.strip()[-300:]}")
    return f"{statistics.median(walls):.2f} s ({statistics.median(cpus):.2f} s CPU)"


def read_runs_table(folder: Path) -> tuple[float, int]:
    import pandas as pd

    started = time.perf_counter()
    table = pd.read_parquet(folder / "runs")
    return time.perf_counter() - started, len(table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, nargs="+", default=[4, 20_000])
    parser.add_argument("--generations", type=int, default=5)
    parser.add_argument("--folder", type=Path, default=None, help="where the folders go [a temporary folder]")
    parser.add_argument("--keep", action="store_true", help="keep the folders")
    parser.add_argument(
        "--direct",
        type=int,
        default=None,
        metavar="N",
        help="from N runs on, write each batch of runs as a segment directly (no per-run files)",
    )
    parser.add_argument("--skip", nargs="*", default=[], choices=["status", "report", "ecdf", "read"])
    options = parser.parse_args()
    base = options.folder or Path(tempfile.mkdtemp(prefix="slambench-store-bench-"))
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; folders under {base}")
    print("| runs | generation rows | write | segments | status | report | plot --kind ecdf | read runs table |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|")
    for runs in options.runs:
        folder = base / f"runs-{runs}"
        shutil.rmtree(folder, ignore_errors=True)
        direct = options.direct is not None and runs >= options.direct
        write_s = build(folder, runs, options.generations, direct)
        from slambench.store.folder import ResultsFolder

        count = len(ResultsFolder(folder).segment_paths())
        status = timed_command("status", str(folder), repeat=3) if "status" not in options.skip else "-"
        report = timed_command("report", str(folder)) if "report" not in options.skip else "-"
        ecdf = timed_command("plot", str(folder), "--kind", "ecdf") if "ecdf" not in options.skip else "-"
        read, rows = read_runs_table(folder) if "read" not in options.skip else (math.nan, 0)
        print(
            f"| {runs:,} | {runs * options.generations:,} | {write_s:.0f} s{' (direct)' * direct} | {count} |"
            f" {status} | {report} | {ecdf} | {read:.2f} s ({rows:,} rows) |",
            flush=True,
        )
        if not options.keep:
            shutil.rmtree(folder, ignore_errors=True)
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
