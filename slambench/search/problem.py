"""Problem = map + scan + search box + ground truth + the objective, for local or global localization.

`load_problem` builds each problem once per process (memory caches of the maps, the objectives and the problems)
and hands out copies with a fresh evaluation counter.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.maps import MapData, load_map
from slambench.maps.base import ReferenceScans
from slambench.maps.priors import LOCAL_HALF_WIDTH, drawn_start
from slambench.search.degeneracy import degeneracy
from slambench.search.kernels import SQUARED_KERNEL, Kernel, KernelError, parse_kernel
from slambench.search.objective import DEFAULT_OBJECTIVE, ExactObjective, Objective, check_objective, make_objective
from slambench.search.prior import Prior
from slambench.store.cache import MemoryCache

PROBLEM_KINDS = ("local", "global")


@dataclass
class Problem:
    """What an algorithm sees: bounds, its prior, the objective over a population, and (for reporting) the truth.

    `prior` is the box as a belief (slambench.search.prior): its estimate (the box's centre), its spread and where
    it comes from; a method that takes an initial estimate reads it there. `truth` is the engine's, for scoring:
    no method reads it.

    `error(poses)` is the configured objective and counts evaluations (one per pose);
    `exact_error(poses)` is the KD-tree reference and counts nothing; `truth_error` is its value at `truth`;
    both sum the problem's `kernel` (resolved for the map: slambench.search.kernels), `squared` by default;
    `degeneracy` is the scan's constraint strength in its weakest direction at the truth (slambench.search.degeneracy).
    """

    name: str
    kind: str
    map_points: np.ndarray
    scan_points: np.ndarray
    truth: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    objective_kind: str
    objective: Objective = field(repr=False)
    exact: ExactObjective = field(repr=False)
    truth_error: float  # exact E at the ground truth, computed once: every run reports it
    degeneracy: float = float("nan")  # of the map and scan, computed once with the backends
    evaluations: int = 0
    kernel: Kernel = SQUARED_KERNEL  # what `objective` and `exact` sum, resolved for the map
    reference_scans: ReferenceScans | None = field(default=None, repr=False)  # a log map's own scans (MapData)
    prior: Prior | None = None  # None: the box's own (Prior.of_box(lower, upper, "box")), set in __post_init__

    def __post_init__(self) -> None:
        if self.prior is None:
            self.prior = Prior.of_box(self.lower, self.upper, "box")

    def error(self, poses: np.ndarray) -> np.ndarray:
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        self.evaluations += poses.shape[0]
        return self.objective(poses)

    def count_evaluations(self, count: int) -> None:
        """Count work that costs an evaluation without calling `error` (ICP's nearest-neighbour pass)."""
        self.evaluations += count

    def exact_error(self, poses: np.ndarray) -> np.ndarray:
        return self.exact(np.atleast_2d(np.asarray(poses, dtype=float)))

    def map_distances(self, world_points: np.ndarray) -> np.ndarray:
        """The distance from each (k, 2) world point to its nearest map point, as the objective sees it.

        Through the objective's distance field when it has one (the default `field`: the same kernel as E,
        so a sensor model reading these distances and E agree), else the exact KD-tree. For methods whose
        own score is built from per-point distances (mcl's likelihood field); counts nothing: the caller
        counts the poses it scores (`count_evaluations`).
        """
        return objective_distances(self.objective, self.exact, world_points)

    @property
    def dimension(self) -> int:
        return 3

    def fresh(self) -> Problem:
        """The same problem with its evaluation counter at zero (backends are shared, they hold no state)."""
        return Problem(**{**self.__dict__, "evaluations": 0})


def objective_distances(objective: Objective, exact: ExactObjective, world_points: np.ndarray) -> np.ndarray:
    """The distance of each world point to its nearest map point as `objective` sees it: through its distance
    field when it has one, else `exact`'s KD-tree (a Problem's `map_distances`, a sequence world's `distances`)."""
    points = np.ascontiguousarray(np.asarray(world_points, dtype=float).reshape(-1, 2))
    field = getattr(objective, "field", None)
    if field is not None:
        from slambench.search.field import squared_distances  # numba: loaded only by methods that ask

        return np.sqrt(squared_distances(field, points))
    distances, _ = exact.tree.query(points, workers=1)
    return distances


@dataclass(frozen=True)
class Backends:
    """The objectives of one map and scan under one kernel, shared by its local and global problems."""

    objective: Objective
    exact: ExactObjective
    truth_error: float  # exact E at the ground truth
    degeneracy: float  # slambench.search.degeneracy of the scan at the truth
    kernel: Kernel = SQUARED_KERNEL  # resolved for the map

    @staticmethod
    def of(data: MapData, objective: str, kernel: Kernel = SQUARED_KERNEL) -> Backends:
        try:
            check_objective(objective)
        except ValueError as error:
            raise InputError(str(error), key="objective") from None
        kernel = kernel.resolved(sensor_range(data))
        exact = ExactObjective(data.map_points, data.scan_points, kernel)
        backend = (
            exact
            if objective == "exact"
            else make_objective(objective, data.map_points, data.scan_points, data.field_reach, kernel=kernel)
        )
        truth_error = float(exact(np.asarray(data.truth, dtype=float)[None, :])[0])
        return Backends(
            backend, exact, truth_error, degeneracy(data.map_points, data.scan_points, data.truth, exact.tree), kernel
        )


def sensor_range(data: MapData) -> float:
    """The laser's max range of a map entry (likelihood's max_range): its `max_range` or `query_range` option,
    else the scan's farthest return rounded up to a metre."""
    for key in ("max_range", "query_range"):
        value = data.options.get(key)
        if isinstance(value, int | float) and not isinstance(value, bool) and np.isfinite(value) and value > 0:
            return float(value)
    farthest = float(np.hypot(data.scan_points[:, 0], data.scan_points[:, 1]).max(initial=0.0))
    return float(max(np.ceil(farthest), 1.0))


def problem_from_map(
    data: MapData,
    kind: str,
    objective: str = DEFAULT_OBJECTIVE,
    backends: Backends | None = None,
    kernel: Kernel = SQUARED_KERNEL,
) -> Problem:
    """The problem of `kind` on a map under `kernel`; `backends` (built from the same map and kernel) are reused
    when given."""
    if kind not in PROBLEM_KINDS:
        raise InputError(f"unknown problem {kind!r}; known: {', '.join(PROBLEM_KINDS)}", key="problems")
    backends = backends or Backends.of(data, objective, kernel)
    lower, upper = search_box(data, kind)
    return Problem(
        prior=Prior.of_box(lower, upper, data.prior if kind == "local" else "global"),
        name=data.name,
        kind=kind,
        map_points=data.map_points,
        scan_points=data.scan_points,
        truth=np.asarray(data.truth, dtype=float),
        lower=lower,
        upper=upper,
        objective_kind=objective,
        objective=backends.objective,
        exact=backends.exact,
        truth_error=backends.truth_error,
        degeneracy=backends.degeneracy,
        kernel=backends.kernel,
        reference_scans=data.reference_scans,
    )


def search_box(data: MapData, kind: str) -> tuple[np.ndarray, np.ndarray]:
    """The local box (the entry's `local_box`, else its start +- 0.3 m, +- 30 degrees: the rule's drawn start,
    maps.priors, or the truth for `prior: truth`) or the global box (the map's extent, or the entry's `box`)."""
    if kind == "local":
        if data.local_box is not None:
            return data.local_box[0].copy(), data.local_box[1].copy()
        return local_centre(data) - LOCAL_HALF_WIDTH, local_centre(data) + LOCAL_HALF_WIDTH
    if data.global_box is not None:
        return data.global_box[0].copy(), data.global_box[1].copy()
    low = data.map_points.min(axis=0)
    high = data.map_points.max(axis=0)
    return np.array([low[0], low[1], -np.pi]), np.array([high[0], high[1], np.pi])


def local_centre(data: MapData) -> np.ndarray:
    """The local box's centre: the entry's `start`, else the truth for `prior: truth`, else the rule's drawn start."""
    if data.start is not None:
        return np.asarray(data.start, dtype=float)
    truth = np.asarray(data.truth, dtype=float)
    return truth if data.prior == "truth" else drawn_start(truth, data.prior_seed)


# Whole suites fit: a grid of two maps x 100 instances x two problems stays in memory (the fields themselves
# are shared by map content).
PROBLEMS: MemoryCache[Problem] = MemoryCache(1024, "problems")
BACKENDS: MemoryCache[Backends] = MemoryCache(512, "problem backends")
MAPS: MemoryCache[MapData] = MemoryCache(512, "problem maps")


def load_problem(
    map_entry: str | Mapping[str, Any],
    kind: str,
    *,
    objective: str = DEFAULT_OBJECTIVE,
    base_dir: str | Path = ".",
    kernel: Kernel | str | Mapping[str, Any] = SQUARED_KERNEL,
) -> Problem:
    """The Problem of a map entry (as in a grid file) and a kind, "local" or "global", under `kernel` (a Kernel,
    or a spec as a grid writes it, parsed here: this is the Python API's edge, as load_grid is the grid's).

    Built once per process for each (entry, kind, objective, kernel), its objectives once per (entry, objective,
    kernel); every call returns it with a fresh evaluation counter.
    """
    if not isinstance(kernel, Kernel):
        try:
            kernel = parse_kernel(kernel)
        except KernelError as error:
            raise InputError(str(error), key="kernel") from None
    entry_json = json.dumps(map_entry, sort_keys=True, default=str)
    base = str(Path(base_dir).resolve())

    def problem() -> Problem:
        data = MAPS.get_or_build((entry_json, base), lambda: load_map(json.loads(entry_json), base))
        backends = BACKENDS.get_or_build(
            (entry_json, objective, base, kernel), lambda: Backends.of(data, objective, kernel)
        )
        return problem_from_map(data, kind, objective, backends)

    return PROBLEMS.get_or_build((entry_json, kind, objective, base, kernel), problem).fresh()
