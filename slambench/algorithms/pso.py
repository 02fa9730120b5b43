"""Particle swarm optimisation (Kennedy and Eberhart 1995, no inertia weight), as the paper's authors ran it.

`variant: paper` draws ONE random number per term per particle, clamps the velocity's Euclidean norm
to Vmax and never clamps positions to the box; `variant: standard` draws one number per dimension
and clips positions to the box.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.space import Tune
from slambench.search.problem import Problem

# The authors' Vmax when the grid does not set one: the whole map for the global problem, centimetres locally.
DEFAULT_VMAX = {"global": 1.0, "local": 0.01}


def clamp_norm(velocities: np.ndarray, vmax: float) -> np.ndarray:
    """Each row scaled down to Euclidean norm `vmax` if it is longer."""
    norms = np.linalg.norm(velocities, axis=1)
    too_long = norms > vmax
    scale = np.ones_like(norms)
    scale[too_long] = vmax / norms[too_long]
    return velocities * scale[:, None]


@register("pso")
class ParticleSwarm(Algorithm):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        c1: Annotated[float, Tune(0.0, 4.0)] = Field(2.0, ge=0.0, description="cognitive coefficient")
        c2: Annotated[float, Tune(0.0, 4.0)] = Field(2.0, ge=0.0, description="social coefficient")
        vmax: float | None = Field(None, gt=0.0, description="velocity norm limit; None: 1.0 global, 0.01 local")
        variant: Literal["paper", "standard"] = "paper"

    @property
    def stays_in_box(self) -> bool:
        return self.config.variant == "standard"

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.problem = problem
        self.rng = rng
        self.vmax = self.config.vmax if self.config.vmax is not None else DEFAULT_VMAX[problem.kind]
        self.positions = problem.lower + rng.random((population, 3)) * (problem.upper - problem.lower)
        self.velocities = self.vmax * (rng.random((population, 3)) - 0.5)
        self.personal_best = self.positions.copy()
        self.personal_best_error = np.full(population, np.inf)
        self.evaluations = 0

    def step(self) -> StepReport:
        errors = self.problem.error(self.positions)
        self.evaluations += errors.size
        improved = errors < self.personal_best_error
        self.personal_best[improved] = self.positions[improved]
        self.personal_best_error[improved] = errors[improved]
        leader = int(np.argmin(self.personal_best_error))
        global_best = self.personal_best[leader].copy()
        report = StepReport(
            best_error=float(errors.min()),
            mean_error=float(errors.mean()),
            best_so_far_error=float(self.personal_best_error[leader]),
            best_so_far_pose=global_best,
            evaluations=self.evaluations,
        )
        self.move(global_best)
        return report

    def move(self, global_best: np.ndarray) -> None:
        # The paper's r1, r2 are one number per particle, so each pull keeps its direction; the
        # standard form draws one per dimension.
        draws = (self.positions.shape[0], 1 if self.config.variant == "paper" else 3)
        r1, r2 = self.rng.random(draws), self.rng.random(draws)
        self.velocities = self.velocities + (
            self.config.c1 * r1 * (self.personal_best - self.positions)
            + self.config.c2 * r2 * (global_best - self.positions)
        )
        self.velocities = clamp_norm(self.velocities, self.vmax)
        self.positions = self.positions + self.velocities
        if self.config.variant == "standard":
            np.clip(self.positions, self.problem.lower, self.problem.upper, out=self.positions)
