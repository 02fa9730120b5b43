"""The certified global optimum E* of a problem, and its disk cache.

`certified_optimum(problem)` runs `bnb` (slambench/algorithms/bnb.py) to completion on the exact E in
the problem's box, under the problem's kernel, and returns E*, its pose and the certificate: every pose of
the box farther than rho from that pose (rho_m in translation or rho_deg in rotation) has E >= (1 - gap) E*.
The result is cached on disk by content (map points, scan points, box, kernel, settings, OPTIMUM_VERSION,
bnb's own `version` and the bound grids' version: a fix to bnb that bumps its version invalidates every
cached E*), so that a second call in any process costs a file read.

`reference_pose(problem, half_width, kernel)` is the same certified optimum on a second problem: the instance's map
and scan in a small box around its logged pose, under a robust kernel (answers.truth checks a log's pose with it).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace

import numpy as np

from slambench.algorithms.bnb import BranchAndBound
from slambench.geometry import pose_errors
from slambench.search import bound_grids
from slambench.search.kernels import Kernel
from slambench.search.objective import ExactObjective
from slambench.search.problem import Problem
from slambench.store import cache

OPTIMUM_VERSION = 2  # in the cache key: bump when a stored E* would be read differently (`certified`: gap <= asked)
DEFAULT_MAX_EVALUATIONS = 50_000_000
CERTIFY_BATCH = 4096  # evaluations per step of the solver (no generation table to fill here)


@dataclass(frozen=True)
class Optimum:
    error: float  # E* (exact E at `pose`)
    pose: np.ndarray  # (3,)
    gap: float  # the gap reached: poses farther than rho have E >= (1 - gap) E*
    certified: bool  # the search completed (gap <= the gap asked for); False when stopped at the budget
    evaluations: int
    seconds: float  # of the solve that produced it (not of the cache read)
    truth_error: float  # exact E at the ground truth, for reference


def optimum_errors(optimum: Optimum, truth: np.ndarray) -> tuple[float, float]:
    """Translation (m) and rotation (rad) of E*'s pose from the ground truth."""
    translation, rotation = pose_errors(optimum.pose, truth)
    return float(translation), float(rotation)


def certified_optimum(
    problem: Problem,
    *,
    gap: float = 0.01,
    rho_m: float = 0.05,
    rho_deg: float = 0.5,
    max_evaluations: int = DEFAULT_MAX_EVALUATIONS,
) -> Optimum:
    """E* of `problem` with its certificate, from the disk cache when this content was solved before."""
    settings = {"gap": gap, "rho_m": rho_m, "rho_deg": rho_deg, "max_evaluations": int(max_evaluations)}
    key = cache.content_hash(
        "certified-optimum",
        json.dumps(
            {
                **settings,
                "version": OPTIMUM_VERSION,
                "bnb": BranchAndBound.version,
                "grids": bound_grids.BNB_GRID_VERSION,
                "kernel": problem.kernel.spec(),
            },
            sort_keys=True,
        ),
        np.ascontiguousarray(problem.map_points, dtype=float),
        np.ascontiguousarray(problem.scan_points, dtype=float),
        np.asarray(problem.lower, dtype=float),
        np.asarray(problem.upper, dtype=float),
    )
    path = cache.cache_dir() / f"optimum-{key}.npz"
    with cache.file_lock(path):
        stored = _read(path)
        if stored is not None:
            return stored
        optimum = _solve(problem, settings)
        cache.save_arrays_atomically(
            path,
            error=np.array(optimum.error),
            pose=optimum.pose,
            gap=np.array(optimum.gap),
            certified=np.array(optimum.certified),
            evaluations=np.array(optimum.evaluations),
            seconds=np.array(optimum.seconds),
            truth_error=np.array(optimum.truth_error),
        )
        return optimum


def reference_pose(problem: Problem, half_width: np.ndarray, kernel: Kernel, **settings: float) -> Optimum:
    """The certified optimum of `problem`'s map and scan under `kernel` in the box truth +- `half_width`.

    The same solver and disk cache as `certified_optimum` (its key holds the box and the kernel, so it never
    collides with E*'s); the objective is the exact KD-tree one (bnb bounds it with its own grids).
    """
    truth = np.asarray(problem.truth, dtype=float)
    kernel = kernel.resolved(float(np.hypot(*problem.scan_points.T).max(initial=1.0)))
    exact = ExactObjective(problem.map_points, problem.scan_points, kernel)
    boxed = replace(
        problem,
        lower=truth - half_width,
        upper=truth + half_width,
        objective_kind="exact",
        objective=exact,
        exact=exact,
        truth_error=float(exact(truth[None, :])[0]),
        kernel=kernel,
        evaluations=0,
    )
    return certified_optimum(boxed, **settings)


def _read(path) -> Optimum | None:
    arrays = cache.load_arrays(path)
    if arrays is None:
        return None
    try:
        pose = np.asarray(arrays["pose"], dtype=float)
        if pose.shape != (3,):
            return None
        return Optimum(
            error=float(arrays["error"]),
            pose=pose,
            gap=float(arrays["gap"]),
            certified=bool(arrays["certified"]),
            evaluations=int(arrays["evaluations"]),
            seconds=float(arrays["seconds"]),
            truth_error=float(arrays["truth_error"]),
        )
    except (KeyError, TypeError, ValueError):
        return None


def _solve(problem: Problem, settings: dict) -> Optimum:
    started = time.perf_counter()
    solver = BranchAndBound(
        gap=settings["gap"], rho_m=settings["rho_m"], rho_deg=settings["rho_deg"], batch=CERTIFY_BATCH
    )
    problem = problem.fresh()
    solver.setup(problem, np.random.default_rng(0), population=CERTIFY_BATCH, budget=settings["max_evaluations"])
    while not solver.finished:
        solver.step()
    error = float(problem.exact_error(solver.best_pose)[0])
    return Optimum(
        error=error,
        pose=solver.best_pose.copy(),
        gap=float(solver.gap_reached),
        certified=bool(solver.certified),
        evaluations=int(solver.evaluations),
        seconds=time.perf_counter() - started,
        truth_error=float(problem.truth_error),
    )
