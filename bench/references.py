"""The reference methods against the paper's five on equal budgets: evaluations per second and success rate.

Run: PYTHONPATH=. .venv/bin/python bench/references.py [--budget 3900] [--seeds 10] [--maps artificial real]

Each method runs through slambench.engine.loop.iterate (population 30) on the embedded maps' global problems
with their default objective (the distance field), one run per seed. Success: the best-so-far pose
within 0.2 m and 2 degrees of problem.truth (the runner's default thresholds). Evaluations per
second: all evaluations of a method's runs over the time spent in them (the objective included).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import slambench
from slambench.algorithms.base import create
from slambench.engine.loop import iterate
from slambench.geometry import wrap_angle

METHODS = ["random", "cmaes", "de", "multistart-icp", "hybrid", "icp", "sga", "pso", "qiga", "gaqpr"]
POPULATION = 30
TRANSLATION_M, ROTATION_RAD = 0.2, math.radians(2.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=3900)
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--maps", nargs="+", default=["artificial", "real"])
    parser.add_argument("--methods", nargs="+", default=METHODS)
    args = parser.parse_args()
    generations = math.ceil(args.budget / POPULATION)
    print(f"budget {args.budget}, population {POPULATION}, {args.seeds} seeds, global problems, field objective")
    print(f"{'map':<11} {'method':<15} {'success':>8} {'evals/run':>10} {'evals/s':>9} {'s/run':>7}")
    for map_name in args.maps:
        problem = slambench.load_problem(map_name, "global")
        for method in args.methods:
            successes, evaluations, seconds = 0, [], 0.0
            for seed in range(args.seeds):
                run_problem = problem.fresh()
                started = time.perf_counter()
                reports = list(
                    iterate(
                        create(method),
                        run_problem,
                        np.random.default_rng(seed),
                        population=POPULATION,
                        generations=generations,
                        budget=args.budget,
                    )
                )
                seconds += time.perf_counter() - started
                pose = reports[-1].best_so_far_pose
                evaluations.append(run_problem.evaluations)
                successes += bool(
                    np.hypot(*(pose[:2] - problem.truth[:2])) <= TRANSLATION_M
                    and abs(wrap_angle(pose[2] - problem.truth[2])) <= ROTATION_RAD
                )
            print(
                f"{map_name:<11} {method:<15} {successes:>4}/{args.seeds:<3} {np.mean(evaluations):>10.0f}"
                f" {sum(evaluations) / seconds:>9.0f} {seconds / args.seeds:>7.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
