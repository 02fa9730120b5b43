"""`relocalise-track`: any single-scan methods of the registry composed into a tracker with relocalisation.

A global method (`global`, with `global_params`) localises the first scan in the reset box (tracking: the local
box; kidnapped: the whole map). Every next scan is matched by a local method (`local`, `local_params`) in a box of
`local_half_width` around the pose the odometry predicts from the last estimate. The match is judged by its inlier
share: the fraction of the scan's points within `inlier_m` of the map at the estimate. When it falls below
`min_inliers` on `patience` consecutive scans, the tracker declares itself lost and the global method runs again
on the next scan, over the whole map (a lost robot may be anywhere). Each stage runs as the single-scan loop runs
a method: set up on a single-scan Problem of the scan, stepped until its own stop, its evaluation budget per scan
(`*_budget`) or its CPU seconds per scan (`*_time_s`, this thread's clock), whichever comes first; its answer is
its best-so-far pose. Every evaluation spent is counted by the world.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from pydantic import Field, model_validator

from slambench.algorithms.base import Algorithm, AlgorithmParams, algorithm_class, create, register, validate_params
from slambench.algorithms.sequential import Box, SequentialAlgorithm, as_prior, is_sequential
from slambench.errors import SlambenchError
from slambench.geometry import compose, transform_points
from slambench.search.prior import Prior
from slambench.search.problem import Problem


def run_single_scan(
    algorithm: Algorithm,
    problem: Problem,
    rng: np.random.Generator,
    population: int,
    budget: int | None,
    time_s: float | None,
) -> tuple[np.ndarray, float]:
    """Set up and step a single-scan method until its own stop, `budget` evaluations or `time_s` CPU seconds of
    this thread; its best-so-far pose and error. A step that spends nothing ends it (as engine.loop's)."""
    started = time.thread_time()
    algorithm.setup(problem, rng, population=population, budget=budget)
    spent = -1
    try:
        while True:
            report = algorithm.step()
            if algorithm.finished or report.evaluations <= spent:
                break
            if budget is not None and report.evaluations >= budget:
                break
            if time_s is not None and time.thread_time() - started >= time_s:
                break
            spent = report.evaluations
    finally:
        algorithm.close()
    return np.asarray(report.best_so_far_pose, dtype=float), float(report.best_so_far_error)


@register("relocalise-track")
class RelocaliseTrack(SequentialAlgorithm):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        global_method: str = Field("csm", alias="global", description="the single-scan method that relocalises")
        global_params: dict[str, Any] = Field(default_factory=dict)
        global_budget: int | None = Field(3900, gt=0, description="evaluations per global search (the paper's run)")
        global_time_s: float | None = Field(None, gt=0, description="CPU seconds per global search")
        local: str = Field("plicp", description="the single-scan method that tracks from the prediction")
        local_params: dict[str, Any] = Field(default_factory=dict)
        local_budget: int | None = Field(300, gt=0, description="evaluations per local match")
        local_time_s: float | None = Field(None, gt=0, description="CPU seconds per local match")
        population: int = Field(30, gt=0, description="poses per generation of a population method")
        local_half_width: tuple[float, float, float] = Field(
            (0.3, 0.3, 15.0), description="the local box around the prediction: metres, metres, degrees"
        )
        inlier_m: float = Field(0.2, gt=0, description="a scan point within this of the map is an inlier")
        min_inliers: float = Field(0.5, ge=0, le=1, description="the inlier share below which a match is poor")
        patience: int = Field(2, ge=1, description="poor matches in a row that make the tracker relocalise")

        @model_validator(mode="after")
        def _single_scan_methods(self) -> RelocaliseTrack.Params:
            for stage, name, params in (
                ("global", self.global_method, self.global_params),
                ("local", self.local, self.local_params),
            ):
                try:
                    cls = algorithm_class(name)
                    if is_sequential(cls):
                        raise ValueError(f"{stage}: {name!r} is itself sequential; give a single-scan method")
                    validate_params(cls, params)
                except SlambenchError as error:
                    raise ValueError(f"{stage}: {error.message}") from None
            if all(value is None for value in (self.global_budget, self.global_time_s)):
                raise ValueError("give global_budget or global_time_s: a global search needs a limit")
            return self

    def candidates(self) -> np.ndarray | None:
        return None if self._candidate is None else self._candidate[None, :]

    def reset(self, world: Any, box: Box, rng: np.random.Generator) -> None:
        self.world = world
        self.box = as_prior(box)  # the first scan's box as given: its inner method reads its prior there
        self.rng = rng
        self.estimate: np.ndarray | None = None
        self.poor = 0
        self.relocalise = True
        self.relocalisations = 0
        self._candidate: np.ndarray | None = None
        half = self.config.local_half_width
        self.half = np.array([half[0], half[1], math.radians(half[2])])

    def update(self, scan: np.ndarray, odometry_delta: np.ndarray) -> np.ndarray:
        config = self.config
        if self.relocalise:
            box = self.box if self.estimate is None else Prior.of_box(*self.world.global_box, "global")
            pose = self._run(
                config.global_method,
                config.global_params,
                scan,
                box,
                "global",
                config.global_budget,
                config.global_time_s,
            )
            self.relocalisations += 1
            self.relocalise = False
            self.poor = 0
        else:
            predicted = compose(self.estimate, odometry_delta)
            box = (predicted - self.half, predicted + self.half)
            pose = self._run(
                config.local, config.local_params, scan, box, "local", config.local_budget, config.local_time_s
            )
        self.estimate = pose
        self._candidate = pose
        self.poor = self.poor + 1 if self._inlier_share(pose, scan) < config.min_inliers else 0
        if self.poor >= config.patience:
            self.relocalise = True
        return pose.copy()

    def _run(self, name: str, params: dict, scan: np.ndarray, box: Box, kind: str, budget, time_s) -> np.ndarray:  # type: ignore[no-untyped-def]
        try:
            algorithm = create(name, params)
        except SlambenchError as error:
            raise SlambenchError(f"relocalise-track: {error.message}") from None
        problem = self.world.scan_problem(scan, box, kind)
        pose, _ = run_single_scan(algorithm, problem, self.rng, self.config.population, budget, time_s)
        return pose

    def _inlier_share(self, pose: np.ndarray, scan: np.ndarray) -> float:
        """The share of the scan's points within inlier_m of the map at `pose` (one evaluation)."""
        if not np.all(np.isfinite(pose)) or len(scan) == 0:
            return 0.0
        self.world.count_evaluations(1)
        distances = self.world.distances(transform_points(pose, scan)[0])
        return float(np.mean(distances <= self.config.inlier_m))
