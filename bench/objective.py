"""Speed and accuracy of the objective E on the four maps: the distance field against cKDTree.

Run: .venv/bin/python bench/objective.py [--populations 20] [--repeats 15] [--paper-data DIR]

For each map (the embedded `artificial` and `real`, and the paper's two original maps when
--paper-data DIR holds them), at population 30 and uniform random poses in the global box, the
nanoseconds per scan point of
  (a) one cKDTree query per pose, what a user writes by hand,
  (b) one batched cKDTree query per population (the exact backend),
  (c) the distance field,
and the ratio (a)/(c) (target: at least 100). The three are timed in the same run, their repetitions
interleaved, and the medians reported: the machine may be shared and noisy. Each timing lasts at least
--window seconds (the populations are cycled): one pass of (c) over 20 populations takes only 0.5 to
3 ms, and right after (a) and (b), or any pause, the first milliseconds run up to twice as slow
(measured: the same after a 10 ms sleep, and with numba's vectoriser off), so a single pass measures the
warm-up, not the field; it is printed too, as "one pass". Also printed: the field's
size, its build time, its load time from the disk cache (a fresh temporary cache, so the build is real),
the numba kernel's first call in this process (compiling, or loading numba's own cache), and the field's
worst relative error against the exact backend over 1000 global and 1000 local poses.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

POPULATION = 30
PAPER_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "paper-data"


def paper_entries(folder: Path) -> dict[str, dict]:
    # The authors' boxes, as configs/paper-original.yaml writes them.
    return {
        "paper-artificial": {
            "name": "paper-artificial",
            "map": str(folder / "roboMap.txt"),
            "scan": str(folder / "singleScan3.txt"),
            "box": {"x": [-12, 80], "y": [-70, 34], "alpha": [-3.14, 3.14]},
        },
        "paper-real": {
            "name": "paper-real",
            "map": str(folder / "robo_kis_map.txt"),
            "scan": str(folder / "kis_single_scan0.txt"),
            "box": {"x": [-12, 12], "y": [-17, 11], "alpha": [-3.14, 3.14]},
        },
    }


def per_pose_tree(tree: cKDTree, scan_points: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """(a): the loop a user writes by hand, one query per pose."""

    def error(poses: np.ndarray) -> np.ndarray:
        out = np.empty(len(poses))
        for row, (x, y, alpha) in enumerate(poses):
            c, s = np.cos(alpha), np.sin(alpha)
            world = scan_points @ np.array([[c, s], [-s, c]]) + (x, y)
            distances, _ = tree.query(world)
            out[row] = np.dot(distances, distances)
        return out

    return error


def ns_per_point(
    function: Callable[[np.ndarray], np.ndarray], populations: list[np.ndarray], points: int, window: float = 0.0
) -> float:
    """Time per scan point over the populations, cycled until at least `window` seconds have passed."""
    calls = 0
    started = time.perf_counter()
    while True:
        for population in populations:
            function(population)
        calls += len(populations)
        elapsed = time.perf_counter() - started
        if elapsed >= window:
            return elapsed / (calls * POPULATION * points) * 1e9


def bench_map(label: str, entry, args: argparse.Namespace) -> None:
    import slambench
    from slambench.search import field, field_build
    from slambench.search.objective import ExactObjective
    from slambench.search.problem import LOCAL_HALF_WIDTH

    problem = slambench.load_problem(entry, "global", objective="exact")
    map_points, scan_points = problem.map_points, problem.scan_points
    reach = float(np.hypot(scan_points[:, 0], scan_points[:, 1]).max())

    started = time.perf_counter()
    field_build.build_field(map_points, reach)
    build_s = time.perf_counter() - started
    field.field_for(map_points, reach)  # writes the cache file
    started = time.perf_counter()
    fast = field.FieldObjective(map_points, scan_points)
    load_s = time.perf_counter() - started
    assert fast.loaded_from_cache

    rng = np.random.default_rng(0)
    populations = [rng.uniform(problem.lower, problem.upper, size=(POPULATION, 3)) for _ in range(args.populations)]
    started = time.perf_counter()
    fast(populations[0])
    first_call_s = time.perf_counter() - started

    methods = {
        "a": per_pose_tree(cKDTree(map_points), scan_points),
        "b": ExactObjective(map_points, scan_points),
        "c": fast,
    }
    samples: dict[str, list[float]] = {name: [] for name in [*methods, "c-short"]}
    for _ in range(args.repeats):
        for name, function in methods.items():
            # (a) is slow: a few populations are enough for its per-point cost.
            subset = populations[: max(2, len(populations) // 5)] if name == "a" else populations
            if name == "c":  # one pass right after (a) and (b): a few milliseconds, still warming up
                samples["c-short"].append(ns_per_point(function, subset, len(scan_points)))
            samples[name].append(ns_per_point(function, subset, len(scan_points), args.window))
    median = {name: statistics.median(values) for name, values in samples.items()}
    ratios = [a / c for a, c in zip(samples["a"], samples["c"], strict=True)]

    global_poses = rng.uniform(problem.lower, problem.upper, size=(1000, 3))
    local_poses = rng.uniform(problem.truth - LOCAL_HALF_WIDTH, problem.truth + LOCAL_HALF_WIDTH, size=(1000, 3))
    errors = []
    for poses in (global_poses, local_poses):
        exact = problem.exact_error(poses)
        errors.append(100 * np.max(np.abs(fast(poses) - exact) / exact))

    f = fast.field
    print(
        f"{label:17s} map {len(map_points):6d} pts  scan {len(scan_points):5d} pts  | "
        f"(a) {median['a']:7.1f}  (b) {median['b']:6.1f}  (c) {median['c']:5.2f} ns/pt "
        f"(one pass {median['c-short']:5.2f})  "
        f"(a)/(c) {median['a'] / median['c']:6.1f} (per-repeat {min(ratios):.0f}-{max(ratios):.0f})  | "
        f"field {f.nbytes / 1e6:6.2f} MB, cell {100 * f.cell:.2f} cm, {f.refined_blocks} of {f.blocks.size} "
        f"blocks refined, {f.fine_tiles} fine tiles  | build {build_s:5.2f} s, cache load {1000 * load_s:5.1f} ms, "
        f"first call {1000 * first_call_s:6.1f} ms  | max rel. error global {errors[0]:.4f}%, "
        f"local {errors[1]:.4f}%",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--populations", type=int, default=20, help="populations of 30 poses per repeat")
    parser.add_argument(
        "--window", type=float, default=0.05, help="seconds each timing lasts at least (the populations are cycled)"
    )
    parser.add_argument("--repeats", type=int, default=15, help="interleaved repetitions; medians are reported")
    parser.add_argument("--paper-data", type=Path, default=Path(os.environ.get("SLAMBENCH_PAPER_DATA", PAPER_DATA)))
    args = parser.parse_args()
    # A fresh cache, so that build times are real and the user's cache is left alone.
    os.environ["SLAMBENCH_CACHE"] = tempfile.mkdtemp(prefix="slambench-bench-")
    entries: list[tuple[str, object]] = [("artificial", "artificial"), ("real", "real")]
    if (args.paper_data / "roboMap.txt").is_file():
        entries += list(paper_entries(args.paper_data).items())
    else:
        print(f"paper maps skipped: the paper's original data is not at {args.paper_data}", file=sys.stderr)
    print(f"population {POPULATION}, uniform random poses in the global box, medians of {args.repeats} repeats")
    for label, entry in entries:
        bench_map(label, entry, args)


if __name__ == "__main__":
    main()
