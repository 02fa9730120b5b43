"""Branch and bound over (x, y, alpha): the global minimum of the exact E in the box, with a certificate.

In the spirit of Go-ICP (Yang et al.: rigorous bounds of the registration error over nested boxes of
poses, local refinement for the upper bound) and Cartographer's fast correlative matcher (Hess et al.
2016: a precomputation stack of pooled grids makes coarse nodes cheap), on our own objective.

- A node is a translation rectangle (half-widths hx, hy) times an angle interval (half-width ha). Its
  lower bound is `bnb_bounds.node_bounds`: per scan point the smallest distance to the map reachable
  over the node (pooled grids at coarse levels, exact distances minus the node's reach at fine ones),
  squared and summed; the same pass gives an upper bound of E at the node's centre (exact at fine
  nodes). A pass that reaches the pruning threshold stops there. One pass = one evaluation. Under the
  squared kernel, a node of at most two cells and COUPLED_MAX_HALF_RAD gets `bnb_coupled.coupled_bounds`
  instead (param `bound: coupled`, the default), which keeps the points together: each point's squared
  distance over the node bounded by a convex quadratic of the pose (exact where its nearest map point
  cannot change, the convex envelope's plane from its reach box's corners where it can), their sum
  minimised over the node. Near the optimum the residuals cancel in E's gradient, and the per-point
  bound's loss of about 2 h sum(d_i) would need nodes of a fraction of a millimetre there.
- Best-first: the open node with the smallest lower bound is split first (ties: the better centre),
  in two halves along its widest reach: x, y or the angle (its reach at the scan's mean range). Binary
  splits cost fewer bounds than splitting all three at once (measured: 40% fewer on the embedded real
  map, 25% on the paper's artificial one).
- Upper bounds: a centre better than the incumbent gets its exact E (one evaluation; free when the pass
  was exact) and, when it improves on it by more than the gap (a new basin), a local refinement by
  IRLS ICP on the exact E within the box (`bnb_refine`, its evaluations counted), so that pruning starts early.
  Once the queue is empty, a lattice of poses in the ball (a fifth of rho apart) and the refinement of
  its best give the minimum inside the ball; if that moves the incumbent, the search resumes.
- The certificate, mode "ball" (default): every pose of the box farther than rho (rho_m in translation
  OR rho_deg in rotation) from the returned pose has E >= (1 - gap) E(returned). Nodes pruned by their
  bound satisfy it; nodes wholly inside the rho-ball of the incumbent need no splitting (parked; put
  back when the incumbent moves). Mode "relative": no ball; every node is pruned by its bound, so the
  returned E is within `gap` of the global minimum (far more nodes near the optimum).
- After a run: `exhausted` (the queue emptied), `certified` (exhausted AND gap_reached <= gap: on noise-free
  data with an exact symmetry, nodes smaller than MIN_HALF are dropped with bounds below the threshold, the
  queue empties and the gap is not reached; then `certified` is False and `gap_reached` says what was),
  `lower_bound` (the smallest bound of any node outside the ball, or of any node in relative mode; pruned
  passes stop at the threshold, so once certified it is about (1 - gap) E), `gap_reached` = 1 - lower_bound / E,
  `nodes_expanded`, and the time split `seconds` (bounds, refinement, bookkeeping).

bnb works on the exact E whatever the grid's `objective`, and reports exact E values, under the problem's
kernel (slambench.search.kernels: rho is non-decreasing, so the lower bound of each point's distance over a
node bounds its rho below).

Deterministic: the rng is not used. A step expands nodes until it has spent `batch` evaluations
(default: the population), and never more than one population beyond the budget.
"""

from __future__ import annotations

import math
import time
from typing import Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.bnb_bounds import ExactEnergy
from slambench.algorithms.bnb_queue import NodeQueue
from slambench.search import bound_grids
from slambench.search.problem import Problem

SPLIT_RATIO = 1.0  # split the angle when its reach at the mean range is this many half-widths (measured)
MIN_HALF_M = 1e-7  # nodes smaller than this (and MIN_HALF_RAD) are not split: their bound is E to rounding
MIN_HALF_RAD = 1e-9
POLISH_STEPS = 5  # the final lattice in the ball: this many steps per radius
SIMPLEX_STEPS = 5  # the final Nelder-Mead's first simplex: a radius over this many steps per axis
REFINE_TOLERANCE = 1e-9  # a refinement stops at a step shorter than this (metres plus radians)


@register("bnb")
class BranchAndBound(Algorithm):
    class Params(AlgorithmParams):
        gap: float = Field(0.01, ge=0.0, lt=1.0, description="certified relative gap on E")
        rho_m: float = Field(0.05, ge=0.0, description="the ball's radius in translation (metres)")
        rho_deg: float = Field(0.5, ge=0.0, description="the ball's radius in rotation (degrees)")
        mode: Literal["ball", "relative"] = "ball"
        batch: int | None = Field(None, ge=1, description="evaluations per step (default: the population)")
        cell_m: float | None = Field(
            None, gt=0.0, le=1.0, description="cell of the distance grids (default: from the map's point spacing)"
        )
        refine_evaluations: int = Field(400, ge=0, description="at most this many per local refinement")
        bound: Literal["coupled", "per-point"] = Field(
            "coupled", description="small nodes' bound under the squared kernel: the coupled one too, or per point only"
        )

    version = "4"  # bump when a run with the same parameters and seed could change
    deterministic = True
    population_method = False  # expands nodes, not a population: not a global stage for hybrid

    stays_in_box = True

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        del rng  # deterministic: nothing random
        config = self.config
        self.problem = problem
        self.population = population
        self.budget = budget
        # The most a run may spend: strictly less than one population beyond the budget (the loop's contract).
        self.spend_cap = None if budget is None else budget + population - 1
        self.batch = config.batch or population
        cell = config.cell_m or bound_grids.default_cell(problem.map_points)
        self.grids, self.grid_source = bound_grids.grids_for(problem.map_points, cell)
        self.energy = ExactEnergy(problem, self.grids, coupled=config.bound == "coupled")
        self.lower = np.asarray(problem.lower, dtype=float)
        self.upper = np.asarray(problem.upper, dtype=float)
        self.rho_rad = math.radians(config.rho_deg)
        self.mean_range = float(self.energy.scan_r.mean()) if len(self.energy.scan_r) else 1.0
        self.evaluations = 0
        self.finished = False
        self.exhausted = False
        self.certified = False
        self.best_error = math.inf
        self.best_pose = 0.5 * (self.lower + self.upper)
        self.rows = np.empty((1024, 6))  # node rows (cx, cy, alpha, hx, hy, ha), by id
        self.stored = 0
        self.open = NodeQueue()  # (lower bound, centre's upper bound, id), the smallest first
        self.parked = NodeQueue()  # inside the incumbent's ball
        self.pruned_bound = math.inf  # the smallest bound of a pruned node
        self.nodes_expanded = 0
        self.seconds = {"bounds": 0.0, "refinement": 0.0, "bookkeeping": 0.0}
        self._roots = self._root_nodes()
        self._polished: np.ndarray | None = None  # the incumbent pose the last polish started from

    # -- the certificate ------------------------------------------------------------------------------

    @property
    def threshold(self) -> float:
        return (1.0 - self.config.gap) * self.best_error

    @property
    def lower_bound(self) -> float:
        """The smallest bound of E over the box outside the ball (ball mode) or over the box (relative)."""
        open_bound = self.open.min_lower()
        if len(self._roots):
            return 0.0  # part of the box has no bound yet
        return min(open_bound, self.pruned_bound)

    @property
    def gap_reached(self) -> float:
        """1 - lower_bound / E of the returned pose: at most `gap` once certified, 1 before any bound."""
        if not math.isfinite(self.best_error) or self.best_error <= 0.0:
            # E = 0 is certified by any bound once the queue emptied (every bound is >= 0)
            return 0.0 if self.exhausted and math.isfinite(self.best_error) else 1.0
        return max(0.0, 1.0 - min(self.lower_bound, self.best_error) / self.best_error)

    def _inside_ball(self, nodes: np.ndarray) -> np.ndarray:
        """Whether each node (rows) lies wholly inside the incumbent's rho-ball."""
        if self.config.mode != "ball" or not math.isfinite(self.best_error):
            return np.zeros(len(nodes), dtype=bool)
        dx = np.abs(nodes[:, 0] - self.best_pose[0]) + nodes[:, 3]
        dy = np.abs(nodes[:, 1] - self.best_pose[1]) + nodes[:, 4]
        da = np.abs(nodes[:, 2] - self.best_pose[2]) + nodes[:, 5]
        return (np.hypot(dx, dy) <= self.config.rho_m) & (da <= self.rho_rad)

    # -- the search -----------------------------------------------------------------------------------

    def _root_nodes(self) -> np.ndarray:
        """Rectangles no wider than the grids' top window, angle intervals of a matching reach."""
        extent = self.upper - self.lower
        top = self.grids.cell * (1 << (self.grids.max_level - 1))
        nx, ny = (max(1, math.ceil(extent[i] / top)) for i in (0, 1))
        hx, hy = extent[0] / (2 * nx), extent[1] / (2 * ny)
        target_half_angle = max(math.hypot(hx, hy) / max(self.mean_range, 1e-9), 1e-6)
        na = max(1, math.ceil(extent[2] / (2 * target_half_angle))) if extent[2] > 0 else 1
        ha = extent[2] / (2 * na)
        cx = self.lower[0] + hx * (2 * np.arange(nx) + 1)
        cy = self.lower[1] + hy * (2 * np.arange(ny) + 1)
        ca = self.lower[2] + ha * (2 * np.arange(na) + 1)
        grid = np.stack(np.meshgrid(cx, cy, ca, indexing="ij"), axis=-1).reshape(-1, 3)
        return np.column_stack([grid, np.tile([hx, hy, ha], (len(grid), 1))])

    def _split(self, lower: np.ndarray, upper: np.ndarray, ids: np.ndarray) -> np.ndarray:
        """The children of the popped open nodes that need splitting, two per node (`_children`); the others are
        pruned (their bound reaches the threshold), parked (inside the incumbent's ball) or dropped (smaller than
        MIN_HALF: their bound is E at their centre to rounding)."""
        nodes = self.rows[ids]
        pruned = lower >= self.threshold
        parked = ~pruned & self._inside_ball(nodes)
        tiny = (nodes[:, 3] < MIN_HALF_M) & (nodes[:, 4] < MIN_HALF_M) & (nodes[:, 5] < MIN_HALF_RAD)
        dropped = pruned | (~parked & tiny)
        if dropped.any():
            self.pruned_bound = min(self.pruned_bound, float(lower[dropped].min()))
        self.parked.push(lower[parked], upper[parked], ids[parked])
        split = ~dropped & ~parked
        self.nodes_expanded += int(split.sum())
        return self._children(nodes[split])

    def _children(self, nodes: np.ndarray) -> np.ndarray:
        """Two halves of each node (rows 2k and 2k + 1 for node k) along its widest reach: x, y (half-widths) or
        the angle (its reach at the mean range)."""
        hx, hy, ha = nodes[:, 3], nodes[:, 4], nodes[:, 5]
        rotation_reach = 2.0 * np.sin(0.5 * np.minimum(ha, math.pi)) * self.mean_range
        axis = np.where(rotation_reach >= SPLIT_RATIO * np.maximum(hx, hy), 2, np.where(hx >= hy, 0, 1))
        rows = np.arange(len(nodes))
        half = nodes[rows, 3 + axis] / 2
        children = np.repeat(nodes, 2, axis=0)
        children[2 * rows, axis] -= half
        children[2 * rows + 1, axis] += half
        children[2 * rows, 3 + axis] = half
        children[2 * rows + 1, 3 + axis] = half
        return children

    def _evaluate(self, nodes: np.ndarray) -> list[float]:
        """Bound the nodes, file them (pruned, parked or open), improve the incumbent from their centres.

        Returns the exact E of the centres computed here (the step's population for its report).
        """
        started = time.perf_counter()
        lower, upper, inexact = self.energy.bounds(nodes, self.threshold)
        self.problem.count_evaluations(len(nodes))
        self.evaluations += len(nodes)
        self.seconds["bounds"] += time.perf_counter() - started
        exact_values: list[float] = []
        best = int(np.argmin(upper))
        if upper[best] < self.best_error:
            value = float(upper[best])
            if inexact[best]:  # some point had no candidate list: the centre's exact E costs one more
                value = float(self.energy(nodes[best, None, :3])[0])
                self.problem.count_evaluations(1)
                self.evaluations += 1
            exact_values.append(value)
            if value < self.best_error:
                self._improve(nodes[best], value)
        ids = self._store(nodes)
        pruned = lower >= self.threshold
        if pruned.any():
            self.pruned_bound = min(self.pruned_bound, float(lower[pruned].min()))
        kept = ~pruned
        parked = kept & self._inside_ball(nodes)
        self.parked.push(lower[parked], upper[parked], ids[parked])
        searched = kept & ~parked
        self.open.push(lower[searched], upper[searched], ids[searched])
        return exact_values

    def _store(self, nodes: np.ndarray) -> np.ndarray:
        """Append node rows to the store (grown by doubling); their ids."""
        count = len(nodes)
        if self.stored + count > len(self.rows):
            grown = np.empty((max(2 * len(self.rows), self.stored + count), 6))
            grown[: self.stored] = self.rows[: self.stored]
            self.rows = grown
        self.rows[self.stored : self.stored + count] = nodes
        self.stored += count
        return np.arange(self.stored - count, self.stored)

    def _improve(self, node: np.ndarray, value: float) -> None:
        """A centre better than the incumbent: refined locally when it improves on it by more than the gap
        (a new basin, most likely), else taken as it is (the final polish refines the last one)."""
        pose = node[:3].copy()
        if self.config.refine_evaluations > 0 and value < self.threshold:
            pose, value = self._refine(pose, value)
        self._set_incumbent(pose, value)

    def _set_incumbent(self, pose: np.ndarray, value: float) -> None:
        if value < self.best_error:
            moved = not np.array_equal(pose, self.best_pose)
            self.best_error, self.best_pose = value, pose
            if moved and len(self.parked):  # the ball moved: what it covered must be searched again
                self.open.push(*self.parked.take_all())

    def _refine(self, pose: np.ndarray, value: float, *, precise: bool = False) -> tuple[np.ndarray, float]:
        """IRLS ICP on the exact E from `pose` (E `value`) within the box (`bnb_refine`); `precise`: then a
        Nelder-Mead from where ICP stopped (an ICP fixed point can sit a fraction of a millimetre from the
        minimum, where a scan point's nearest map point changes). Evaluations counted; at most
        `refine_evaluations` each."""
        limit = self.config.refine_evaluations
        if self.budget is not None:
            limit = min(limit, max(0, self.spend_cap - self.evaluations))
        if limit < 2:  # one evaluation would only repeat `value`
            return pose, value
        started = time.perf_counter()
        refined, refined_value, spent = self.energy.refine(pose, self.lower, self.upper, limit, REFINE_TOLERANCE)
        self.problem.count_evaluations(spent)
        self.evaluations += spent
        if precise and limit - spent >= 8:
            refined, refined_value = self._nelder_mead(refined, refined_value, limit - spent)
        self.seconds["refinement"] += time.perf_counter() - started
        if refined_value < value:
            return refined, refined_value
        return pose, value

    def _nelder_mead(self, pose: np.ndarray, value: float, limit: int) -> tuple[np.ndarray, float]:
        from scipy.optimize import minimize  # imported on use: `slambench status` imports every algorithm

        count = 0

        def energy(q: np.ndarray) -> float:
            nonlocal count
            count += 1
            return self.energy.at(q)

        step = np.array([self.config.rho_m, self.config.rho_m, self.rho_rad]) / SIMPLEX_STEPS
        simplex = np.clip(np.vstack([pose, pose + np.diag(step)]), self.lower, self.upper)
        result = minimize(
            energy,
            pose,
            method="Nelder-Mead",
            bounds=list(zip(self.lower, self.upper, strict=True)),
            options={"initial_simplex": simplex, "maxfev": limit, "xatol": 1e-7, "fatol": 1e-12 * max(value, 1.0)},
        )
        self.problem.count_evaluations(count)
        self.evaluations += count
        refined = np.clip(np.asarray(result.x, dtype=float), self.lower, self.upper)
        refined_value = self.energy.at(refined)
        return (refined, refined_value) if refined_value < value else (pose, value)

    def step(self) -> StepReport:
        started = time.perf_counter()
        bounds_before = self.seconds["bounds"] + self.seconds["refinement"]
        target = self.evaluations + self.batch
        if self.budget is not None:
            target = min(target, self.spend_cap)
        exact_values: list[float] = []
        if len(self._roots):  # the roots first, as many as the step may spend
            count = max(1, min(len(self._roots), target - self.evaluations - 1))
            roots, self._roots = self._roots[:count], self._roots[count:]
            exact_values += self._evaluate(roots)
        while self.evaluations < target and len(self.open) and not len(self._roots):
            room = target - self.evaluations - 1  # one for the exact E of the best new centre
            count = room // 2  # open nodes to pop: two children each
            if count < 1:
                if not self._may_exceed(2):
                    break
                count = 1  # a step that has spent nothing yet must make progress
            children = self._split(*self.open.pop(count))
            if len(children):
                exact_values += self._evaluate(children)
        if not len(self.open) and not len(self._roots) and not self._polish():
            self.finished = True
            self.exhausted = True
            # gap_reached <= gap, tested as it is defined, without the rounding of 1 - ratio
            self.certified = self.lower_bound >= self.threshold
        elif self.budget is not None and (self.evaluations >= self.budget or self.evaluations + 3 > self.spend_cap):
            self.finished = self.budget_spent = True  # the next node's two children and a centre would overrun it
        if not exact_values:  # the report needs the E of at least one centre: the best open node's
            exact_values.append(self._exact_at_best_open() if len(self.open) else self.best_error)
        elapsed = time.perf_counter() - started
        self.seconds["bookkeeping"] += elapsed - (self.seconds["bounds"] + self.seconds["refinement"] - bounds_before)
        return StepReport(
            best_error=float(min(exact_values)),
            mean_error=float(np.mean(exact_values)),
            best_so_far_error=self.best_error,
            best_so_far_pose=self.best_pose.copy(),
            evaluations=self.evaluations,
        )

    def _polish(self) -> bool:
        """Once the queue is empty: the minimum inside the incumbent's ball, from a lattice of poses in it
        (a fifth of rho apart) and a local refinement of its best three. True when that moved the
        incumbent (then the nodes parked in the old ball are searched again)."""
        if self._polished is not None and np.array_equal(self._polished, self.best_pose):
            return False
        started = time.perf_counter()
        steps = np.linspace(-1.0, 1.0, 2 * POLISH_STEPS + 1)
        dx, dy, da = (v.ravel() for v in np.meshgrid(steps, steps, steps, indexing="ij"))
        inside = np.hypot(dx, dy) <= 1.0
        lattice = self.best_pose + np.column_stack(
            [dx[inside] * self.config.rho_m, dy[inside] * self.config.rho_m, da[inside] * self.rho_rad]
        )
        lattice = lattice[np.all((lattice >= self.lower) & (lattice <= self.upper), axis=1)]
        if self.budget is not None:
            lattice = lattice[: max(0, self.spend_cap - self.evaluations)]
        # the best three of the lattice (each pose counted as an evaluation, though most stop summing early)
        chosen, values = self.energy.least(lattice, 3) if len(lattice) else (np.zeros(0, dtype=np.int64), np.zeros(0))
        self.problem.count_evaluations(len(lattice))
        self.evaluations += len(lattice)
        self.seconds["refinement"] += time.perf_counter() - started
        best_pose, best_value = self.best_pose.copy(), self.best_error
        for k, lattice_value in zip(chosen.tolist(), values.tolist(), strict=True):
            pose, value = self._refine(lattice[k].copy(), float(lattice_value))
            if value < best_value:
                best_pose, best_value = pose, value
        pose, value = self._refine(best_pose.copy(), best_value, precise=True)
        if value < best_value:
            best_pose, best_value = pose, value
        self._set_incumbent(best_pose, best_value)
        self._polished = self.best_pose.copy()
        return bool(len(self.open))

    def _may_exceed(self, count: int) -> bool:
        """Whether a step that has spent nothing yet may spend `count` (a step must make progress)."""
        return self.budget is None or self.evaluations + count + 1 <= self.spend_cap

    def _exact_at_best_open(self) -> float:
        node = self.rows[self.open.first()[2]]
        value = float(self.energy(node[None, :3])[0])
        self.problem.count_evaluations(1)
        self.evaluations += 1
        if value < self.best_error:
            self._improve(node, value)
        return value
