"""Speed of bnb, the certified global optimum of E: figures measured in one run.

Run: .venv/bin/python bench/bnb.py [--paper-data DIR] [--repeats 3] [--killian 30] [--buildings 0] [--per-point]
     [--side-by-side-only] [--figure docs/bnb-csm.png]

In a fresh temporary cache (so that the grids' build is real): per map, the bound grids' build time
(cold) and load time from the disk cache (warm, a new process would pay this); numba's kernels are
compiled (or loaded from numba's cache) before any timing. Then per instance (the paper's two maps on
the authors' boxes, kis_single_scan0 and singleScan3 with configs/paper-original.yaml's entries, when
the data is there; the embedded `artificial` and `real`; global and local problems) the median over
--repeats solves of: wall and CPU time, nodes expanded, evaluations, whether certified and the gap
reached, E* against E at the truth, E*'s pose against the truth, and where the time goes (bounds,
local refinement, bookkeeping = the rest of the search). Finally the paper's real box scaled by 0.25,
0.5 and 1 about its centre (translation and rotation), to show how the time grows with the box.

Side by side with csm (Cartographer's branch and bound over its discrete grid, its full search: no budget): on
the first --killian instances of Killian's benchmark suite (`real`, queries 30, query_seed 0) and the first
--buildings instances of each log of configs/buildings.yaml (SLAMBENCH_DATA), global and local, each instance's
bnb CPU seconds to its certificate and csm's to the end of its search (setup apart for both: the grids), their
ratio, and whether each result is within the benchmark's 0.2 m, 2 degrees of the truth; then per problem the
median and worst of each and their ratios. --per-point adds bnb with `bound: per-point` (the bound before the
coupled one), to measure that lever.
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


def certified_cpu(problem, **params) -> tuple[float, object]:
    """CPU seconds of bnb's search to its certificate (setup apart), and the solver."""
    from slambench.algorithms.bnb import BranchAndBound
    from slambench.answers.optimum import CERTIFY_BATCH

    solver = BranchAndBound(batch=CERTIFY_BATCH, **params)
    solver.setup(problem, np.random.default_rng(0), population=CERTIFY_BATCH, budget=50_000_000)
    started = time.process_time()
    while not solver.finished:
        solver.step()
    return time.process_time() - started, solver


def csm_cpu(problem) -> tuple[float, np.ndarray]:
    """CPU seconds of csm's full search (setup apart: its probability grid), and its pose."""
    from slambench.algorithms.base import create

    csm = create("csm", {"batch": 1_000_000})
    csm.setup(problem, np.random.default_rng(0), population=30, budget=None)
    started = time.process_time()
    report = None
    while not csm.finished:
        report = csm.step()
    return time.process_time() - started, report.best_so_far_pose


def solved(pose: np.ndarray, truth: np.ndarray) -> bool:
    from slambench.geometry import pose_errors

    translation, rotation = pose_errors(pose, truth)
    return bool(translation <= 0.2 and math.degrees(rotation) <= 2.0)


def side_by_side(entries: list[tuple[str, dict]], per_point: bool, figure: Path | None = None) -> None:
    """bnb to its certificate against csm's full search per instance, global and local; medians and worsts; with
    `figure`, each instance's pair of CPU seconds as a point (bnb against csm, log axes, the diagonal drawn)."""
    import slambench

    measured: dict[str, list[dict]] = {}
    if entries:  # compile (or load from numba's cache) both methods' kernels before any timing
        warm = slambench.load_problem(entries[0][1], "local", objective="field")
        certified_cpu(warm.fresh())
        csm_cpu(warm.fresh())
    for kind in ("global", "local"):
        rows = []
        print(f"\nbnb (certified) against csm (full search), {kind}, CPU seconds of the search:")
        for label, entry in entries:
            problem = slambench.load_problem(entry, kind, objective="field")
            bnb_s, solver = certified_cpu(problem.fresh())
            csm_s, csm_pose = csm_cpu(problem.fresh())
            suite = "Killian" if label.startswith("real ") else "buildings"
            row = {"bnb": bnb_s, "csm": csm_s, "certified": solver.certified, "suite": suite}
            extra = ""
            if per_point:
                row["per-point"], old = certified_cpu(problem.fresh(), bound="per-point")
                extra = f" | per-point {row['per-point']:6.2f} s E* {old.best_error:.6g}"
            rows.append(row)
            measured.setdefault(kind, []).append(row)
            print(
                f"  {label:<28} bnb {bnb_s:7.3f} s ({solver.nodes_expanded:6d} nodes, certified "
                f"{solver.certified!s:5}, E* {solver.best_error:.6g}, solved "
                f"{solved(solver.best_pose, problem.truth)!s:5})"
                f" | csm {csm_s:7.3f} s (solved {solved(csm_pose, problem.truth)!s:5}) | bnb/csm "
                f"{bnb_s / max(csm_s, 1e-9):6.2f}{extra}",
                flush=True,
            )
        for suite in ("Killian", "buildings"):
            chosen = [r for r in rows if r["suite"] == suite]
            if not chosen:
                continue
            bnb, csm = [r["bnb"] for r in chosen], [r["csm"] for r in chosen]
            middle, worst = statistics.median(bnb), max(bnb)
            line = (
                f"  {kind}, {suite}: {len(chosen)} instances, {sum(r['certified'] for r in chosen)} certified | bnb "
                f"median {middle:.3f} s worst {worst:.2f} s | csm median {statistics.median(csm):.3f} s worst "
                f"{max(csm):.2f} s | median ratio {middle / statistics.median(csm):.2f}, worst ratio "
                f"{worst / max(csm):.2f}"
            )
            if per_point:
                old = [r["per-point"] for r in chosen]
                line += f" | per-point median {statistics.median(old):.3f} s worst {max(old):.2f} s"
            print(line, flush=True)
    if figure is not None and measured:
        draw(measured, figure)


def draw(measured: dict[str, list[dict]], path: Path) -> None:
    """bnb's certified CPU against csm's full search per instance: one point each (marker: the problem, colour: the
    suite), the diagonal y = x and the line y = 5x (the worst case's target)."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 5.4), dpi=150, layout="constrained")
    axis = figure.subplots()
    values = [v for rows in measured.values() for r in rows for v in (r["bnb"], r["csm"])]
    low, high = max(min(values) / 2, 1e-3), max(values) * 2
    axis.plot([low, high], [low, high], color="0.4", linewidth=1, label="bnb = csm")
    axis.plot([low, high], [5 * low, 5 * high], color="0.7", linewidth=1, linestyle="--", label="bnb = 5 csm")
    colours = {"Killian": "tab:blue", "buildings": "tab:orange"}
    for kind, marker in (("global", "o"), ("local", "s")):
        for suite, colour in colours.items():
            rows = [r for r in measured.get(kind, []) if r.get("suite", "Killian") == suite]
            if rows:
                bnb = [r["bnb"] for r in rows]
                csm = [r["csm"] for r in rows]
                label = (
                    f"{suite} {kind} ({len(rows)}): median bnb {statistics.median(bnb):.2f} s, "
                    f"csm {statistics.median(csm):.2f} s"
                )
                filled = colour if kind == "global" else "none"
                axis.scatter(csm, bnb, marker=marker, facecolors=filled, edgecolors=colour, alpha=0.8, label=label)
    axis.set_xscale("log")
    axis.set_yscale("log")
    axis.set_xlim(low, high)
    axis.set_ylim(low, high)
    axis.set_xlabel("csm: CPU seconds of its full search")
    axis.set_ylabel("bnb: CPU seconds to its certificate")
    axis.set_title("bnb's certificate against csm's search, per instance")
    figure.legend(fontsize="x-small", loc="outside lower center", ncols=2)
    figure.savefig(path)
    print(f"figure: {path}")


def suite_entries(killian: int, buildings: int) -> list[tuple[str, dict]]:
    """The first `killian` instances of Killian's benchmark suite and the first `buildings` of each log of
    configs/buildings.yaml whose data is at hand."""
    import yaml

    from slambench.errors import SlambenchError
    from slambench.maps.suites import instances

    entries = [(f"real {i.id}", i.entry) for i in instances({"name": "real", "queries": 30, "query_seed": 0})[:killian]]
    if buildings:
        grid = yaml.safe_load((ROOT / "configs" / "buildings.yaml").read_text())
        for entry in grid["maps"]:
            if entry["name"] == "real":
                continue
            try:
                chosen = instances(entry)[:buildings]
            except SlambenchError as error:
                print(f"  ({entry['name']}: {str(error).splitlines()[0][:120]})")
                continue
            entries += [(f"{entry['name']} {i.id}", i.entry) for i in chosen]
    return entries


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
    parser.add_argument("--killian", type=int, default=30, help="Killian instances side by side with csm")
    parser.add_argument("--buildings", type=int, default=0, help="instances per log side by side (SLAMBENCH_DATA)")
    parser.add_argument("--per-point", action="store_true", help="also bnb with the per-point bound only")
    parser.add_argument("--side-by-side-only", action="store_true", help="only the side by side with csm")
    parser.add_argument("--figure", type=Path, default=None, help="the side by side as a figure (PNG) at this path")
    args = parser.parse_args()
    if args.side_by_side_only:
        sys.path.insert(0, str(ROOT))
        print(f"load average before: {os.getloadavg()}")
        side_by_side(suite_entries(args.killian, args.buildings), args.per_point, args.figure)
        print(f"\nload average after: {os.getloadavg()}")
        return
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
    if args.killian or args.buildings:
        side_by_side(suite_entries(args.killian, args.buildings), args.per_point, args.figure)
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
