"""Test doubles that cheat; support.engine_doubles registers them (the `doubles` fixture, SLAMBENCH_PLUGINS).

- prior-centre: reads only the box and answers its centre (the prior's estimate), one evaluation, no search. On a
  box centred on the truth it localises every instance; on the drawn boxes it must score no better than chance.
  It takes an estimate, so it is refused where the box is centred on the truth (`prior: truth`).
- truth-reader: answers `problem.truth`, the stored pose a method must never read: the positive control of the
  conformance test that replaces the truth by NaN (its answer changes, so that test can fail).
"""

from __future__ import annotations

import numpy as np

from slambench.algorithms.base import Algorithm, StepReport


class _OneAnswer(Algorithm):
    version = "1"
    population_method = False
    deterministic = True

    def setup(self, problem, rng: np.random.Generator, population: int = 30, budget: int | None = None) -> None:
        self.problem = problem
        self.finished = False

    def answer(self) -> np.ndarray: ...

    def step(self) -> StepReport:
        pose = np.asarray(self.answer(), dtype=float)
        error = float(self.problem.error(pose[None, :])[0])
        self.finished = True
        return StepReport(error, error, error, pose.copy(), 1)


class PriorCentre(_OneAnswer):
    takes_estimate = True

    def answer(self) -> np.ndarray:
        return 0.5 * (np.asarray(self.problem.lower) + np.asarray(self.problem.upper))


class TruthReader(_OneAnswer):
    def answer(self) -> np.ndarray:
        return np.asarray(self.problem.truth, dtype=float)
