"""Open3D's feature-based global registration (open3d.pipelines.registration), as its tutorial runs it:
`open3d-ransac` (RANSAC on FPFH correspondences) and `open3d-fgr` (Fast Global Registration, Zhou, Park and
Koltun 2016), each refined by point-to-plane ICP. Neither evaluates E, so they are compared in time only.
Open3D is the optional extra `field` (pip install "slambench[field]"); without it both are refused
in one line.

A transformation that leaves the plane (the scan mirrored: a rotation about an axis in the plane) is no 2D pose:
it is refused (`NotPlanar`), and the run becomes a failed row whose message says so.

open3d-ransac is not a function of its seed: Open3D runs the RANSAC iterations in parallel threads, and two
runs of configs/benchmark.yaml gave different results on 19 of 300 open3d-ransac runs. The other methods are
reproducible bit for bit.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.extras import import_extra
from slambench.errors import SlambenchError
from slambench.search.problem import Problem
from slambench.search.spacing import median_spacing

NORMAL_RADIUS = 2.0  # Open3D's pipeline, in voxels: normals
FEATURE_RADIUS = 5.0  # FPFH
RANSAC_DISTANCE = 1.5  # RANSAC's correspondence distance
FGR_DISTANCE = 0.5  # FGR's
ICP_DISTANCE = 0.4  # the point-to-plane refinement's
NORMAL_NN, FEATURE_NN = 30, 100
PLANAR_R33 = 0.99  # a rotation whose z axis tilts by more than 8 degrees has left the plane


class NotPlanar(SlambenchError):
    """A registration's transformation is not a motion of the plane z = 0: refused, never projected."""


def import_open3d() -> Any:
    """The open3d module, or a one-line SlambenchError naming the extra that installs it."""
    return import_extra("open3d", "open3d methods")


def planar_normals(points: np.ndarray, radius: float, max_nn: int, towards: np.ndarray) -> np.ndarray:
    """Per 2D point, the unit normal (in the plane) of its neighbours' principal line, facing `towards` (2,)."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    distances, neighbours = tree.query(points, k=min(max_nn, len(points)), distance_upper_bound=radius)
    normals = np.zeros((len(points), 2))
    for i, (row, found) in enumerate(zip(neighbours, np.isfinite(distances), strict=True)):
        near = points[row[found]]
        if len(near) < 2:
            normals[i] = (1.0, 0.0)  # a lone point has no line: any normal
            continue
        centred = near - near.mean(axis=0)
        _, vectors = np.linalg.eigh(centred.T @ centred)
        normals[i] = vectors[:, 0]  # the smallest eigenvalue's vector: across the line
    facing = np.sum(normals * (towards - points), axis=1) < 0.0
    normals[facing] *= -1.0
    return normals


class Cloud:
    """A downsampled planar cloud with its normals and FPFH features (Open3D objects)."""

    def __init__(self, o3d: Any, points: np.ndarray, voxel: float, towards: np.ndarray) -> None:
        full = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.column_stack([points, np.zeros(len(points))])))
        down = full.voxel_down_sample(voxel)
        planar = np.asarray(down.points)[:, :2]
        normals = planar_normals(planar, NORMAL_RADIUS * voxel, NORMAL_NN, towards)
        down.normals = o3d.utility.Vector3dVector(np.column_stack([normals, np.zeros(len(normals))]))
        self.cloud = down
        self.features = o3d.pipelines.registration.compute_fpfh_feature(
            down, o3d.geometry.KDTreeSearchParamHybrid(radius=FEATURE_RADIUS * voxel, max_nn=FEATURE_NN)
        )


def pose_of(transformation: np.ndarray) -> np.ndarray:
    """The 2D pose (x, y, alpha) of a 4x4 transformation of the plane z = 0.

    A transformation whose rotation takes the z axis away from itself (R33 < PLANAR_R33; about -1 for a mirrored
    scan) is not one: NotPlanar, rather than dropping its tilt.
    """
    r33 = float(transformation[2, 2])
    if not r33 >= PLANAR_R33:  # NaN too
        raise NotPlanar(
            f"the transformation left the plane (R33 = {r33:.3f} < {PLANAR_R33}: the scan mirrored or tilted); "
            "refused, not read as a 2D pose"
        )
    return np.array(
        [transformation[0, 3], transformation[1, 3], math.atan2(transformation[1, 0], transformation[0, 0])]
    )


class Open3DRegistration(Algorithm):
    """The shared pipeline; subclasses choose the global stage (`global_stage`).

    The scan and the map become 3D point clouds at z = 0, each voxel-downsampled at `voxel` with its normals
    estimated in the plane (the normal of the line through each point's neighbours within 2 x voxel, at most
    30: Open3D's own estimate_normals would return the z axis for points in a plane, which makes FPFH blind);
    scan normals face the sensor, map normals the centre of the map's extent. FPFH features (radius 5 x voxel,
    at most 100 neighbours), then
    - `open3d-ransac`: RANSAC on feature correspondences (mutual filter, point-to-point estimation, 3 points,
      edge-length 0.9 and distance checkers, at most 100 000 iterations, confidence 0.999), distance threshold
      1.5 x voxel;
    - `open3d-fgr`: Fast Global Registration, maximum correspondence distance 0.5 x voxel;
    and both a point-to-plane ICP refinement (distance threshold 0.4 x voxel), as in Open3D's pipeline.
    `voxel` is Open3D's `voxel_size` (its tutorial: 0.05 m), here scaled to the map's resolution:
    `voxel_factor` times the median distance between neighbouring map points, unless `voxel_m` gives it.

    The 3D transformation is read as a 2D pose (its translation's x, y and the rotation's angle about z) when
    it stays in the plane (`pose_of`); one that leaves it raises NotPlanar, a failed run with its reason: the
    method has no other answer (no start pose, no earlier step) that the run could honestly end with. One
    step runs the whole pipeline and the method finishes. Its `evaluations` are null; its rows report E (the
    run's objective, uncounted) at its final pose. The map's downsampled cloud and features are computed in
    `setup`, per map, as a robot would once. Open3D's RANSAC draws from its global generator, seeded
    (o3d.utility.random.seed) from the run's Generator before each run.
    """

    class Params(AlgorithmParams):
        voxel_m: float | None = Field(None, gt=0.0, description="Open3D's voxel_size (default: from the map)")
        voxel_factor: float = Field(4.0, gt=0.0, description="voxel = this x the map's median point spacing")

    counts_evaluations: ClassVar[bool] = False
    population_method = False  # one pose, one pass: not a global stage for hybrid

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.o3d = import_open3d()  # refused here, so that a grid naming it without the extra fails at load

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.problem = problem
        self.seed = int(rng.integers(2**31 - 1))
        self.voxel = self.config.voxel_m or self.config.voxel_factor * median_spacing(problem.map_points)
        centre = 0.5 * (problem.map_points.min(axis=0) + problem.map_points.max(axis=0))
        self.target = Cloud(self.o3d, problem.map_points, self.voxel, centre)  # per map: a robot pays it once
        self.finished = False

    def global_stage(self, source: Cloud) -> Any: ...

    def step(self) -> StepReport:
        o3d = self.o3d
        registration = o3d.pipelines.registration
        o3d.utility.random.seed(self.seed)
        source = Cloud(o3d, self.problem.scan_points, self.voxel, np.zeros(2))  # the scan's normals face the sensor
        coarse = self.global_stage(source)
        refined = registration.registration_icp(
            source.cloud,
            self.target.cloud,
            ICP_DISTANCE * self.voxel,
            coarse.transformation,
            registration.TransformationEstimationPointToPlane(),
        )
        pose = pose_of(np.asarray(refined.transformation))
        error = float(self.problem.objective(pose[None, :])[0])  # E at the final pose, for the rows: not counted
        self.finished = True
        return StepReport(
            best_error=error, mean_error=error, best_so_far_error=error, best_so_far_pose=pose, evaluations=0
        )


@register("open3d-ransac")
class Open3DRansac(Open3DRegistration):
    version = "2"  # bump when a run with the same parameters and seed could change

    def global_stage(self, source: Cloud) -> Any:
        registration = self.o3d.pipelines.registration
        distance = RANSAC_DISTANCE * self.voxel
        return registration.registration_ransac_based_on_feature_matching(
            source.cloud,
            self.target.cloud,
            source.features,
            self.target.features,
            True,
            distance,
            registration.TransformationEstimationPointToPoint(False),
            3,
            [
                registration.CorrespondenceCheckerBasedOnEdgeLength(0.9),
                registration.CorrespondenceCheckerBasedOnDistance(distance),
            ],
            registration.RANSACConvergenceCriteria(100000, 0.999),
        )


@register("open3d-fgr")
class Open3DFastGlobal(Open3DRegistration):
    version = "2"  # bump when a run with the same parameters and seed could change

    def global_stage(self, source: Cloud) -> Any:
        registration = self.o3d.pipelines.registration
        return registration.registration_fgr_based_on_feature_matching(
            source.cloud,
            self.target.cloud,
            source.features,
            self.target.features,
            registration.FastGlobalRegistrationOption(maximum_correspondence_distance=FGR_DISTANCE * self.voxel),
        )
