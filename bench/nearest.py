"""ICP's nearest-neighbour pass: the KD-tree against the bound grids (slambench.search.nearest.GridNearest), and whole
multistart-icp and hybrid runs with each.

Run: .venv/bin/python bench/nearest.py [--runs 3] [--budget 3900]

Per built-in map: what the grids cost (a cold build, a load from disk in a fresh process's memory, the far
lists built in the process), then the per-query time of both on the queries of one multistart-icp run on
the global problem (recorded, then replayed in order: one query = one transformed scan), then `--runs`
whole multistart-icp and hybrid runs (population 30, the budget) with the KD-tree and with the grids, the same seeds:
their results must be identical. The load average is printed before and after: the machine may be shared.
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import tempfile
import time

import numpy as np

import slambench
from slambench.algorithms.base import create
from slambench.engine.loop import iterate
from slambench.search import bound_grids
from slambench.search.nearest import GridNearest
from slambench.search.objective import ExactObjective


def run(problem, method: str, seed: int, budget: int, grids: GridNearest | None):
    """(seconds, final report) of one run of `method` whose nearest pass uses `grids` (None: the KD-tree)."""
    exact = ExactObjective(problem.map_points, problem.scan_points)
    exact.pin_nearest(grids)  # None: the KD-tree, never looking for the grids
    problem = problem.fresh()
    problem.exact = exact
    started = time.perf_counter()
    reports = whole_run(problem, method, seed, budget)
    return time.perf_counter() - started, reports[-1]


def whole_run(problem, method: str, seed: int, budget: int) -> list:
    rng = np.random.default_rng(seed)
    return list(iterate(create(method), problem, rng, population=30, generations=1, budget=budget))


def summary(report) -> tuple:
    return report.best_so_far_error, report.evaluations, report.best_so_far_pose.tolist()


def recorded_queries(problem, budget: int) -> list[np.ndarray]:
    queries: list[np.ndarray] = []
    exact = ExactObjective(problem.map_points, problem.scan_points)
    exact.pin_nearest(None)
    tree_nearest = exact.nearest

    def recording(world):
        queries.append(world.copy())
        return tree_nearest(world)

    exact.nearest = recording
    problem = problem.fresh()
    problem.exact = exact
    whole_run(problem, "multistart-icp", 0, budget)
    return queries


def per_query_us(query, queries: list[np.ndarray]) -> float:
    started = time.perf_counter()
    for world in queries:
        query(world)
    return (time.perf_counter() - started) / len(queries) * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--budget", type=int, default=3900)
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}")
    for name in ("artificial", "real"):
        problem = slambench.load_problem(name, "global")
        map_points = problem.map_points
        cell = bound_grids.default_cell(map_points)
        with tempfile.TemporaryDirectory() as cache:
            os.environ["SLAMBENCH_CACHE"] = cache
            bound_grids.MEMORY.clear()
            grids, source, build_s = bound_grids.timed_grids_for(map_points, cell)
            bound_grids.MEMORY.clear()
            grids, source, load_s = bound_grids.timed_grids_for(map_points, cell)
            started = time.perf_counter()
            nearest = GridNearest(grids)
            far_s = time.perf_counter() - started
        print(
            f"\n{name}: {len(map_points)} map points, scan of {len(problem.scan_points)}; grids at {cell} m: "
            f"{grids.nbytes / 2**20:.1f} MiB, cold build {build_s:.2f} s, load from disk {load_s:.3f} s; "
            f"buckets + far lists in the process {far_s * 1e3:.0f} ms "
            f"({len(nearest.far.candidates)} candidates in {nearest.far.shape[0]} x {nearest.far.shape[1]} cells)"
        )
        queries = recorded_queries(problem, args.budget)
        tree = ExactObjective(map_points, problem.scan_points).tree
        nearest.query(queries[0])  # compiled before timing
        kd_us = per_query_us(functools.partial(tree.query, workers=1), queries)
        grid_us = per_query_us(nearest.query, queries)
        print(
            f"  per query ({len(queries)} queries of one run): KD-tree {kd_us:.0f} us, grids {grid_us:.0f} us "
            f"({kd_us / grid_us:.1f}x)"
        )
        for method in ("multistart-icp", "hybrid"):
            kd_times, grid_times = [], []
            for seed in range(args.runs):
                kd_s, kd_report = run(problem, method, seed, args.budget, None)
                grid_s, grid_report = run(problem, method, seed, args.budget, nearest)
                assert summary(kd_report) == summary(grid_report), "the grids changed a run"
                kd_times.append(kd_s)
                grid_times.append(grid_s)
            kd_run, grid_run = statistics.median(kd_times), statistics.median(grid_times)
            print(
                f"  {method} run, budget {args.budget} (median of {args.runs}): KD-tree {kd_run:.3f} s, "
                f"grids {grid_run:.3f} s ({kd_run / grid_run:.1f}x); identical results"
            )
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
