"""Random search: every generation `population` poses drawn uniformly in the box; the floor any method must beat."""

from __future__ import annotations

import numpy as np

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.tracking import BestSoFar
from slambench.search.problem import Problem


@register("random")
class RandomSearch(Algorithm):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        pass

    stays_in_box = True

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.problem = problem
        self.rng = rng
        self.population = population
        self.best = BestSoFar()

    def step(self) -> StepReport:
        lower, upper = self.problem.lower, self.problem.upper
        # Clipped because lower + u * (upper - lower) can round one ulp past upper.
        poses = np.clip(lower + self.rng.random((self.population, 3)) * (upper - lower), lower, upper)
        return self.best.report(poses, self.problem.error(poses))
