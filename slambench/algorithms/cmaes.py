"""CMA-ES (Hansen's `cma` package, pycma) with IPOP restarts, in box-normalised coordinates.

The search runs in u in [0, 1]^3, pose = lower + u * (upper - lower), with pycma's bound handling of
[0, 1] and sigma0 = 0.25: a quarter of the box along every axis. Normalising rather than passing
CMA_stds keeps pycma's own defaults (bounds, tolerances such as tolx) meaningful on axes whose units
differ by orders of magnitude (a 100 m map against 2 pi radians), and every pose pycma returns lies
in the box.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.space import Tune
from slambench.algorithms.tracking import BestSoFar
from slambench.search.problem import Problem

QUIET = {"verbose": -9, "verb_log": 0, "verb_disp": 0}


@register("cmaes")
class CmaEs(Algorithm):
    """One `step()` is one ask/tell generation of pycma, restarted (IPOP) while budget remains.

    When pycma stops (its tolerances, stagnation, flat fitness) and budget remains, it restarts from a new
    uniform point of the box with the population multiplied by `popsize_factor` (IPOP, Auger and Hansen 2005;
    2 by default). The first population is the grid's. A generation that would end more than a population
    past the budget is not started: the last step instead asks the current distribution for exactly what is
    left, evaluates it and does not tell (the run ends there), so a run spends its budget exactly whenever a
    restart grew past the grid's population.

    Randomness: each start draws an integer from the run's Generator, passes it as pycma's `seed` and seeds
    with it the private Generator that pycma samples with (its `randn` option). With pycma's default sampler
    that seed would go to numpy's global state, which two runs in one process share; given a `randn`, pycma
    records the seed and samples only through it.
    """

    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        sigma0: Annotated[float, Tune(0.01, 1.0, log=True)] = Field(
            0.25, gt=0.0, le=1.0, description="initial step size, as a fraction of the box"
        )
        popsize_factor: Annotated[float, Tune(1.0, 4.0)] = Field(
            2.0, ge=1.0, description="population growth at each restart (IPOP)"
        )

    stays_in_box = True

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.problem = problem
        self.rng = rng
        self.population = population
        self.budget = budget
        self.best = BestSoFar()
        self.popsizes: list[int] = []  # each start's population, in order (restarts are the later ones)
        self.strategy = self.start(population)

    def start(self, popsize: int):  # -> cma.CMAEvolutionStrategy
        import cma  # imported here: it costs most of a second, and only CMA-ES runs need it

        seed = int(self.rng.integers(1, 2**31))  # pycma reads a seed of 0 as "from the clock"
        sampler = np.random.default_rng(seed)
        options = {
            **QUIET,
            "popsize": popsize,
            "bounds": [0.0, 1.0],
            "seed": seed,
            "randn": lambda *shape: sampler.standard_normal(shape),
        }
        x0 = self.rng.random(3)
        self.popsizes.append(popsize)
        return cma.CMAEvolutionStrategy(x0, self.config.sigma0, options)

    def step(self) -> StepReport:
        if self.strategy.stop():
            self.strategy = self.start(math.ceil(self.popsizes[-1] * self.config.popsize_factor))
        remaining = math.inf if self.budget is None else self.budget - self.best.evaluations
        popsize = self.strategy.popsize
        if 0 < remaining < popsize - self.population + 1:
            # The full generation would overshoot the budget by a population or more: spend what is left.
            solutions = self.strategy.ask(number=int(remaining))
            return self.evaluate(solutions)
        solutions = self.strategy.ask()
        report = self.evaluate(solutions)
        self.strategy.tell(solutions, self.last_errors.tolist())
        return report

    def evaluate(self, solutions: list[np.ndarray]) -> StepReport:
        lower, upper = self.problem.lower, self.problem.upper
        poses = np.clip(lower + np.clip(np.asarray(solutions), 0.0, 1.0) * (upper - lower), lower, upper)
        self.last_errors = self.problem.error(poses)
        return self.best.report(poses, self.last_errors)
