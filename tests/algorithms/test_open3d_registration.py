"""open3d-ransac and open3d-fgr: Open3D's global registration (slambench/algorithms/open3d_registration.py)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from slambench.algorithms import open3d_registration
from slambench.algorithms.base import create, registered
from slambench.algorithms.open3d_registration import NotPlanar, planar_normals, pose_of
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.one_run import run_one
from slambench.errors import SlambenchError
from slambench.search.spacing import median_spacing


def open3d_installed() -> bool:
    try:
        import open3d  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


needs_open3d = pytest.mark.skipif(not open3d_installed(), reason="needs the optional extra 'field' (open3d)")


@pytest.mark.parametrize("name", ["open3d-ransac", "open3d-fgr"])
def test_without_open3d_they_are_refused_in_one_line_naming_the_extra(name, monkeypatch):
    monkeypatch.setitem(sys.modules, "open3d", None)  # what an interpreter without the package gives: ImportError
    with pytest.raises(SlambenchError) as error:
        create(name)
    message = str(error.value)
    assert "\n" not in message and "'field'" in message and 'pip install "slambench[field]"' in message


def test_they_declare_that_they_never_evaluate_e():
    for name in ("open3d-ransac", "open3d-fgr"):
        assert registered()[name].counts_evaluations is False
    assert all(cls.counts_evaluations for name, cls in registered().items() if not name.startswith("open3d"))


def test_the_pose_of_a_planar_transformation():
    alpha = 0.7
    transformation = np.eye(4)
    transformation[:2, :2] = [[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]]
    transformation[:2, 3] = [1.5, -2.0]
    np.testing.assert_allclose(pose_of(transformation), [1.5, -2.0, alpha])


def mirrored(alpha: float = 0.7) -> np.ndarray:
    """A rotation by pi about the x axis after a turn by alpha about z: the scan mirrored (R33 = -1)."""
    turn = np.eye(4)
    turn[:2, :2] = [[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]]
    flip = np.diag([1.0, -1.0, -1.0, 1.0])
    transformation = turn @ flip
    transformation[:2, 3] = [1.5, -2.0]
    return transformation


def test_a_mirrored_transformation_is_refused_with_its_reason_not_projected():
    with pytest.raises(NotPlanar, match=r"left the plane \(R33 = -1\.000 < 0\.99"):
        pose_of(mirrored())
    tilted = np.eye(4)
    tilt = math.radians(10.0)  # R33 = cos 10 degrees = 0.985: refused too; 5 degrees (0.996) is read
    tilted[1:3, 1:3] = [[math.cos(tilt), -math.sin(tilt)], [math.sin(tilt), math.cos(tilt)]]
    with pytest.raises(NotPlanar):
        pose_of(tilted)
    tilt = math.radians(5.0)
    tilted[1:3, 1:3] = [[math.cos(tilt), -math.sin(tilt)], [math.sin(tilt), math.cos(tilt)]]
    np.testing.assert_allclose(pose_of(tilted), [0.0, 0.0, 0.0], atol=1e-12)


@needs_open3d
@pytest.mark.parametrize("name", ["open3d-ransac", "open3d-fgr"])
def test_a_run_whose_transformation_left_the_plane_is_a_failed_row_that_says_why(name, make_grid, monkeypatch):
    import open3d

    class Mirrored:
        transformation = mirrored()

    monkeypatch.setattr(open3d.pipelines.registration, "registration_icp", lambda *args, **kwargs: Mirrored())
    (spec,) = expand(load_grid(make_grid(seeds=1, problems=["global"], algorithms=[name])))
    result = run_one(spec)
    assert result.run["status"] == "failed" and result.run["success"] is False
    assert result.run["message"].startswith("NotPlanar: the transformation left the plane (R33 = -1.000")
    assert result.generations.num_rows == 0


def test_the_methods_version_counts_the_refusal():
    assert registered()["open3d-ransac"].version == registered()["open3d-fgr"].version == "2"


def test_normals_lie_in_the_plane_across_the_line_and_face_the_given_point():
    wall = np.column_stack([np.linspace(0.0, 2.0, 21), np.full(21, 1.0)])  # y = 1, spacing 0.1
    normals = planar_normals(wall, radius=0.25, max_nn=30, towards=np.array([1.0, 0.0]))
    np.testing.assert_allclose(normals, np.tile([0.0, -1.0], (21, 1)), atol=1e-12)
    assert median_spacing(wall) == pytest.approx(0.1)


@needs_open3d
def test_ransac_localises_the_small_room_globally(small_problem, run):
    problem = small_problem("global")
    # The small room's scan keeps one map point in six (0.6 m apart): a voxel of two map spacings.
    report = run(create("open3d-ransac", {"voxel_factor": 2.0}), problem, 1, 5)[-1]
    assert np.hypot(*(report.best_so_far_pose[:2] - problem.truth[:2])) < 0.02
    assert abs(report.best_so_far_pose[2] - problem.truth[2]) < math.radians(0.5)
    assert problem.evaluations == 0 and report.evaluations == 0
    assert report.best_so_far_error == pytest.approx(problem.objective(report.best_so_far_pose[None, :])[0])


@needs_open3d
@pytest.mark.parametrize("name", ["open3d-ransac", "open3d-fgr"])
def test_one_step_runs_the_pipeline_and_finishes(name, small_problem, run):
    reports = run(create(name), small_problem("global"), 3, 10)
    assert len(reports) == 1


@needs_open3d
@pytest.mark.parametrize("name", ["open3d-ransac", "open3d-fgr"])
def test_the_same_seed_gives_the_same_pose(name, small_problem, run):
    poses = [
        run(create(name, {"voxel_factor": 1.0}), small_problem("global"), seed, 1)[-1].best_so_far_pose
        for seed in (5, 5, 6)
    ]
    np.testing.assert_array_equal(poses[0], poses[1])


@needs_open3d
def test_the_voxel_is_scaled_to_the_maps_resolution(small_problem):
    problem = small_problem("global")
    algorithm = create("open3d-ransac")
    algorithm.setup(problem, np.random.default_rng(0))
    assert algorithm.voxel == pytest.approx(4.0 * median_spacing(problem.map_points))
    explicit = create("open3d-ransac", {"voxel_m": 0.3})
    explicit.setup(problem, np.random.default_rng(0))
    assert explicit.voxel == 0.3


def test_the_module_names_open3ds_pipeline_constants():
    # Open3D's tutorial, in voxels: normals 2, features 5, RANSAC 1.5, FGR 0.5, the ICP refinement 0.4.
    constants = open3d_registration
    assert (constants.NORMAL_RADIUS, constants.FEATURE_RADIUS) == (2.0, 5.0)
    assert (constants.RANSAC_DISTANCE, constants.FGR_DISTANCE, constants.ICP_DISTANCE) == (1.5, 0.5, 0.4)
