"""The paper's future work: a population method finds the region, then ICP refines from its best.

The global stage is any registered population method (`global`, default pso, with `global_params`),
set up on the run's Generator exactly as the method alone would be, with `switch` x budget
evaluations for its budget: for one seed its reports are bit-identical to that method's run on that
budget. It stops as the loop would stop it (its budget reached, or its own stop). The local stage is
ICP (`local_params`, validated as multistart-icp's: `variant: standard` by default) from the global
stage's best-so-far pose, then, each time a descent converges, from the next best pose the global
stage evaluated that is distinct from every start used so far (farther than `distinct_m` or
`distinct_rad`), until the budget is spent or the candidates run out (then it finishes early and
its row's evaluations say how many it used). The best-so-far is over both stages.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

from slambench.algorithms.base import (
    Algorithm,
    AlgorithmParams,
    StepReport,
    create,
    register,
    registered,
    validate_params,
)
from slambench.algorithms.multistart_icp import EVALUATIONS_PER_ITERATION, RestartingIcp, RestartParams, iterations_for
from slambench.algorithms.tracking import BestSoFar
from slambench.errors import SlambenchError
from slambench.geometry import wrap_angle
from slambench.search.problem import Problem

DEFAULT_GENERATIONS = 130  # the budget of a run set up without one: the paper's generations x population


class RecordingProblem:
    """The problem as the global stage sees it: the same in every respect, and it keeps every evaluated pose."""

    def __init__(self, problem: Problem) -> None:
        self._problem = problem
        self.poses: list[np.ndarray] = []
        self.errors: list[np.ndarray] = []

    def error(self, poses: np.ndarray) -> np.ndarray:
        errors = self._problem.error(poses)
        self.poses.append(np.atleast_2d(np.asarray(poses, dtype=float)).copy())
        self.errors.append(np.asarray(errors, dtype=float).copy())
        return errors

    def __getattr__(self, name: str) -> Any:
        return getattr(self._problem, name)


def distinct_starts(
    first: np.ndarray, poses: np.ndarray, errors: np.ndarray, distinct_m: float, distinct_rad: float
) -> Iterator[np.ndarray]:
    """`first`, then `poses` in increasing error (ties: in evaluation order), skipping any pose within
    `distinct_m` and `distinct_rad` of a pose already given."""
    chosen = [np.asarray(first, dtype=float)]
    yield chosen[0]
    for index in np.argsort(errors, kind="stable"):
        pose = poses[index]
        given = np.array(chosen)
        near = (np.hypot(*(given[:, :2] - pose[:2]).T) <= distinct_m) & (
            np.abs(wrap_angle(given[:, 2] - pose[2])) <= distinct_rad
        )
        if not near.any():
            chosen.append(pose.copy())
            yield chosen[-1]


@register("hybrid")
class Hybrid(Algorithm):
    version = "1"  # bump when a run with the same parameters and seed could change
    population_method = False

    class Params(AlgorithmParams):
        global_method: str = Field("pso", alias="global", description="a registered population method")
        global_params: dict[str, Any] = Field(default_factory=dict, description="the global method's parameters")
        switch: float = Field(2 / 3, gt=0.0, lt=1.0, description="fraction of the budget the global stage spends")
        local: Literal["icp"] = "icp"
        local_params: dict[str, Any] = Field(default_factory=dict, description="ICP's: variant, tolerance, ...")
        distinct_m: float = Field(0.5, ge=0.0, description="restart poses differ by more than this in translation")
        distinct_rad: float = Field(0.1, ge=0.0, description="... or by more than this in rotation")

        @model_validator(mode="after")
        def _stages(self):
            methods = registered()
            population_methods = [name for name, cls in methods.items() if cls.population_method]
            if self.global_method not in population_methods:
                raise ValueError(
                    f"global: {self.global_method!r} is not a registered population method; "
                    f"known: {', '.join(population_methods)}"
                )
            try:
                validate_params(methods[self.global_method], self.global_params)
                RestartParams(**self.local_params)
            except SlambenchError as error:
                raise ValueError(f"global_params: {error}") from None
            except ValidationError as error:
                raise ValueError(f"local_params: {error.errors()[0]['loc'][0]}: {error.errors()[0]['msg']}") from None
            return self

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.close()
        self.population = population
        self.budget = budget if budget is not None else DEFAULT_GENERATIONS * population
        self.global_budget = max(1, round(self.config.switch * self.budget))
        self.recorder = RecordingProblem(problem)
        self.global_stage = create(self.config.global_method, self.config.global_params)
        self.global_stage.setup(self.recorder, rng, population=population, budget=self.global_budget)
        self.local_config = RestartParams(**self.config.local_params)
        self.problem = problem
        self.restarts: RestartingIcp | None = None  # the local stage, once it has begun
        self.best = BestSoFar()
        self.finished = False

    def step(self) -> StepReport:
        if self.restarts is None:
            return self.global_step()
        iterations = iterations_for(self.best.evaluations, self.population, self.budget)
        poses, errors = self.restarts.run(iterations)
        report = self.best.report(poses, errors, evaluations=EVALUATIONS_PER_ITERATION * errors.size)
        self.finished = self.restarts.exhausted
        return report

    def global_step(self) -> StepReport:
        spent = self.best.evaluations
        report = self.global_stage.step()
        self.best.error, self.best.pose = report.best_so_far_error, report.best_so_far_pose.copy()
        self.best.evaluations = report.evaluations
        if self.global_stage.finished or report.evaluations >= self.global_budget or report.evaluations <= spent:
            self.start_local()
        return report

    def start_local(self) -> None:
        """End the global stage and begin ICP from its best-so-far pose, the distinct next best after it."""
        self.global_stage.close()
        recorded = self.recorder
        poses = np.concatenate(recorded.poses) if recorded.poses else np.empty((0, 3))
        errors = np.concatenate(recorded.errors) if recorded.errors else np.empty(0)
        starts = distinct_starts(self.best.pose, poses, errors, self.config.distinct_m, self.config.distinct_rad)
        self.restarts = RestartingIcp(
            self.problem,
            next(starts),
            lambda: next(starts, None),
            variant=self.local_config.variant,
            tolerance=self.local_config.tolerance,
            max_iterations=self.local_config.max_iterations,
        )
        if self.best.evaluations >= self.budget:
            self.finished = True

    def helper_cpu_s(self) -> float:
        stage = getattr(self, "global_stage", None)
        return 0.0 if stage is None else stage.helper_cpu_s()

    def close(self) -> None:
        stage = getattr(self, "global_stage", None)
        if stage is not None:
            stage.close()
