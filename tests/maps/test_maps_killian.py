"""The g2o / CARMEN parser on the real Killian Court file, the regional `real` map, and malformed files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

import slambench
from slambench.errors import InputError
from slambench.geometry import transform_points
from slambench.maps import carmen, killian, load_map, logs


@pytest.fixture(scope="module")
def graph():
    return killian.read_embedded()


@pytest.fixture(scope="module")
def real():
    return load_map("real")


def laser_line(
    ranges: list[str], laser_pose: str = "0 0 0", robot_pose: str = "0 0 0", count: int | None = None
) -> str:
    count = len(ranges) if count is None else count
    return (
        f"ROBOTLASER1 0 -1.570796 3.141593 0.017453 50.0 0.1 0 {count} {' '.join(ranges)} 0 "
        f"{laser_pose} {robot_pose} 0 0 0 0 0 1.5 host 2.5"
    )


def write(tmp_path: Path, lines: list[str]) -> Path:
    path = tmp_path / "log.g2o"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_the_killian_file_has_its_poses_edges_and_scans(graph):
    assert len(graph.ids) == 3873 and len(graph.poses) == 3873
    assert len(graph.edges) == 4987
    scans = graph.scans
    assert scans.ranges.shape == (3873, 180) and not np.isnan(scans.ranges).any()
    assert scans.start_angle == pytest.approx(np.full(3873, -np.pi / 2), abs=1e-6)
    assert scans.resolution == pytest.approx(np.full(3873, np.deg2rad(1.0)), abs=1e-6)
    assert np.all(scans.max_range == 50.0)


def test_each_scan_is_taken_at_its_vertex(graph):
    np.testing.assert_array_equal(graph.scans.vertex, np.arange(3873))  # each ROBOTLASER1 follows its vertex
    np.testing.assert_array_equal(graph.scans.pose, graph.poses)
    assert np.abs(graph.scans.offset).max() < 1e-5  # in this file the laser pose is the robot pose


def test_the_laser_offset_is_applied_and_no_returns_are_dropped(tmp_path):
    # The laser sits 0.5 m ahead of the robot, turned by 90 degrees; the beam at 0 degrees (index 90) reads 1 m.
    ranges = ["50.0"] * 180
    ranges[90] = "1.0"
    path = write(
        tmp_path, ["VERTEX_SE2 0 10 20 0", laser_line(ranges, laser_pose="3.5 4 1.570796", robot_pose="3 4 0")]
    )
    graph = carmen.read_g2o(path)
    assert graph.scans.offset[0] == pytest.approx([0.5, 0.0, np.pi / 2], abs=1e-6)
    points = graph.scans.robot_points(0)
    assert points == pytest.approx(np.array([[0.5, 1.0]]), abs=1e-4)  # the file's angles have 6 decimals
    assert graph.scans.world_points(np.array([0])) == pytest.approx(np.array([[10.5, 21.0]]), abs=1e-4)


def test_a_log_without_vertices_uses_the_laser_lines_robot_poses(tmp_path):
    path = write(tmp_path, [laser_line(["2.0"] * 3, robot_pose="1 2 0.5", laser_pose="1 2 0.5")])
    graph = carmen.read_g2o(path)
    assert graph.scans.pose[0] == pytest.approx([1.0, 2.0, 0.5])
    assert len(graph.ids) == 0


def test_the_real_map_holds_out_the_query_scan_and_its_neighbours(graph, real):
    options = killian.DEFAULT_OPTIONS
    query, exclude = options["scan"], options["exclude"]
    arrays = logs.regional_map(graph, query, options["region"], exclude, options["query_range"])
    origin = np.round(graph.poses[query][:2])  # the default frame: the region's centre, rounded to 1 m
    np.testing.assert_array_equal(arrays["map_points"] - origin, real.map_points)  # the cached map is this one
    sources = arrays["sources"]
    assert len(sources) > 50
    assert np.all(np.abs(sources - query) > exclude)
    assert set(sources) & set(range(query - exclude, query + exclude + 1)) == set()
    np.testing.assert_array_equal(real.truth, graph.poses[query] - [*origin, 0.0])
    query_world = transform_points(real.truth, real.scan_points)[0]
    assert cKDTree(real.map_points).query(query_world)[0].min() > 0.0


def test_the_real_map_is_a_20_m_region_with_the_query_clipped_to_30_m(real):
    lower, upper = real.global_box
    np.testing.assert_allclose(upper - lower, [20.0, 20.0, 2 * np.pi])
    np.testing.assert_allclose((upper[:2] + lower[:2]) / 2, real.truth[:2])
    assert np.hypot(*real.scan_points.T).max() <= 30.0
    assert len(real.scan_points) >= 150
    # Every query point has its wall in the map: none is far from a map point.
    query_world = transform_points(real.truth, real.scan_points)[0]
    assert np.percentile(cKDTree(real.map_points).query(query_world)[0], 95) < 0.1


def test_the_real_scan_fits_its_map_at_the_corrected_pose():
    problem = slambench.load_problem("real", "local", objective="exact")
    per_point = problem.exact_error(problem.truth)[0] / len(problem.scan_points)
    assert per_point < 0.005  # about 4 cm RMS: laser noise, 1 degree beams, and the SLAM residual between passes


def test_other_scans_and_regions_are_options(graph):
    data = load_map({"name": "real", "scan": 1150, "region": 10, "exclude": 3})
    np.testing.assert_array_equal(data.truth, graph.poses[1150] - [*np.round(graph.poses[1150][:2]), 0.0])
    np.testing.assert_allclose(data.global_box[1][:2] - data.global_box[0][:2], [10.0, 10.0])


@pytest.mark.parametrize(
    ("options", "words"),
    [
        ({"colour": 1}, "known: file, scan"),
        ({"scan": -1}, "scan"),
        ({"scan": 99999}, "below 3873"),
        ({"region": 0}, "region"),
        ({"file": "no/such.g2o"}, "file not found"),
    ],
)
def test_bad_options_are_refused(options, words):
    with pytest.raises(InputError, match=words):
        load_map({"name": "real", **options})


VERTEX = "VERTEX_SE2 0 1.0 2.0 0.5"
GOOD_LASER = laser_line(["1.0", "2.0", "3.0"])


@pytest.mark.parametrize(
    ("lines", "bad_line", "words"),
    [
        ([VERTEX, GOOD_LASER, "VERTEX_SE2 1 abc 2.0 0.5"], 3, "not a number"),
        ([VERTEX, GOOD_LASER, "VERTEX_SE2 1 nan 2.0 0.5"], 3, "non-finite"),
        ([VERTEX, laser_line(["1.0", "nan", "3.0"])], 2, "non-finite"),
        ([VERTEX, laser_line(["1.0", "2.0", "3.0"], count=5)], 2, "does not match"),
        ([VERTEX, laser_line([], count=0)], 2, "empty scan"),
        ([VERTEX, "VERTEX_SE2 1 1.0 2.0"], 2, "needs 4 values"),
        ([VERTEX, GOOD_LASER, "EDGE_SE2 0 7 1 0 0 500 0 0 500 0 5000"], 3, "vertex id"),
        ([GOOD_LASER, VERTEX], 1, "before any VERTEX_SE2"),
        ([VERTEX, GOOD_LASER, GOOD_LASER], 3, "second ROBOTLASER1"),
    ],
)
def test_malformed_g2o_files_name_the_file_and_the_line(tmp_path, lines, bad_line, words):
    path = write(tmp_path, lines)
    with pytest.raises(InputError, match=words) as caught:
        carmen.read_g2o(path)
    assert str(caught.value).startswith(f"{path}:{bad_line}: ")


def test_a_missing_g2o_file_is_named(tmp_path):
    with pytest.raises(InputError, match="file not found") as caught:
        carmen.read_g2o(tmp_path / "absent.g2o")
    assert str(tmp_path / "absent.g2o") in str(caught.value)


def test_the_log_frame_keeps_the_logs_coordinates_and_the_region_frame_only_translates(graph, real):
    log = load_map({"name": "real", "frame": "log"})
    np.testing.assert_array_equal(log.truth, graph.poses[killian.DEFAULT_OPTIONS["scan"]])
    shift = log.truth[:2] - real.truth[:2]
    np.testing.assert_allclose(shift, np.round(log.truth[:2]))  # a whole-metre translation, no rotation
    assert np.abs(real.truth[:2]).max() <= 0.5
    np.testing.assert_allclose(log.map_points - shift, real.map_points)
    np.testing.assert_allclose(log.global_box[0][:2] - shift, real.global_box[0][:2])
    with pytest.raises(InputError, match="frame"):
        load_map({"name": "real", "frame": "utm"})
