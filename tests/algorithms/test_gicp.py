"""gicp and vgicp: small_gicp's registration (slambench/algorithms/gicp.py)."""

from __future__ import annotations

import importlib.util
import math
import sys

import numpy as np
import pytest

from slambench.algorithms import gicp
from slambench.algorithms.base import create
from slambench.algorithms.gicp import LeftThePlane, planar_cloud, planar_pose, transform_of
from slambench.errors import SlambenchError

needs_small_gicp = pytest.mark.skipif(
    importlib.util.find_spec("small_gicp") is None, reason="needs the optional extra 'field' (small_gicp)"
)


@pytest.mark.parametrize("name", ["gicp", "vgicp"])
def test_without_small_gicp_they_are_refused_in_one_line_naming_the_extra(name, monkeypatch):
    monkeypatch.setitem(sys.modules, "small_gicp", None)
    with pytest.raises(SlambenchError) as error:
        create(name)
    message = str(error.value)
    assert "\n" not in message and "'field'" in message and 'pip install "slambench[field]"' in message


def test_a_planar_transform_reads_as_its_pose_and_one_that_leaves_the_plane_fails():
    pose = np.array([1.5, -2.0, 0.7])
    np.testing.assert_allclose(planar_pose(transform_of(pose), "gicp"), pose)
    tilted = transform_of(pose)
    c, s = math.cos(0.01), math.sin(0.01)
    tilted[:3, :3] = tilted[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])  # 0.6 degrees about x
    with pytest.raises(LeftThePlane, match="R33"):
        planar_pose(tilted, "gicp")
    lifted = transform_of(pose)
    lifted[2, 3] = 0.01
    with pytest.raises(LeftThePlane, match="t_z"):
        planar_pose(lifted, "gicp")


def _corridor(length: float = 8.0, width: float = 2.0, spacing: float = 0.05) -> np.ndarray:
    """Two walls and two end walls at non-integer coordinates, an alcove on one side: no symmetry."""
    segments = [
        ((0.3, 0.4), (0.3 + length, 0.4)),
        ((0.3, 0.4 + width), (0.3 + length, 0.4 + width)),
        ((0.3, 0.4), (0.3, 0.4 + width)),
        ((0.3 + length, 0.4), (0.3 + length, 0.4 + width)),
        ((3.1, 0.4 + width), (3.1, 0.4 + width + 1.2)),
        ((3.1, 0.4 + width + 1.2), (4.3, 0.4 + width + 1.2)),
        ((4.3, 0.4 + width), (4.3, 0.4 + width + 1.2)),
    ]
    return np.concatenate(
        [np.linspace(a, b, int(math.hypot(b[0] - a[0], b[1] - a[1]) / spacing) + 1) for a, b in segments]
    )


def _problem_of(map_points: np.ndarray, truth: np.ndarray):
    from slambench.maps import MapData
    from slambench.search.problem import problem_from_map

    cos, sin = math.cos(truth[2]), math.sin(truth[2])
    relative = map_points - truth[:2]
    scan = np.column_stack([cos * relative[:, 0] + sin * relative[:, 1], -sin * relative[:, 0] + cos * relative[:, 1]])
    data = MapData(name="corridor", map_points=map_points, scan_points=scan, truth=truth.copy())
    return problem_from_map(data, "local", objective="exact")


@needs_small_gicp
def test_gicp_solves_the_local_problem_of_a_corridor_to_a_few_centimetres(run):
    # With the library's defaults it converges (translation_epsilon) 2 to 3 cm along the corridor from the truth;
    # vgicp's one-voxel correspondences lose it on this case (0.1 to 0.9 m: see docs/algorithms.md).
    name = "gicp"
    truth = np.array([4.2, 1.3, 0.35])
    problem = _problem_of(_corridor(), truth)
    reports = run(create(name), problem, 3, 5)
    assert len(reports) == 1  # one registration, then finished
    pose = reports[-1].best_so_far_pose
    assert np.hypot(*(pose[:2] - truth[:2])) < 0.04
    assert abs(pose[2] - truth[2]) < math.radians(0.15)
    assert reports[-1].best_so_far_error == pytest.approx(problem.objective(pose[None, :])[0])
    assert reports[-1].evaluations == problem.evaluations


@needs_small_gicp
def test_gicp_localises_the_small_room_from_a_nearby_start(centred_small_problem, run):
    problem = centred_small_problem.fresh()  # starts within 0.3 m and 30 degrees of the truth
    report = run(create("gicp"), problem, 1, 5)[-1]
    assert np.hypot(*(report.best_so_far_pose[:2] - problem.truth[:2])) < 0.03
    assert abs(report.best_so_far_pose[2] - problem.truth[2]) < math.radians(0.5)


@needs_small_gicp
@pytest.mark.parametrize("name", ["gicp", "vgicp"])
def test_the_driver_gives_what_the_library_s_one_call_align_gives(name):
    import small_gicp

    truth = np.array([4.2, 1.3, 0.35])
    problem = _problem_of(_corridor(), truth)
    method = create(name)
    method.setup(problem, np.random.default_rng(0))
    start = truth + np.array([0.2, -0.1, 0.2])
    pose, _ = method.register(start, 20)
    options = {"voxel_resolution": 1.0} if name == "vgicp" else {}
    result = small_gicp.align(
        planar_cloud(problem.map_points),
        planar_cloud(problem.scan_points),
        transform_of(start),
        registration_type=name.upper(),
        **options,
    )
    np.testing.assert_array_equal(pose, planar_pose(result.T_target_source, name))


@needs_small_gicp
@pytest.mark.parametrize("name", ["gicp", "vgicp"])
def test_the_same_seed_gives_the_same_run_and_the_global_run_spends_its_budget(name, small_problem, run, trace):
    first = trace(run(create(name), small_problem("global"), 4, 6))
    second = trace(run(create(name), small_problem("global"), 4, 6))
    np.testing.assert_array_equal(first, second)
    spent = first[:, -1]  # the run's budget is generations x population, 180
    assert np.all(np.diff(spent[:3]) >= 30) and 180 <= spent[-1] < 180 + 30


@needs_small_gicp
def test_a_registration_that_leaves_the_plane_fails_the_run(small_problem, run, monkeypatch):
    def tilted(self, start, max_iterations):
        class Result:
            T_target_source = start @ np.diag([1.0, -1.0, -1.0, 1.0])  # the scan mirrored
            iterations = 3

        return Result()

    monkeypatch.setattr(gicp.Gicp, "align", tilted)
    with pytest.raises(LeftThePlane, match="left the plane"):
        run(create("gicp"), small_problem("local"), 1, 5)
