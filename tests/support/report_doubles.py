"""A scripted test-double method for the report tests, a plugin (SLAMBENCH_PLUGINS=support.report_doubles).

`report-script` follows, for seed s, the step plan `plan[s % len(plan)]`, one population of evaluations a step:
- "hit@G": from step G on, its best-so-far pose is the ground truth (until then 3 m off);
- "miss": never near the truth, to the end of the budget;
- "stop@G": stops (finished) after step G without a hit, as ICP does when it converges;
- "raise@G": raises at step G (a crash: a failed run);
- "hang": its first step sleeps a minute (past the grid's timeout_s: a failed run "timed out");
- "leave@G@H": at the truth from step G, then from step H at a pose 3 m off with a lower E (it hit, then left).
The seed is read from the run's random stream (its SeedSequence's entropy is the grid's seed).
"""

from __future__ import annotations

import time

import numpy as np

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register

OFF = np.array([3.0, 0.0, 0.0])  # far from the truth: outside every pose target


class Scripted(Algorithm):
    version = "1"

    class Params(AlgorithmParams):
        plan: list[str]

    def setup(self, problem, rng: np.random.Generator, population: int = 30, budget: int | None = None) -> None:
        seed = int(rng.bit_generator.seed_seq.entropy)
        action, *steps = self.config.plan[seed % len(self.config.plan)].split("@")
        self.action, self.steps = action, [int(step) for step in steps]
        self.truth, self.population = np.asarray(problem.truth, dtype=float), population
        self.generation = self.evaluations = 0

    def step(self) -> StepReport:
        self.generation += 1
        if self.action == "raise" and self.generation >= self.steps[0]:
            raise RuntimeError("deliberate crash of the test double")
        if self.action == "hang":
            time.sleep(60.0)
        self.evaluations += self.population
        at_truth = (self.action == "hit" and self.generation >= self.steps[0]) or (
            self.action == "leave" and self.steps[0] <= self.generation < self.steps[1]
        )
        left = self.action == "leave" and self.generation >= self.steps[1]
        error = 1.0 if at_truth else 0.5 if left else 100.0  # best-so-far E never rises
        if self.action == "stop" and self.generation >= self.steps[0]:
            self.finished = True
        pose = self.truth if at_truth else self.truth + OFF
        return StepReport(error, error, error, pose.copy(), self.evaluations)


register("report-script")(Scripted)
