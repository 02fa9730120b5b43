"""What a sequential method sees (SequenceWorld) and what the engine runs it on (SequenceProblem).

A SequenceWorld is one map with its objectives built once: the distance of world points to the map, E of a scan at
many poses, and single-scan Problems on the map for any scan and box (so that a composite can run any registered
single-scan method on the scan in hand). It counts every evaluation spent through it, including those of the
Problems it handed out: one E per pose, one per scan pose whose point distances a sensor model reads.

A SequenceProblem is a window of a log (slambench.maps.sequences.SequenceData) under a problem kind: `tracking`
(the start known within the local box around the first scan's truth, as the single-scan local problem) or
`kidnapped` (the start unknown: the window map's whole extent, all headings). The tracking box is centred on a
start drawn by the prior rule from the first scan's truth (maps.priors), or on that truth under `prior: truth`.
"""

from __future__ import annotations

import copy
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.geometry import compose, wrap_angle
from slambench.maps import load_sequence
from slambench.maps.priors import LOCAL_HALF_WIDTH, drawn_start, prior_mode, prior_seed
from slambench.maps.sequences import SequenceData
from slambench.search.kernels import SQUARED_KERNEL, Kernel
from slambench.search.objective import DEFAULT_OBJECTIVE, ExactObjective, make_objective
from slambench.search.prior import Prior
from slambench.search.problem import Problem, objective_distances
from slambench.store.cache import MemoryCache

SEQUENCE_KINDS = ("tracking", "kidnapped")


class SequenceWorld:
    """One map's objectives for a stream of scans; counts what is spent through it (`evaluations`)."""

    def __init__(
        self,
        map_points: np.ndarray,
        reach: float,
        objective: str = DEFAULT_OBJECTIVE,
        kernel: Kernel = SQUARED_KERNEL,
    ) -> None:
        self.map_points = np.ascontiguousarray(map_points, dtype=float)
        self.kernel = kernel
        self.objective_kind = objective
        # Built once for the map with an empty scan; each scan's objective is a copy bound to that scan (for_scan).
        no_scan = np.zeros((1, 2))
        self._exact = ExactObjective(self.map_points, no_scan, kernel)
        self._objective = (
            self._exact
            if objective == "exact"
            else make_objective(objective, self.map_points, no_scan, reach, kernel=kernel)
        )
        low, high = self.map_points.min(axis=0), self.map_points.max(axis=0)
        self.global_box = (np.array([low[0], low[1], -np.pi]), np.array([high[0], high[1], np.pi]))
        self._own = 0
        self._problems: list[Problem] = []

    @property
    def evaluations(self) -> int:
        """Everything spent through this world so far: its own counts and its Problems'."""
        return self._own + sum(problem.evaluations for problem in self._problems)

    def count_evaluations(self, count: int) -> None:
        """Count work that costs evaluations without calling `error` (a sensor model's reading of many poses)."""
        self._own += int(count)

    def error(self, poses: np.ndarray, scan: np.ndarray) -> np.ndarray:
        """E of `scan` (k, 2) at each of `poses` (n, 3): (n,), counting n evaluations."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        self._own += poses.shape[0]
        return _bound(self._objective, scan)(poses)

    def exact_error(self, poses: np.ndarray, scan: np.ndarray) -> np.ndarray:
        """E under the exact KD-tree objective, uncounted (what the engine stores)."""
        return _bound(self._exact, scan)(np.atleast_2d(np.asarray(poses, dtype=float)))

    def distances(self, world_points: np.ndarray) -> np.ndarray:
        """The distance of each (k, 2) world point to its nearest map point, as the objective sees it; uncounted:
        the caller counts the poses it scores (`count_evaluations`)."""
        return objective_distances(self._objective, self._exact, world_points)

    def scan_problem(
        self, scan: np.ndarray, box: tuple[np.ndarray, np.ndarray] | Prior, kind: str = "local"
    ) -> Problem:
        """A single-scan Problem of `scan` on this map in `box` (a Prior, or a (lower, upper) pair: a box a
        method built around its own estimate), its evaluations counted here. It knows no truth: its `truth` and
        `truth_error` are NaN; a method must not read them (none does)."""
        prior = box if isinstance(box, Prior) else Prior.of_box(box[0], box[1], "relative")
        lower, upper = prior.lower.copy(), prior.upper.copy()
        problem = Problem(
            prior=prior,
            name="sequence",
            kind=kind,
            map_points=self.map_points,
            scan_points=np.asarray(scan, dtype=float),
            truth=np.full(3, np.nan),
            lower=lower,
            upper=upper,
            objective_kind=self.objective_kind,
            objective=_bound(self._objective, scan),
            exact=_bound(self._exact, scan),
            truth_error=float("nan"),
            kernel=self.kernel,
        )
        self._problems.append(problem)
        return problem


def _bound(objective: Any, scan: np.ndarray) -> Any:
    """The map's objective bound to another scan: a shallow copy sharing the map's field or KD-tree."""
    return objective.for_scan(np.asarray(scan, dtype=float))


@dataclass
class SequenceProblem:
    """A window of scans with odometry and truth, under a kind; `world` is fresh for each run (`fresh`)."""

    name: str
    kind: str
    data: SequenceData
    world: SequenceWorld
    lower: np.ndarray
    upper: np.ndarray
    objective_kind: str = DEFAULT_OBJECTIVE
    kernel: Kernel = SQUARED_KERNEL
    prior_source: str = "global"  # Prior.source of the reset box: drawn or truth (tracking), global (kidnapped)

    @property
    def scans(self) -> tuple[np.ndarray, ...]:
        return self.data.scans

    @property
    def truth(self) -> np.ndarray:
        return self.data.truth

    @property
    def box(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lower, self.upper

    @property
    def prior(self) -> Prior:
        """The reset box as a belief (slambench.search.prior): what a method may read of the first pose."""
        return Prior.of_box(self.lower, self.upper, self.prior_source)

    def odometry_delta(self, index: int) -> np.ndarray:
        """The odometry's motion from scan index - 1 to scan `index`, in the frame of the earlier odometry pose."""
        if index == 0:
            return np.zeros(3)
        return relative_motion(self.data.odometry[index - 1], self.data.odometry[index])

    def travelled(self) -> np.ndarray:
        """(n,) the truth's path length from the window's first scan to each scan, metres."""
        return self.data.travelled()

    def fresh(self) -> SequenceProblem:
        """The same window with a new world (its evaluation counter at zero; the map's backends are shared)."""
        world = copy.copy(self.world)
        world._own = 0
        world._problems = []
        return SequenceProblem(**{**self.__dict__, "world": world})


def relative_motion(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """The pose `second` in the frame of `first` (both (3,)): first (+) result = second."""
    first = np.asarray(first, dtype=float)
    second = np.asarray(second, dtype=float)
    c, s = np.cos(first[2]), np.sin(first[2])
    dx, dy = second[0] - first[0], second[1] - first[1]
    return np.array([c * dx + s * dy, -s * dx + c * dy, float(wrap_angle(second[2] - first[2]))])


def sequence_box(
    data: SequenceData, kind: str, world: SequenceWorld, entry: Mapping[str, Any] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Tracking: a start drawn by the prior rule from the first scan's truth (maps.priors; the truth itself under
    the entry's `prior: truth`) +- the local half-width; kidnapped: the window map's extent, all headings."""
    if kind == "tracking":
        entry = entry or {}
        drawn = prior_mode(entry) == "drawn"
        centre = drawn_start(data.truth[0], prior_seed(entry)) if drawn else data.truth[0]
        return centre - LOCAL_HALF_WIDTH, centre + LOCAL_HALF_WIDTH
    return world.global_box[0].copy(), world.global_box[1].copy()


_WORLDS: MemoryCache[SequenceWorld] = MemoryCache(64, "sequence worlds")
_SEQUENCES: MemoryCache[SequenceData] = MemoryCache(64, "sequences")


def load_sequence_problem(
    map_entry: Mapping[str, Any],
    kind: str,
    *,
    objective: str = DEFAULT_OBJECTIVE,
    base_dir: str | Path = ".",
    kernel: Kernel = SQUARED_KERNEL,
) -> SequenceProblem:
    """The SequenceProblem of one window's entry (an instance of a `sequences:` entry) and a kind."""
    if kind not in SEQUENCE_KINDS:
        raise InputError(f"unknown sequence problem {kind!r}; known: {', '.join(SEQUENCE_KINDS)}", key="problems")
    entry_json = json.dumps(map_entry, sort_keys=True, default=str)
    base = str(Path(base_dir).resolve())
    data = _SEQUENCES.get_or_build((entry_json, base), lambda: load_sequence(json.loads(entry_json), base))
    kernel = kernel.resolved(data.reach)
    world = _WORLDS.get_or_build(
        (entry_json, base, objective, kernel), lambda: SequenceWorld(data.map_points, data.reach, objective, kernel)
    )
    lower, upper = sequence_box(data, kind, world, map_entry)
    source = "global" if kind == "kidnapped" else prior_mode(map_entry)
    problem = SequenceProblem(data.name, kind, data, world, lower, upper, objective, kernel, source)
    return problem.fresh()


def predicted_poses(start: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Dead reckoning: `start` (3,) composed with each odometry delta in turn, (n, 3) (the first delta is zeros)."""
    poses = np.empty((len(deltas), 3))
    pose = np.asarray(start, dtype=float)
    for index, delta in enumerate(deltas):
        pose = compose(pose, delta)
        poses[index] = pose
    return poses
