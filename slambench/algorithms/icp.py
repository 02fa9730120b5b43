"""Point-to-point ICP, the paper's analytic baseline, from a uniformly random pose in the box.

Each iteration pairs every transformed scan point with its nearest map point (exact: ExactObjective.nearest),
solves the rigid alignment of the pairs in closed form with their means, and updates the pose. It reports the
configured objective at the pose the pairs were found for and counts two evaluations: the `problem.error` call
and the nearest-neighbour pass, which costs what an evaluation of E costs. It stops (`finished`) when two
successive errors differ by less than the tolerance. Under a kernel other than `squared` (slambench.search.kernels)
each pair is weighted by the kernel's IRLS weight rho'(d) / (2 d), once per iteration (the textbook robust ICP);
under `squared` the unweighted alignment runs, so a squared run is plain ICP to the bit.

`variant: paper` adds the increments to the pose (alpha += theta, (x, y) += t), as the authors' binary does,
which is exact only as theta -> 0; `variant: standard` composes them correctly.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.space import Tune
from slambench.geometry import rotation, transform_points, wrap_angle
from slambench.search.problem import Problem


def align(scan: np.ndarray, matched: np.ndarray) -> tuple[float, np.ndarray]:
    """The rotation theta and translation t minimising sum |R(theta) scan_i + t - matched_i|^2.

    The paper's equations (6) to (8) print sums where the means belong; t needs the means.
    """
    scan_mean, matched_mean = scan.mean(axis=0), matched.mean(axis=0)
    d, m = scan - scan_mean, matched - matched_mean
    theta = float(
        np.arctan2(np.sum(d[:, 0] * m[:, 1] - d[:, 1] * m[:, 0]), np.sum(d[:, 0] * m[:, 0] + d[:, 1] * m[:, 1]))
    )
    return theta, matched_mean - rotation(theta) @ scan_mean


def weighted_align(scan: np.ndarray, matched: np.ndarray, weights: np.ndarray) -> tuple[float, np.ndarray] | None:
    """`align` with each pair weighted (weighted means and cross terms); None when every weight is 0."""
    total = float(weights.sum())
    if not total > 0.0:
        return None
    scan_mean = weights @ scan / total
    matched_mean = weights @ matched / total
    d, m = scan - scan_mean, matched - matched_mean
    theta = float(
        np.arctan2(
            np.sum(weights * (d[:, 0] * m[:, 1] - d[:, 1] * m[:, 0])),
            np.sum(weights * (d[:, 0] * m[:, 0] + d[:, 1] * m[:, 1])),
        )
    )
    return theta, matched_mean - rotation(theta) @ scan_mean


def updated_pose(pose: np.ndarray, theta: float, translation: np.ndarray, variant: str) -> np.ndarray:
    """The pose after applying the increment (theta, translation) found in the world frame."""
    # paper: the authors add the increments; standard: R(theta) applies to the position too.
    position = pose[:2] + translation if variant == "paper" else rotation(theta) @ pose[:2] + translation
    return np.array([position[0], position[1], wrap_angle(pose[2] + theta)])


class Descent:
    """One ICP start: iterate() evaluates E at the current pose, then moves it by one closed-form alignment.

    Shared by `icp` (one start), `multistart-icp` and `hybrid` (many). Each iteration spends two
    evaluations: the `problem.error` call and the nearest-neighbour pass (counted on the problem).
    `converged` becomes True when two successive errors differ by less than `tolerance`.
    """

    def __init__(self, problem: Problem, pose: np.ndarray, variant: str, tolerance: float) -> None:
        self.problem = problem
        self.pose = np.asarray(pose, dtype=float).copy()
        self.variant = variant
        self.tolerance = tolerance
        self.previous_error: float | None = None
        self.iterations = 0
        self.converged = False

    def iterate(self) -> tuple[float, np.ndarray]:
        """(E at the pose before the move, that pose); the pose then moves to the alignment's result."""
        pose = self.pose.copy()
        error = float(self.problem.error(pose[None, :])[0])
        self.problem.count_evaluations(1)  # the nearest-neighbour pass below
        if self.previous_error is not None and abs(error - self.previous_error) < self.tolerance:
            self.converged = True
        self.previous_error = error
        self.iterations += 1
        world = transform_points(pose[None, :], self.problem.scan_points)[0]
        moved = self.moved(pose, world)
        if moved is None:  # no pair within the kernel's reach (truncated): nothing pulls the pose
            self.converged = True
            return error, pose
        self.pose = moved
        return error, pose

    def moved(self, pose: np.ndarray, world: np.ndarray) -> np.ndarray | None:
        """The next pose from `pose`, whose scan points in the world are `world`: point-to-point alignment to the
        nearest map points, the pairs weighted by the problem's kernel (IRLS) unless it is squared; None when no
        pair carries any weight. A subclass (plicp's) changes the metric."""
        distances, nearest = self.problem.exact.nearest(world)
        kernel = self.problem.kernel
        if kernel.is_squared:
            theta, translation = align(world, self.problem.map_points[nearest])
        else:
            aligned = weighted_align(world, self.problem.map_points[nearest], kernel.weight(distances))
            if aligned is None:
                return None
            theta, translation = aligned
        return updated_pose(pose, theta, translation, self.variant)


def uniform_pose(problem: Problem, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random pose of the problem's box (ICP's start)."""
    return problem.lower + rng.random(3) * (problem.upper - problem.lower)


@register("icp")
class IterativeClosestPoint(Algorithm):
    version = "1"  # bump when a run with the same parameters and seed could change
    population_method = False

    class Params(AlgorithmParams):
        variant: Annotated[Literal["paper", "standard"], Tune()] = "paper"
        tolerance: Annotated[float, Tune(1e-6, 1e-2, log=True)] = Field(
            5e-4, ge=0.0, description="stop when successive errors differ by less"
        )

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.problem = problem
        self.descent = self.descent_from(uniform_pose(problem, rng))
        self.best_error = np.inf
        self.best_pose = self.descent.pose.copy()
        self.evaluations = 0
        self.finished = False

    def descent_from(self, start: np.ndarray) -> Descent:
        """The one descent this run makes, from `start` (plicp's is point-to-line)."""
        return Descent(self.problem, start, self.config.variant, self.config.tolerance)

    @property
    def pose(self) -> np.ndarray:
        """The pose the next iteration evaluates."""
        return self.descent.pose

    def step(self) -> StepReport:
        error, pose = self.descent.iterate()
        self.evaluations += 2
        if error < self.best_error:
            self.best_error, self.best_pose = error, pose
        self.finished = self.descent.converged
        return StepReport(
            best_error=error,
            mean_error=error,
            best_so_far_error=self.best_error,
            best_so_far_pose=self.best_pose.copy(),
            evaluations=self.evaluations,
        )
