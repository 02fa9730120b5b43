"""The engine's own cost: `slambench run CONFIG` against run_one in a loop over the same runs, per worker.

    .venv/bin/python bench/grid.py [CONFIG] [--workers N] [--repeat R]   (configs/paper.yaml, 2 workers, 3)

One disk cache (fresh, in a temporary folder) is filled first: building a distance field is a one-time
cost of a map, not of the engine. Then, R times, in rotating order so that a slow moment of a shared
machine does not land on one side only:
(a) warm loop: every spec through `run_one`, one after the other, in this process, with the problems
    already loaded and the kernels compiled: the pure compute, T_a;
(b) fresh loop: the same loop as its own new process (`bench/grid.py --loop-only`): it pays, once,
    interpreter start, imports, grid validation and field loading: T_b;
(c) the engine: `python -m slambench.cli run CONFIG --workers N --out TMP` as a new process, the whole
    user-visible command (start, imports, validation, pool, writing every file): T_c;
(d) by hand: N fresh loop processes at once, each over every N-th spec (what a user without the engine
    would do with N shells): T_d, until the last one ends. It pays the same start-up and the same sharing
    of the machine's cores and caches as (c), but nothing of the engine (no pool, no files written).
Medians are compared: T_c / (T_a / N) - 1 is the overhead against perfect parallel compute,
T_c / (T_b / N) - 1 against a fresh single process whose fixed costs are divided by N too, and
T_c / T_d - 1 against the by-hand split: the cost of the engine itself. The target is at most 10%.
The first two ideals assume N idle cores: the load average printed at the start and the end says how far
the machine was from that.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("config", nargs="?", default=str(ROOT / "configs" / "paper.yaml"))
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=3, help="repetitions of each measurement (medians)")
    parser.add_argument("--loop-only", action="store_true", help=argparse.SUPPRESS)  # (b), (d): this file as a process
    parser.add_argument("--part", default="0/1", help=argparse.SUPPRESS)  # (d): "i/N", every N-th spec from i
    args = parser.parse_args()
    if args.loop_only:
        loop(args.config, *map(int, args.part.split("/")))
        return

    with tempfile.TemporaryDirectory(prefix="slambench-bench-") as scratch:
        os.environ["SLAMBENCH_CACHE"] = str(Path(scratch) / "cache")
        specs = prepare(args.config)
        print(f"{args.config}: {len(specs)} runs, {args.workers} workers, {args.repeat} repetitions")
        print(f"load average {load_average()}; {os.cpu_count()} CPUs")

        engine = [sys.executable, "-m", "slambench.cli", "run", args.config, "--workers", str(args.workers)]
        measurements: dict[str, list[float]] = defaultdict(list)  # wall seconds
        cpu: dict[str, list[float]] = defaultdict(list)  # CPU seconds (user + system), workers included
        per_run: list[tuple[str, float]] = []
        steps = {
            "a": lambda: warm_loop(specs, per_run),
            "b": lambda: timed_process([sys.executable, __file__, "--loop-only", args.config]),
            "c": lambda: timed_process([*engine, "--out", str(Path(scratch) / f"out-{len(measurements['c'])}")]),
            "d": lambda: timed_processes(
                [[sys.executable, __file__, "--loop-only", args.config, "--part", f"{i}/{args.workers}"]
                 for i in range(args.workers)]
            ),
        }  # fmt: skip
        for repetition in range(args.repeat):
            order = "abcd"[repetition % 4 :] + "abcd"[: repetition % 4]
            for key in order:
                cpu_before = cpu_seconds()
                measurements[key].append(steps[key]())
                cpu[key].append(cpu_seconds() - cpu_before)
        print(f"load average {load_average()}")
        report(measurements, cpu, per_run, len(specs), args.workers)


def prepare(config: str) -> list:
    """The specs of the grid, with every problem loaded (disk cache filled) and the kernels compiled."""
    from slambench.engine.grid_file import load_grid
    from slambench.engine.identity import expand
    from slambench.engine.one_run import run_one
    from slambench.search.problem import load_problem

    started = time.perf_counter()
    grid = load_grid(config)
    specs = expand(grid)
    for entry in grid.maps:
        for problem in grid.problems:
            load_problem(entry, problem, objective=grid.objective, base_dir=grid.base_dir)
    for spec in {spec.algorithm: spec for spec in specs}.values():  # one run of each algorithm: warm
        run_one(spec)
    print(f"disk cache filled, problems loaded and kernels warmed in {time.perf_counter() - started:.1f} s")
    return specs


def warm_loop(specs: list, per_run: list[tuple[str, float]]) -> float:
    from slambench.engine.one_run import run_one

    started = time.perf_counter()
    for spec in specs:
        begun = time.perf_counter()
        if not run_one(spec).ok:
            sys.exit(f"{spec.cell} failed: the benchmark needs a grid whose runs succeed")
        per_run.append((spec.label, time.perf_counter() - begun))
    return time.perf_counter() - started


def loop(config: str, part: int, parts: int) -> None:
    """(b), (d): what a user's own script would do: load the grid, then run_one over (every parts-th of) its specs."""
    from slambench.engine.grid_file import load_grid
    from slambench.engine.identity import expand
    from slambench.engine.one_run import run_one

    for spec in expand(load_grid(config))[part::parts]:
        run_one(spec)


def timed_process(command: list[str]) -> float:
    started = time.perf_counter()
    completed = subprocess.run(command, capture_output=True, text=True)
    elapsed = time.perf_counter() - started
    if completed.returncode != 0:
        sys.exit(f"{' '.join(command)} failed ({completed.returncode}): {completed.stderr.strip()[-2000:]}")
    return elapsed


def timed_processes(commands: list[list[str]]) -> float:
    started = time.perf_counter()
    processes = [subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE) for command in commands]
    failures = [(process, process.communicate()[1]) for process in processes]
    elapsed = time.perf_counter() - started
    for process, error in failures:
        if process.returncode != 0:
            sys.exit(f"a by-hand loop failed ({process.returncode}): {error.decode()[-2000:]}")
    return elapsed


def cpu_seconds() -> float:
    """User + system time of this process and of its finished children (and theirs: pool workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def report(
    measurements: dict[str, list[float]],
    cpu: dict[str, list[float]],
    per_run: list[tuple[str, float]],
    runs: int,
    workers: int,
) -> None:
    a, b, c, d = (statistics.median(measurements[key]) for key in "abcd")
    rows = [
        ("(a) run_one loop, warm, in process", "a"),
        ("(b) run_one loop, fresh process", "b"),
        (f"(c) slambench run --workers {workers}", "c"),
        (f"(d) {workers} loop processes by hand", "d"),
    ]
    print(f"\n{'':40s} {'wall':>6s} {'CPU':>6s}   wall, each repetition (s)")
    for title, key in rows:
        wall, used = statistics.median(measurements[key]), statistics.median(cpu[key])
        print(f"{title:40s} {wall:6.2f} {used:6.2f}   {_seconds(measurements[key])}")
    print(f"\nper run (warm): median {statistics.median(t for _, t in per_run) * 1e3:.1f} ms", end="; mean ")
    by_algorithm: dict[str, list[float]] = defaultdict(list)
    for label, seconds in per_run:
        by_algorithm[label].append(seconds)
    print(", ".join(f"{label} {statistics.mean(times) * 1e3:.1f}" for label, times in by_algorithm.items()), "ms")
    print(f"fixed cost of a fresh process, (b) - (a): {b - a:.2f} s ({(b - a) / (a / runs):.0f} runs' worth)")
    print(f"\n(c) against (a)/{workers} = {a / workers:.2f} s: {c / (a / workers) - 1:+.1%}")
    print(f"(c) against (b)/{workers} = {b / workers:.2f} s: {c / (b / workers) - 1:+.1%}")
    print(f"(c) against (d), the engine's own cost = {d:.2f} s: {c / d - 1:+.1%}")
    print("target: <= 10%")
    cpu_a, cpu_c = statistics.median(cpu["a"]), statistics.median(cpu["c"])
    print(
        f"CPU of (c) against (a): {cpu_c / cpu_a - 1:+.1%} (the engine's extra work, whatever the other load;"
        f" (c) used {cpu_c / c:.2f} cores on average)"
    )


def _seconds(values: list[float]) -> str:
    return " ".join(f"{value:.2f}" for value in values)


def load_average() -> str:
    try:
        return " ".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:
        return "unknown"


if __name__ == "__main__":
    main()
