"""Test doubles for the engine tests, importable as a plugin (SLAMBENCH_PLUGINS=support.engine_doubles).

- engine-walk: a seeded random search over the box, optionally sleeping `delay_s` per generation;
- engine-fail: raises at its second generation;
- engine-gate: like engine-walk, but each generation waits until the file `gate` exists (the test opens it);
- engine-crash: kills the process it runs in (a worker dying of something the run cannot catch);
- prior-centre and truth-reader: the cheats of support.prior_doubles (the box's centre, the stored truth).
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from support.prior_doubles import PriorCentre, TruthReader


class RandomWalk(Algorithm):
    version = "1"

    class Params(AlgorithmParams):
        delay_s: float = Field(0.0, ge=0.0)

    def setup(self, problem, rng: np.random.Generator, population: int = 30, budget: int | None = None) -> None:
        self.problem, self.rng, self.population = problem, rng, population
        self.best_error, self.best_pose = np.inf, problem.lower.copy()
        self.evaluations = 0

    def step(self) -> StepReport:
        self.wait()
        poses = self.problem.lower + self.rng.random((self.population, 3)) * (self.problem.upper - self.problem.lower)
        errors = self.problem.error(poses)
        self.evaluations += len(poses)
        if errors.min() < self.best_error:
            self.best_error, self.best_pose = float(errors.min()), poses[int(np.argmin(errors))].copy()
        return StepReport(
            float(errors.min()), float(errors.mean()), self.best_error, self.best_pose.copy(), self.evaluations
        )

    def wait(self) -> None:
        time.sleep(self.config.delay_s)


class Failing(RandomWalk):
    def step(self) -> StepReport:
        if self.evaluations:
            raise RuntimeError("deliberate failure of the test double")
        return super().step()


class Gated(RandomWalk):
    class Params(AlgorithmParams):
        gate: str

    def wait(self) -> None:
        deadline = time.monotonic() + 60
        while not Path(self.config.gate).exists():
            if time.monotonic() > deadline:
                raise TimeoutError("the test never opened the gate")
            time.sleep(0.01)


class Crashing(RandomWalk):
    def step(self) -> StepReport:
        os._exit(3)


register("engine-walk")(RandomWalk)
register("engine-fail")(Failing)
register("engine-gate")(Gated)
register("engine-crash")(Crashing)
register("prior-centre")(PriorCentre)
register("truth-reader")(TruthReader)
