"""Speed of the five algorithms: the time each spends outside the objective, and whole-run throughput.

Run: .venv/bin/python bench/algorithms.py [--generations 130] [--repeats 20]

1. Overhead: each algorithm runs (population 30) against the artificial global problem with its
   objective swapped for a trivial one (squared distance of the pose to the truth, a few microseconds);
   the time per generation minus the time of those trivial evaluations is the algorithm's own cost.
   Target: at most 100 microseconds. ICP's own cost includes its nearest-neighbour search of the scan
   (that is the method, not the objective).
2. Throughput: evaluations per second of whole 130-generation runs on the artificial global problem
   with its configured objective (the distance field), the embedded `artificial` map; the paper's
   artificial map (the paper's original data) when the embedded map is not available.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import slambench
from slambench.algorithms.base import create, registered
from slambench.search.objective import Objective
from slambench.search.problem import Problem

OVERHEAD_TARGET_US = 100.0


class TrivialObjective(Objective):
    """Squared distance of each pose to a fixed pose: vectorised, a few microseconds for 30 poses."""

    def __init__(self, problem: Problem) -> None:
        super().__init__(problem.map_points, problem.scan_points)
        self.centre = problem.truth.copy()

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        return np.square(poses - self.centre).sum(axis=1)


def artificial_global_problem() -> tuple[Problem, str]:
    return slambench.load_problem("artificial", "global"), "embedded `artificial` map, field objective"


def timed_runs(name: str, problem: Problem, generations: int, repeats: int, population: int) -> list[tuple[float, int]]:
    """(seconds spent in step(), evaluations) of each of `repeats` runs."""
    runs = []
    for seed in range(repeats):
        run_problem = problem.fresh()
        algorithm = create(name)
        algorithm.setup(run_problem, np.random.default_rng(seed), population=population)
        started = time.perf_counter()
        for _ in range(generations):
            algorithm.step()
            if algorithm.finished:
                break
        runs.append((time.perf_counter() - started, run_problem.evaluations))
    return runs


def seconds_per_generation(name: str, problem: Problem, generations: int, repeats: int, population: int) -> float:
    """The least disturbed (minimum over runs) time per generation: the machine is shared."""
    per_step = 1 if name == "icp" else population
    return min(
        seconds / (evaluations / per_step)
        for seconds, evaluations in timed_runs(name, problem, generations, repeats, population)
    )


def objective_seconds(problem: Problem, poses_per_call: int, calls: int = 200, repeats: int = 20) -> float:
    """Minimum over repeats of the time of one call of the problem's error on `poses_per_call` poses."""
    poses = np.tile(problem.truth, (poses_per_call, 1))
    best = np.inf
    for _ in range(repeats):
        started = time.perf_counter()
        for _ in range(calls):
            problem.error(poses)
        best = min(best, (time.perf_counter() - started) / calls)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=130)
    parser.add_argument("--repeats", type=int, default=20, help="runs per algorithm for the overhead")
    parser.add_argument("--runs", type=int, default=3, help="whole runs per algorithm for the throughput")
    parser.add_argument("--population", type=int, default=30)
    args = parser.parse_args()

    problem, note = artificial_global_problem()
    print(f"problem: artificial global ({note}); {problem.scan_points.shape[0]} scan points")
    cheap = dataclasses.replace(problem, objective=TrivialObjective(problem))
    rows = []
    for name in registered():
        timed_runs(name, cheap, 5, 1, args.population)  # warm-up (imports, first allocations)
        per_generation = seconds_per_generation(name, cheap, args.generations, args.repeats, args.population)
        trivial = objective_seconds(cheap, 1 if name == "icp" else args.population)
        timed_runs(name, problem, 5, 1, args.population)  # warm-up of the objective (compiled on first use)
        runs = timed_runs(name, problem, args.generations, args.runs, args.population)
        seconds = sum(run[0] for run in runs)
        evaluations = sum(run[1] for run in runs)
        rows.append((name, (per_generation - trivial) * 1e6, trivial * 1e6, evaluations / seconds, seconds / len(runs)))

    header = f"{'algorithm':<10}{'own us/gen':>12}{'target':>9}{'trivial obj us':>16}{'evals/s (run)':>15}{'s/run':>8}"
    print(header)
    print("-" * len(header))
    for name, overhead_us, trivial_us, rate, run_seconds in rows:
        verdict = "ok" if overhead_us <= OVERHEAD_TARGET_US else "OVER"
        print(f"{name:<10}{overhead_us:>12.1f}{verdict:>9}{trivial_us:>16.1f}{rate:>15,.0f}{run_seconds:>8.3f}")
    print(
        f"own us/gen: time per generation outside the objective (fastest of {args.repeats} runs), "
        f"population {args.population} "
        f"(target <= {OVERHEAD_TARGET_US:.0f}); ICP's includes its nearest-neighbour search. "
        f"evals/s: whole {args.generations}-generation runs with the real objective (ICP: 1 evaluation per iteration, "
        "and it stops early)."
    )


if __name__ == "__main__":
    main()
