"""Cartographer's fast correlative scan matcher (Hess et al. 2016, section V; Olson 2009), then a local refinement.

The map is a probability grid (slambench.search.probability_grid: hits blurred by a Gaussian of the grid's
resolution, 5 cm by default) with its precomputation stack (7 levels: windows of 1 to 64 cells). The discrete
poses are those of Hess et al.:
- angles: the box's angle range in steps of at most delta = arccos(1 - r^2 / (2 d_max^2)) (their equation 7:
  r the resolution, d_max the scan's farthest point), evenly spaced (a full turn: n steps of 2 pi / n);
- translations: lower + r (i, j), for i, j = 0, 1, ... within the box;
- a scan point's cell at pose (i, j, angle k) is its cell at (0, 0, k) shifted by (i, j), as Cartographer
  discretises a rotated scan once per angle.
The score of a pose is the mean grid value at its scan points; a node (k, i, j, h) is the 2^h x 2^h block of
translations from (i, j) at angle k, and its score in the level-h grid bounds the score of each of its poses.
The search is their depth-first branch and bound: every angle's nodes at the top level are scored, sorted, and
searched best first; a node that does not beat the best pose found is dropped; a node that does is split in its
four children (scored, searched best first). The result is the pose of maximal score among the discrete ones
(exact on the grid: tests compare it with brute force).

Then a local refinement on the smoothed grid, as Cartographer's Ceres scan matcher does after it: the cost
sum_p (1 - M(T(q) p))^2, M the bicubic B-spline interpolation of the probability grid (scipy.ndimage), minimised
by scipy's Nelder-Mead within the box from the branch and bound's pose (at most `refine_evaluations` costs); it
is kept when its cost is lower than the discrete pose's.

Counting: one evaluation per pose scored, a node's bound included (like bnb's bounds), each refinement cost
too, and one for E (Problem.error) at the method's answer whenever that answer changes: each step reports E at
it, so outcomes and targets keep their meaning. The answer is the best discrete pose found, or, while no leaf
has been reached (the top-level nodes are still being scored), the corner pose of the best-scored node.

One step spends `batch` scores (default: the population): first the top-level nodes, in chunks, then the
depth-first search, then one step of refinement; a budget cuts it (the method then stops with the best so far).
Deterministic: the rng is not used. After a run: `complete` (the branch and bound ran to its end), `angles`,
`poses` (the number of discrete poses), `scores` (nodes scored) and `seconds` (grid, search, refinement).
"""

from __future__ import annotations

import math
import time
from typing import Annotated

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.space import Tune
from slambench.geometry import rotation, transform_points
from slambench.search import probability_grid
from slambench.search.problem import Problem

E_PER_ANSWER = 1  # the evaluation of E at a new answer


def angular_step(resolution: float, max_range: float) -> float:
    """Hess et al.'s equation 7: the angle that moves the scan's farthest point by at most one cell."""
    if max_range <= resolution:
        return math.pi / 2
    return math.acos(1.0 - resolution * resolution / (2.0 * max_range * max_range))


def search_angles(lower: float, upper: float, step: float) -> np.ndarray:
    """Evenly spaced angles over [lower, upper], at most `step` apart; a full turn without its duplicate end."""
    extent = upper - lower
    if extent >= 2.0 * math.pi - 1e-12:
        count = math.ceil(2.0 * math.pi / step)
        return lower + np.arange(count) * (2.0 * math.pi / count)
    if extent <= 0.0:
        return np.array([lower])
    return np.linspace(lower, upper, math.ceil(extent / step) + 1)


@register("csm")
class CorrelativeScanMatcher(Algorithm):
    class Params(AlgorithmParams):
        resolution_m: Annotated[float, Tune(0.02, 0.2, log=True)] = Field(
            0.05, gt=0.0, le=1.0, description="the probability grid's cell (Cartographer)"
        )
        levels: Annotated[int, Tune(3, 10)] = Field(
            7, ge=1, le=12, description="precomputation stack depth (Cartographer: 7)"
        )
        sigma_m: Annotated[float | None, Tune(0.01, 0.3, log=True)] = Field(
            None, gt=0.0, description="the hits' Gaussian blur (default: the resolution)"
        )
        angular_step_deg: Annotated[float | None, Tune(0.1, 5.0, log=True)] = Field(
            None, gt=0.0, le=90.0, description="the angle step (default: Hess et al.'s, from the farthest point)"
        )
        batch: int | None = Field(None, ge=4, description="poses scored per step (default: the population)")
        refine_evaluations: Annotated[int, Tune(0, 400)] = Field(
            200, ge=0, description="at most this many costs in the local refinement"
        )

    version = "1"  # bump when a run with the same parameters and seed could change
    deterministic = True
    population_method = False  # a search over discrete poses, not a population
    stays_in_box = True

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        del rng  # deterministic
        config = self.config
        started = time.perf_counter()
        self.problem = problem
        self.budget = budget
        self.spend_cap = None if budget is None else budget + population - 1  # the loop's contract
        self.batch = max(4, config.batch or population)
        resolution = config.resolution_m
        self.grid, self.grid_source = probability_grid.grid_for(
            problem.map_points, resolution, config.levels, config.sigma_m or resolution
        )
        self.seconds = {"grid": time.perf_counter() - started, "search": 0.0, "refinement": 0.0}
        self.lower = np.asarray(problem.lower, dtype=float)
        self.upper = np.asarray(problem.upper, dtype=float)
        scan = np.asarray(problem.scan_points, dtype=float)
        max_range = float(np.hypot(scan[:, 0], scan[:, 1]).max()) if len(scan) else 0.0
        step = math.radians(config.angular_step_deg) if config.angular_step_deg else angular_step(resolution, max_range)
        self.angle_values = search_angles(self.lower[2], self.upper[2], step)
        self.nx_poses, self.ny_poses = (
            int(math.floor((self.upper[d] - self.lower[d]) / resolution + 1e-9)) + 1 for d in (0, 1)
        )
        self.base = self._rotated_cells(scan)
        self.roots = self._root_nodes()
        self.root_scores = np.empty(len(self.roots))
        self.roots_scored = 0
        self.best_root = -1  # the best-scored top-level node so far
        self.stack = np.empty((len(self.roots) + 4 * config.levels + 4, 4), dtype=np.int64)
        self.stack_scores = np.empty(len(self.stack))
        self.size = 0
        self.best = np.array([-math.inf, -1.0, -1.0, -1.0])  # (score, k, i, j) of the best leaf
        self.phase = "roots"
        self.complete = False
        self.scores = 0
        self.evaluations = 0
        self.finished = False
        self.answer: np.ndarray | None = None  # the pose the method returns now
        self._answered: np.ndarray | None = None  # the answer whose E was last evaluated
        self.step_target = 0
        self.answer_error = math.inf
        self.best_error = math.inf
        self.best_pose = 0.5 * (self.lower + self.upper)

    @property
    def angles(self) -> int:
        return len(self.angle_values)

    @property
    def poses(self) -> int:
        return self.angles * self.nx_poses * self.ny_poses

    def pose_of(self, k: int, i: int, j: int) -> np.ndarray:
        """The discrete pose (i, j, angle k)."""
        r = self.grid.resolution
        return np.array([self.lower[0] + i * r, self.lower[1] + j * r, self.angle_values[k]])

    def _rotated_cells(self, scan: np.ndarray) -> np.ndarray:
        """(angles, points, 2) int64: the cells of the scan rotated by each angle, at the box's lower corner."""
        cells = np.empty((self.angles, len(scan), 2), dtype=np.int64)
        for k, angle in enumerate(self.angle_values):
            cells[k] = self.grid.cells(scan @ rotation(angle).T + self.lower[:2])
        return cells

    def _root_nodes(self) -> np.ndarray:
        top = self.config.levels - 1
        width = 1 << top
        k, i, j = np.meshgrid(
            np.arange(self.angles),
            np.arange(0, self.nx_poses, width),
            np.arange(0, self.ny_poses, width),
            indexing="ij",
        )
        return np.column_stack([k.ravel(), i.ravel(), j.ravel(), np.full(k.size, top)]).astype(np.int64)

    # -- the search ---------------------------------------------------------------------------------

    def _spend(self, count: int) -> None:
        self.problem.count_evaluations(count)
        self.evaluations += count
        self.scores += count

    def _room(self) -> int:
        """Scores this step may still spend, one evaluation of E kept for the answer."""
        target = self.step_target
        if self.spend_cap is not None:
            target = min(target, self.spend_cap - E_PER_ANSWER)
        return max(0, target - self.evaluations)

    def _score_roots(self) -> None:
        count = min(len(self.roots) - self.roots_scored, self._room())
        if count <= 0:
            return
        chunk = slice(self.roots_scored, self.roots_scored + count)
        probability_grid.score_nodes(self.grid.values, self.base, self.roots[chunk], self.root_scores[chunk])
        self._spend(count)
        self.roots_scored += count
        best = chunk.start + int(np.argmax(self.root_scores[chunk]))
        if self.best_root < 0 or self.root_scores[best] > self.root_scores[self.best_root]:
            self.best_root = best  # no leaf yet: the answer is the corner of the best-scored node
            k, i, j, _ = self.roots[best]
            self.answer = self.pose_of(k, i, j)
        if self.roots_scored == len(self.roots):
            order = np.argsort(self.root_scores, kind="stable")  # ascending: the best on top of the stack
            self.size = len(order)
            self.stack[: self.size] = self.roots[order]
            self.stack_scores[: self.size] = self.root_scores[order]
            self.phase = "search"

    def _search(self) -> None:
        room = self._room()
        if room < 4:
            return
        self.size, spent = probability_grid.depth_first(
            self.grid.values,
            self.base,
            self.stack,
            self.stack_scores,
            self.size,
            self.best,
            room,
            self.nx_poses,
            self.ny_poses,
        )
        self._spend(int(spent))
        if self.best[1] >= 0:
            self.answer = self.pose_of(int(self.best[1]), int(self.best[2]), int(self.best[3]))
        if self.size == 0:
            self.complete = True
            self.phase = "refine" if self.config.refine_evaluations > 0 else "done"

    def _refine(self) -> None:
        limit = self.config.refine_evaluations
        if self.spend_cap is not None:
            limit = min(limit, self.spend_cap - E_PER_ANSWER - self.evaluations)
        self.phase = "done"
        if limit < 8 or self.answer is None:
            return
        coefficients = self.grid.spline()
        scan = self.problem.scan_points
        count = 0

        def cost(q: np.ndarray) -> float:
            nonlocal count
            if count >= limit:
                return math.inf  # past the limit nothing more is scored (Nelder-Mead may overshoot maxfev)
            count += 1
            values = self.grid.smooth(coefficients, transform_points(q, scan)[0])
            return float(np.square(1.0 - values).sum())

        start = self.answer.copy()
        start_cost = cost(start)
        r = self.grid.resolution
        steps = np.array([r, r, max(r / max(1e-9, float(np.hypot(*scan.T).mean())), 1e-4)])
        simplex = np.clip(np.vstack([start, start + np.diag(steps)]), self.lower, self.upper)
        from scipy.optimize import minimize  # imported on use: `slambench status` imports every algorithm

        # The answer may lie on a wrapped angle just past the box (a global search's last angular step): SciPy
        # clips its start into the bounds anyway, and warns; it is clipped here, the same start, without the warning.
        result = minimize(
            cost,
            np.clip(start, self.lower, self.upper),
            method="Nelder-Mead",
            bounds=list(zip(self.lower, self.upper, strict=True)),
            options={"initial_simplex": simplex, "maxfev": limit, "xatol": 1e-5, "fatol": 1e-9},
        )
        self._spend(count)
        refined = np.clip(np.asarray(result.x, dtype=float), self.lower, self.upper)
        if float(result.fun) < start_cost:
            self.answer = refined

    def step(self) -> StepReport:
        started = time.perf_counter()
        self.step_target = self.evaluations + self.batch
        phase = self.phase
        if phase == "roots":
            self._score_roots()
        elif phase == "search":
            self._search()
        elif phase == "refine":
            self._refine()
        self.seconds["refinement" if phase == "refine" else "search"] += time.perf_counter() - started
        if self.phase == "done":
            self.finished = True
        elif self.spend_cap is not None and self.evaluations + 4 + E_PER_ANSWER > self.spend_cap:
            self.finished = self.budget_spent = True  # the next node's children would overrun the budget
        if self.answer is not None and not np.array_equal(self.answer, self._answered):
            self.answer_error = float(self.problem.error(self.answer[None, :])[0])
            self.evaluations += E_PER_ANSWER
            self._answered = self.answer.copy()
            if self.answer_error < self.best_error:
                self.best_error, self.best_pose = self.answer_error, self.answer.copy()
        return StepReport(
            best_error=self.answer_error,
            mean_error=self.answer_error,
            best_so_far_error=self.best_error,
            best_so_far_pose=self.best_pose.copy(),
            evaluations=self.evaluations,
        )
