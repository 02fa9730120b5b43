"""What csm's full-rotation global search costs per instance, under the benchmark's budget and without one.

Run: .venv/bin/python bench/csm.py [--instances 5] [--maps artificial real] [--budget 3900]

Per map (the embedded `artificial` and `real`, their benchmark suites of configs/benchmark.yaml: queries 30,
query_seed 0; the first --instances of each) and per instance, on the global problem (the map's extent, a full
turn) with csm's defaults (5 cm, 7 levels, Hess et al.'s angle step): the number of angles and of discrete
poses, then
- unbudgeted: the scores spent (one evaluation per pose scored), the CPU and wall seconds of the search
  (setup apart: the probability grid's build, once per map, and the rotated scans), whether the result is a
  success (0.2 m, 2 degrees, the benchmark's threshold) and its distance from the truth;
- under --budget evaluations (population 30, as the benchmark): the same figures, and the share of the top-level
  nodes it scored before the budget stopped it.
numba's kernels are compiled (or loaded from numba's cache) before any timing. The machine may be shared:
os.getloadavg() is printed before and after.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SUCCESS_M, SUCCESS_DEG = 0.2, 2.0  # configs/benchmark.yaml's success


def run(problem, budget: int | None, population: int = 30) -> dict:
    from slambench.algorithms.base import create
    from slambench.geometry import pose_errors

    csm = create("csm", {} if budget is not None else {"batch": 1_000_000})
    started_cpu, started_wall = time.process_time(), time.perf_counter()
    csm.setup(problem, np.random.default_rng(0), population=population, budget=budget)
    setup_cpu, setup_wall = time.process_time() - started_cpu, time.perf_counter() - started_wall
    steps = 0
    report = None
    while not csm.finished and (budget is None or csm.evaluations < budget):
        report = csm.step()
        steps += 1
    cpu = time.process_time() - started_cpu - setup_cpu
    wall = time.perf_counter() - started_wall - setup_wall
    translation, rotation = pose_errors(report.best_so_far_pose, problem.truth)
    return {
        "csm": csm,
        "setup_cpu": setup_cpu,
        "grid": csm.seconds["grid"],
        "cpu": cpu,
        "wall": wall,
        "steps": steps,
        "translation": translation,
        "rotation_deg": math.degrees(rotation),
        "solved": translation <= SUCCESS_M and math.degrees(rotation) <= SUCCESS_DEG,
    }


def describe(result: dict) -> str:
    csm = result["csm"]
    roots = csm.roots_scored / len(csm.roots)
    return (
        f"scores {csm.scores:10d} evaluations {csm.evaluations:10d} | search {result['cpu']:7.2f} s cpu "
        f"{result['wall']:7.2f} s wall (setup {result['setup_cpu']:5.2f} s cpu, grid {result['grid']:5.2f} s) | "
        f"complete {csm.complete!s:5} top-level nodes scored {roots:6.1%} | from truth {result['translation']:7.3f} m "
        f"{result['rotation_deg']:7.2f} deg solved {result['solved']}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--instances", type=int, default=5)
    parser.add_argument("--maps", nargs="+", default=["artificial", "real"])
    parser.add_argument("--budget", type=int, default=3900)
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    import slambench
    from slambench.maps import MapData
    from slambench.maps.suites import instances
    from slambench.search.problem import problem_from_map

    print(f"load average before: {os.getloadavg()}")
    # numba: compile (or load from its cache) on a tiny problem (a corner of a room) before any timing
    side = np.linspace(0.0, 4.0, 81)
    room = np.concatenate([np.column_stack([side, 0 * side]), np.column_stack([0 * side, side])])
    warm = problem_from_map(
        MapData(name="room", map_points=room, scan_points=room[::7] - 1.0, truth=np.array([1.0, 1.0, 0.0])),
        "local",
        objective="exact",
    )
    run(warm, None)

    summary: dict[str, list[dict]] = {}
    for name in args.maps:
        entry = {"name": name, "queries": 30, "query_seed": 0}
        for instance in instances(entry)[: args.instances]:
            problem = slambench.load_problem(instance.entry, "global", objective="field")
            unbudgeted = run(problem.fresh(), None)
            csm = unbudgeted["csm"]
            print(
                f"\n{name} {instance.id}: box {problem.upper[0] - problem.lower[0]:.1f} x "
                f"{problem.upper[1] - problem.lower[1]:.1f} m, {len(problem.scan_points)} points, farthest "
                f"{np.hypot(*problem.scan_points.T).max():.1f} m -> {csm.angles} angles, {csm.poses:.3g} poses, "
                f"{len(csm.roots)} top-level nodes",
                flush=True,
            )
            print(f"  no budget   {describe(unbudgeted)}", flush=True)
            budgeted = run(problem.fresh(), args.budget)
            print(f"  budget {args.budget} {describe(budgeted)}", flush=True)
            summary.setdefault(name, []).append({"free": unbudgeted, "budget": budgeted})

    print("\nmedian per instance (global problem, full turn):")
    for name, rows in summary.items():
        free = [r["free"] for r in rows]
        budgeted = [r["budget"] for r in rows]
        covered = statistics.median(r["csm"].roots_scored / len(r["csm"].roots) for r in budgeted)
        print(
            f"  {name:<11} no budget: {statistics.median(r['csm'].scores for r in free):12.0f} scores "
            f"{statistics.median(r['cpu'] for r in free):7.2f} s cpu, solved {sum(r['solved'] for r in free)}/"
            f"{len(free)} | budget {args.budget}: {statistics.median(r['cpu'] for r in budgeted):6.3f} s cpu, "
            f"top-level nodes scored {covered:.2%}"
            f", solved {sum(r['solved'] for r in budgeted)}/{len(budgeted)}"
        )
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
