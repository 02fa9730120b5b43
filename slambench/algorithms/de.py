"""Differential evolution: scipy.optimize.differential_evolution, stepped one population at a time.

scipy owns DE's loop, so it runs in a helper thread (`driven.Driven`) and every population it asks
for is evaluated by `step()` with `problem.error`. The settings make it the grid's method on the
grid's budget: the initial population is the grid's (`population` poses drawn uniformly in the box
from the run's Generator), `updating="deferred"` with `vectorized=True` (one whole population per
objective call), no polishing, tolerances 0 (it runs until `maxiter`), and maxiter =
ceil(budget / population) - 1, so it spends (maxiter + 1) x population evaluations, the budget to
within one population, and then `finished`. scipy's own randomness comes from a Generator seeded
with an integer drawn from the run's. scipy keeps every trial vector in the box.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.driven import Driven
from slambench.algorithms.space import Tune
from slambench.algorithms.tracking import BestSoFar
from slambench.errors import SlambenchError
from slambench.search.problem import Problem

SCIPY_MAXITER = 1000  # scipy's default, for a run set up without a budget
SCIPY_MIN_POPULATION = 5  # scipy refuses a smaller initial population

Strategy = Literal[
    "best1bin", "best1exp", "rand1bin", "rand1exp", "rand2bin", "rand2exp",
    "randtobest1bin", "randtobest1exp", "currenttobest1bin", "currenttobest1exp", "best2bin", "best2exp",
]  # fmt: skip


@register("de")
class DifferentialEvolution(Algorithm):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        strategy: Annotated[Strategy, Tune()] = "best1bin"
        mutation_min: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.5, ge=0.0, lt=2.0, description="differential weight F, low end of dithering"
        )
        mutation_max: Annotated[float, Tune(1.0, 1.9)] = Field(
            1.0, ge=0.0, lt=2.0, description="F, high end (= mutation_min: constant F)"
        )
        recombination: Annotated[float, Tune()] = Field(0.7, ge=0.0, le=1.0, description="crossover probability CR")

        @model_validator(mode="after")
        def _ordered(self):
            if self.mutation_min > self.mutation_max:
                raise ValueError(f"mutation_min {self.mutation_min} exceeds mutation_max {self.mutation_max}")
            return self

    stays_in_box = True

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        if population < SCIPY_MIN_POPULATION:
            raise SlambenchError(f"de needs a population of at least {SCIPY_MIN_POPULATION}, not {population}")
        self.close()  # a second setup on the same object ends the first run's helper
        self.problem = problem
        self.best = BestSoFar()
        self.finished = False
        self.init = problem.lower + rng.random((population, 3)) * (problem.upper - problem.lower)
        self.maxiter = SCIPY_MAXITER if budget is None else max(0, math.ceil(budget / population) - 1)
        self.driver = Driven(self.solver(int(rng.integers(2**63))), name="slambench-de")
        self.pending: np.ndarray | None = None

    def solver(self, seed: int):
        # A closure over plain values, not over self: the helper thread must not keep the algorithm alive.
        from scipy.optimize import differential_evolution  # imported on use: scipy.optimize is slow to import

        bounds = list(zip(self.problem.lower, self.problem.upper, strict=True))
        init, maxiter, config = self.init.copy(), self.maxiter, self.config

        def solve(objective):
            return differential_evolution(
                lambda x: objective(np.ascontiguousarray(x.T)),  # vectorized: x is (3, S)
                bounds,
                strategy=config.strategy,
                maxiter=maxiter,
                popsize=init.shape[0],  # ignored by scipy when init is an array; stated for the reader
                tol=0.0,
                atol=0.0,
                mutation=(config.mutation_min, config.mutation_max)
                if config.mutation_min < config.mutation_max
                else config.mutation_min,
                recombination=config.recombination,
                rng=np.random.default_rng(seed),
                polish=False,
                init=init,
                updating="deferred",
                vectorized=True,
            )

        return solve

    def step(self) -> StepReport:
        poses = self.pending if self.pending is not None else self.driver.next_request()
        if poses is None:
            raise SlambenchError("de was stepped after it finished")
        try:
            errors = self.problem.error(poses)
        except BaseException:
            self.close()
            raise
        report = self.best.report(poses, errors)
        self.driver.answer(errors)
        # Wait for scipy's next population, or its return: then the run is over and its thread ended.
        self.pending = self.driver.next_request()
        self.finished = self.pending is None
        return report

    def helper_cpu_s(self) -> float:
        return self.driver.helper_cpu_s if hasattr(self, "driver") else 0.0

    def close(self) -> None:
        driver = getattr(self, "driver", None)
        if driver is not None:
            driver.close()
