"""ICP restarted from a new uniform random pose of the box each time it converges or runs too long.

Each start is icp.py's iteration (`Descent`); a start ends when two successive errors differ by less
than `tolerance` or after `max_iterations` iterations, and the next begins at once, until the budget
is spent. The best-so-far is over all starts. One step runs population // 2 iterations (two
evaluations each: E and the nearest-neighbour pass), so its rows line up with a population method's;
the last step runs only what the budget has left.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.icp import Descent, uniform_pose
from slambench.algorithms.space import Tune
from slambench.algorithms.tracking import BestSoFar
from slambench.search.problem import Problem

EVALUATIONS_PER_ITERATION = 2


class RestartingIcp:
    """ICP descents one after the other: from `first`, then from each pose `next_start()` gives.

    `next_start()` returning None means there is no further start: `exhausted` becomes True when the
    last descent ends (hybrid's list of candidates; multistart-icp's random starts never run out).
    """

    def __init__(
        self,
        problem: Problem,
        first: np.ndarray,
        next_start: Callable[[], np.ndarray | None],
        *,
        variant: str,
        tolerance: float,
        max_iterations: int,
    ) -> None:
        self.problem = problem
        self.next_start = next_start
        self.variant, self.tolerance, self.max_iterations = variant, tolerance, max_iterations
        self.starts: list[np.ndarray] = []  # the pose each descent began at
        self.lengths: list[int] = []  # iterations of each descent that has ended
        self.exhausted = False
        self.begin(first)

    def begin(self, pose: np.ndarray | None) -> None:
        if pose is None:
            self.exhausted = True
            return
        self.starts.append(np.array(pose, dtype=float))
        self.descent = Descent(self.problem, pose, self.variant, self.tolerance)

    def run(self, iterations: int) -> tuple[np.ndarray, np.ndarray]:
        """(poses (n, 3), errors (n,)) of up to `iterations` iterations; fewer only once exhausted."""
        poses, errors = [], []
        while len(errors) < iterations and not self.exhausted:
            error, pose = self.descent.iterate()
            poses.append(pose)
            errors.append(error)
            if self.descent.converged or self.descent.iterations >= self.max_iterations:
                self.lengths.append(self.descent.iterations)
                self.begin(self.next_start())
        return np.array(poses, dtype=float).reshape(-1, 3), np.array(errors, dtype=float)


class RestartParams(AlgorithmParams):
    variant: Literal["paper", "standard"] = "standard"
    tolerance: Annotated[float, Tune(1e-6, 1e-2, log=True)] = Field(
        5e-4, ge=0.0, description="a start ends when successive errors differ by less"
    )
    max_iterations: Annotated[int, Tune(5, 200, log=True)] = Field(
        130, ge=1, description="a start ends after this many iterations"
    )


def iterations_for(evaluations: int, population: int, budget: int | None) -> int:
    """ICP iterations of one step: population // 2 (at least 1), or what the budget has left if less."""
    iterations = max(1, population // EVALUATIONS_PER_ITERATION)
    if budget is not None and budget > evaluations:
        iterations = min(iterations, math.ceil((budget - evaluations) / EVALUATIONS_PER_ITERATION))
    return iterations


@register("multistart-icp")
class MultistartIcp(Algorithm):
    version = "1"  # bump when a run with the same parameters and seed could change
    Params = RestartParams
    population_method = False

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.population, self.budget = population, budget
        self.best = BestSoFar()
        self.restarts = RestartingIcp(
            problem,
            uniform_pose(problem, rng),
            lambda: uniform_pose(problem, rng),
            variant=self.config.variant,
            tolerance=self.config.tolerance,
            max_iterations=self.config.max_iterations,
        )

    def step(self) -> StepReport:
        iterations = iterations_for(self.best.evaluations, self.population, self.budget)
        poses, errors = self.restarts.run(iterations)
        return self.best.report(poses, errors, evaluations=EVALUATIONS_PER_ITERATION * errors.size)
