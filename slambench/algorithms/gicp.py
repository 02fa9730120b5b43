"""small_gicp's registration (Koide's small_gicp, MIT): `gicp` (Generalized ICP, Segal et al. 2009) and `vgicp`
(voxelised GICP, Koide et al. 2021), the library's own code through its Python binding.

The map and the scan become 3D clouds at z = 0. Each is preprocessed once per run by the library
(`preprocess_points`: voxel-grid downsampling, then each point's covariance from its `num_neighbors` nearest
neighbours, regularised as the library does for surfaces: eigenvalues (1, 1, 1e-3)); `vgicp` also inserts the
map into a `GaussianVoxelMap` of `voxel_resolution`. One registration is the library's `align` (Gauss-Newton with
Levenberg-Marquardt damping, one thread) from a start pose.

- Local problem: one registration from a uniformly random pose of the box (icp's start), then the method
  finishes.
- Global problem: registrations from uniformly random poses of the box, one after the other, until the budget is
  spent (multistart-icp's restarts); one step runs registrations until it has spent a population of evaluations.
Every answer's transform must stay in the plane: |R33 - 1| <= 1e-6 and |t_z| <= 1e-4 m, else the run fails with
the values (`LeftThePlane`), never projected. The answer is read as (t_x, t_y, atan2(R21, R11)).

Counting: a registration costs its iterations (as the library reports them) plus one (a correspondence pass per
linearisation: at the start and after each iteration), and E (Problem.error) at its answer one more: at most
max_iterations + 2 per registration (22 with the library's defaults). The last registration's max_iterations is
cut to what the budget has left (at least 1).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.extras import import_extra
from slambench.algorithms.icp import uniform_pose
from slambench.algorithms.tracking import BestSoFar
from slambench.errors import SlambenchError
from slambench.search.problem import Problem

PLANE_ROTATION = 1e-6  # |R33 - 1| above this: the transform tilted out of the plane (about 0.08 degrees)
PLANE_HEIGHT_M = 1e-4  # |t_z| above this: the transform left the plane
E_PER_ANSWER = 1


class LeftThePlane(SlambenchError):
    """A registration whose 3D transform is not a motion of the plane z = 0: a failed answer, with its values."""


def transform_of(pose: np.ndarray) -> np.ndarray:
    """The 4x4 transform of the plane z = 0 that the 2D pose (x, y, alpha) applies to scan points."""
    cos, sin = math.cos(pose[2]), math.sin(pose[2])
    transform = np.eye(4)
    transform[:2, :2] = [[cos, -sin], [sin, cos]]
    transform[:2, 3] = pose[:2]
    return transform


def planar_pose(transform: np.ndarray, method: str) -> np.ndarray:
    """The 2D pose of a 4x4 transform, or LeftThePlane when it tilts or lifts the plane z = 0."""
    tilt, height = abs(float(transform[2, 2]) - 1.0), abs(float(transform[2, 3]))
    if not (tilt <= PLANE_ROTATION and height <= PLANE_HEIGHT_M):
        raise LeftThePlane(
            f"{method}'s transform left the plane z = 0 (|R33 - 1| = {tilt:.3g}, |t_z| = {height:.3g} m; "
            f"allowed {PLANE_ROTATION:g} and {PLANE_HEIGHT_M:g} m)"
        )
    return np.array([transform[0, 3], transform[1, 3], math.atan2(transform[1, 0], transform[0, 0])])


def planar_cloud(points: np.ndarray) -> np.ndarray:
    return np.column_stack([points, np.zeros(len(points))]).astype(np.float64)


class SmallGicpParams(AlgorithmParams):
    """small_gicp's own defaults (its `align` and `preprocess_points`)."""

    downsampling_resolution: float = Field(0.25, gt=0.0, description="voxel-grid downsampling of both clouds (m)")
    num_neighbors: int = Field(10, ge=3, description="neighbours of each point's covariance")
    max_correspondence_distance: float = Field(1.0, gt=0.0, description="pairs farther apart are dropped (m)")
    max_iterations: int = Field(20, ge=1, description="iterations of one registration")
    rotation_epsilon: float = Field(0.1 * math.pi / 180.0, gt=0.0, description="converged below this rotation (rad)")
    translation_epsilon: float = Field(1e-3, gt=0.0, description="converged below this translation (m)")


class SmallGicp(Algorithm):
    """The shared driver; subclasses say the registration type (`registration_type`) and build the target."""

    registration_type: ClassVar[str]
    population_method = False  # one pose per registration: not a global stage for hybrid

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.library = import_extra("small_gicp", "gicp and vgicp methods")  # refused at load, not per run

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        config = self.config
        self.problem, self.rng, self.population, self.budget = problem, rng, population, budget
        self.local = problem.kind == "local"
        self.target, self.target_tree = self.library.preprocess_points(
            planar_cloud(problem.map_points), config.downsampling_resolution, config.num_neighbors, 1
        )
        self.source, _ = self.library.preprocess_points(
            planar_cloud(problem.scan_points), config.downsampling_resolution, config.num_neighbors, 1
        )
        self.build_target()
        self.best = BestSoFar()
        self.registrations = 0
        self.iterations: list[int] = []  # the library's iterations of each registration
        self.finished = False

    def build_target(self) -> None:
        """What `register` aligns to, beyond the preprocessed map (vgicp's voxel map)."""

    def align(self, start: np.ndarray, max_iterations: int) -> Any: ...

    def register(self, start: np.ndarray, max_iterations: int) -> tuple[np.ndarray, int]:
        """(the answer's pose, the library's iterations) of one registration from `start`."""
        result = self.align(transform_of(start), max_iterations)
        pose = planar_pose(np.asarray(result.T_target_source, dtype=float), self.name)
        self.registrations += 1
        self.iterations.append(int(result.iterations))
        return pose, int(result.iterations)

    def step(self) -> StepReport:
        poses, errors, spent = [], [], 0
        while not poses or (not self.local and spent < self.population and not self._spent(spent)):
            max_iterations = self.config.max_iterations
            if self.budget is not None:  # the last registration gets what the budget has left
                left = self.budget - self.best.evaluations - spent - 1 - E_PER_ANSWER
                max_iterations = max(1, min(max_iterations, left))
            pose, iterations = self.register(uniform_pose(self.problem, self.rng), max_iterations)
            self.problem.count_evaluations(iterations + 1)
            errors.append(float(self.problem.error(pose[None, :])[0]))
            poses.append(pose)
            spent += iterations + 1 + E_PER_ANSWER
        self.finished = self.local
        return self.best.report(np.array(poses), np.array(errors), evaluations=spent)

    def _spent(self, spent: int) -> bool:
        return self.budget is not None and self.best.evaluations + spent >= self.budget

    def common(self) -> dict[str, Any]:
        config = self.config
        return {
            "max_correspondence_distance": config.max_correspondence_distance,
            "num_threads": 1,
            "rotation_epsilon": config.rotation_epsilon,
            "translation_epsilon": config.translation_epsilon,
        }


@register("gicp")
class Gicp(SmallGicp):
    """GICP: each scan point paired with its nearest map point (the library's KD-tree), plane-to-plane cost."""

    version = "1"  # bump when a run with the same parameters and seed could change
    Params = SmallGicpParams
    registration_type = "GICP"

    def align(self, start: np.ndarray, max_iterations: int) -> Any:
        return self.library.align(
            self.target,
            self.source,
            self.target_tree,
            init_T_target_source=start,
            registration_type=self.registration_type,
            max_iterations=max_iterations,
            **self.common(),
        )


class VgicpParams(SmallGicpParams):
    voxel_resolution: float = Field(1.0, gt=0.0, description="the map's Gaussian voxels (m)")


@register("vgicp")
class Vgicp(SmallGicp):
    """VGICP: each scan point paired with the Gaussian of the map voxel it falls in (the voxel alone)."""

    version = "1"  # bump when a run with the same parameters and seed could change
    Params = VgicpParams
    registration_type = "VGICP"

    def build_target(self) -> None:
        self.voxels = self.library.GaussianVoxelMap(self.config.voxel_resolution)
        self.voxels.insert(self.target)

    def align(self, start: np.ndarray, max_iterations: int) -> Any:
        return self.library.align(
            self.voxels, self.source, init_T_target_source=start, max_iterations=max_iterations, **self.common()
        )
