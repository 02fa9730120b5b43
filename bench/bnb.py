"""Speed of bnb, the certified global optimum of E: figures measured in one run.

Run: .venv/bin/python bench/bnb.py [--paper-data DIR] [--repeats 3]

In a fresh temporary cache (so that the grids' build is real): per map, the bound grids' build time
(cold) and load time from the disk cache (warm, a new process would pay this); numba's kernels are
compiled (or loaded from numba's cache) before any timing. Then per instance (the paper's two maps on
the authors' boxes, kis_single_scan0 and singleScan3 with configs/paper-original.yaml's entries, when
the data is there; the embedded `artificial` and `real`; global and local problems) the median over
--repeats solves of: wall and CPU time, nodes expanded, evaluations, whether certified and the gap
reached, E* against E at the truth, E*'s pose against the truth, and where the time goes (bounds,
local refinement, bookkeeping = the rest of the search). Finally the paper's real box scaled by 0.25,
0.5 and 1 about its centre (translation and rotation), to show how the time grows with the box.
The machine may be shared: os.getloadavg() is printed before and after.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

PAPER_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "paper-data"
ROOT = Path(__file__).resolve().parents[1]


def paper_entries(folder: Path) -> dict[str, dict]:
    import yaml

    grid = yaml.safe_load((ROOT / "configs" / "paper-original.yaml").read_text())
    return {
        entry["name"]: {
            **entry,
            "map": str(folder / Path(entry["map"]).name),
            "scan": str(folder / Path(entry["scan"]).name),
        }
        for entry in grid["maps"]
    }


def solve(problem, repeats: int) -> tuple[object, dict]:
    from slambench.algorithms.bnb import BranchAndBound
    from slambench.answers.optimum import CERTIFY_BATCH

    runs = []
    for _ in range(repeats):
        fresh = problem.fresh()
        solver = BranchAndBound(batch=CERTIFY_BATCH)
        wall, cpu = time.perf_counter(), time.process_time()
        solver.setup(fresh, np.random.default_rng(0), population=CERTIFY_BATCH, budget=50_000_000)
        while not solver.finished:
            solver.step()
        runs.append((time.perf_counter() - wall, time.process_time() - cpu, solver))
    wall = statistics.median(r[0] for r in runs)
    cpu = statistics.median(r[1] for r in runs)
    solver = runs[-1][2]
    split = {key: statistics.median(r[2].seconds[key] for r in runs) for key in solver.seconds}
    return solver, {"wall": wall, "cpu": cpu, **split}


def describe(label: str, problem, solver, times: dict) -> str:
    from slambench.geometry import pose_errors

    translation, rotation = pose_errors(solver.best_pose, problem.truth)
    return (
        f"{label:<28} {times['wall']:6.2f} s wall {times['cpu']:6.2f} s cpu | bounds {times['bounds']:5.2f} "
        f"refine {times['refinement']:5.2f} bookkeeping {times['bookkeeping']:5.2f} | nodes {solver.nodes_expanded:7d} "
        f"evaluations {solver.evaluations:8d} | certified {solver.certified} gap {solver.gap_reached:.4f} | "
        f"E* {solver.best_error:9.4f} E(truth) {problem.truth_error:9.4f} | E* from truth {translation:.3f} m "
        f"{math.degrees(rotation):.2f} deg"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--paper-data", type=Path, default=PAPER_DATA)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    os.environ["SLAMBENCH_CACHE"] = tempfile.mkdtemp(prefix="slambench-bench-bnb-")
    sys.path.insert(0, str(ROOT))
    import slambench
    from slambench.algorithms.bnb import BranchAndBound
    from slambench.maps import MapData
    from slambench.search import bound_grids
    from slambench.search.problem import Problem, problem_from_map

    print(f"load average before: {os.getloadavg()}")
    entries: dict[str, object] = {"artificial": "artificial", "real": "real"}
    if (args.paper_data / "roboMap.txt").is_file():
        paper = paper_entries(args.paper_data)
        entries = {"paper-real": paper["paper-real"], "paper-artificial": paper["paper-artificial"], **entries}
    else:
        print(f"(the paper's data is not at {args.paper_data}: only the embedded maps)")
    problems = {
        name: {k: slambench.load_problem(e, k, objective="exact") for k in ("global", "local")}
        for name, e in entries.items()
    }

    # numba: compile or load from its cache before any timing, on a throwaway map (a square room), so
    # that every map's grids below are built cold
    side = np.linspace(0.0, 4.0, 81)
    room = np.concatenate(
        [
            np.column_stack([side, 0 * side]),
            np.column_stack([side, 0 * side + 4.0]),
            np.column_stack([0 * side, side]),
            np.column_stack([0 * side + 4.0, side]),
        ]
    )
    warm = problem_from_map(
        MapData(name="room", map_points=room, scan_points=room[::7] - 2.0, truth=np.array([2.0, 2.0, 0.0])),
        "local",
        objective="exact",
    )
    solver = BranchAndBound(batch=64)
    solver.setup(warm, np.random.default_rng(0), population=64, budget=300)
    while not solver.finished:
        solver.step()

    print("\nbound grids (the default cell: 0.6 x the map points' median spacing, within 5 to 10 cm):")
    for name, kinds in problems.items():
        points = kinds["global"].map_points
        bound_grids.MEMORY.clear()
        started = time.perf_counter()
        cell = bound_grids.default_cell(points)
        grids, source = bound_grids.grids_for(points, cell)
        build = time.perf_counter() - started
        bound_grids.MEMORY.clear()
        started = time.perf_counter()
        _, again = bound_grids.grids_for(points, cell)
        load = time.perf_counter() - started
        lists = float(np.mean(np.diff(grids.offsets) > 0))
        print(
            f"  {name:<18} cell {cell:.3f} m, {grids.shape[1]} x {grids.shape[0]} cells, "
            f"{grids.nbytes / 2**20:6.1f} MiB, "
            f"{lists:.0%} of cells with lists | build ({source}) {build:5.2f} s | load ({again}) {load:5.3f} s"
        )

    print(f"\nsolves (median of {args.repeats}; grids in memory):")
    for name, kinds in problems.items():
        for kind, problem in kinds.items():
            solver, times = solve(problem, args.repeats)
            print("  " + describe(f"{name} {kind}", problem, solver, times), flush=True)

    if "paper-real" in problems:
        print("\nthe paper's real box scaled about its centre (translation and rotation):")
        base = problems["paper-real"]["global"]
        centre, half = 0.5 * (base.lower + base.upper), 0.5 * (base.upper - base.lower)
        for scale in (0.25, 0.5, 1.0):
            scaled = Problem(**{**base.__dict__, "lower": centre - scale * half, "upper": centre + scale * half})
            solver, times = solve(scaled, args.repeats)
            print("  " + describe(f"scale {scale}", scaled, solver, times), flush=True)
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
