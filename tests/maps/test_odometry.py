"""The raw odometry of a log at each scan: CARMEN ODOM lines (raw, and re-anchored as the corrected logs write
them), a g2o file's chain of consecutive edges, the standard datasets and Killian. Bags: test_maps_bags."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from slambench.errors import InputError
from slambench.geometry import compose, wrap_angle
from slambench.maps import datasets
from slambench.maps.carmen import PoseGraph, read_g2o
from slambench.maps.killian import resolve_options
from slambench.maps.odometry import Odometry, inverse, scan_odometry, travelled

READINGS = " ".join(["2.0"] * 4)


def text(*values) -> str:
    """Numbers as written in a log, exactly (repr of the float)."""
    return " ".join(repr(float(v)) for v in values)


def flaser(pose, stamp: float) -> str:
    return f"FLASER 4 {READINGS} {text(*pose, *pose, stamp)} host {text(stamp)}"


def odom(pose, stamp: float) -> str:
    return f"ODOM {text(*pose)} 0 0 0 {text(stamp)} host {text(stamp)}"


def parse(tmp_path: Path, lines: list[str]) -> PoseGraph:
    path = tmp_path / "odom.log"
    path.write_text("\n".join(lines) + "\n")
    return read_g2o(path)


def relative(poses: np.ndarray) -> np.ndarray:
    """The motion from each pose to the next, in the frame of the first."""
    return compose(inverse(poses[:-1]), poses[1:])


def assert_poses(found: np.ndarray, expected: np.ndarray, atol: float = 1e-9) -> None:
    np.testing.assert_allclose(found[:, :2], expected[:, :2], atol=atol)
    assert np.abs(wrap_angle(found[:, 2] - expected[:, 2])).max() < atol


def test_a_raw_logs_odom_lines_are_interpolated_at_each_scans_stamp_across_pi_and_clamped(tmp_path):
    track = np.array([[1.0, 0.0, 3.0], [2.0, 1.0, -3.0], [3.0, 1.0, -3.0]])  # 3.0 to -3.0: 0.28 rad through pi
    corrected = [5.0, 5.0, 0.5]  # a laser line's own pose is never the odometry
    graph = parse(
        tmp_path,
        [
            flaser(corrected, 0.5),  # above every ODOM line: the first one
            odom(track[0], 1.0),
            "NEFF 12.5",
            flaser(corrected, 1.25),  # a quarter of the way to the next line
            odom(track[1], 2.0),
            flaser(corrected, 2.0),  # the stamp of the line above: that line
            odom(track[2], 3.0),
            flaser(corrected, 3.5),  # below every ODOM line: the last one
        ],
    )
    np.testing.assert_array_equal(graph.scans.stamp, [0.5, 1.25, 2.0, 3.5])
    quarter = [1.25, 0.25, wrap_angle(3.0 + 0.25 * (2 * np.pi - 6.0))]
    assert_poses(scan_odometry(graph), np.array([track[0], quarter, track[1], track[2]]))
    assert quarter[2] > 3.0  # turned on through pi, not back through 0
    np.testing.assert_array_equal(graph.odometry.stamps, [1.0, 2.0, 3.0])
    np.testing.assert_allclose(graph.scans.pose, [corrected] * 4)


def test_the_track_is_sorted_and_keeps_the_first_pose_of_a_stamp():
    track = Odometry.track(np.array([2.0, 1.0, 2.0]), np.array([[2.0, 0, 0], [1.0, 0, 7.0], [9.0, 0, 0]]))
    np.testing.assert_array_equal(track.stamps, [1.0, 2.0])
    np.testing.assert_allclose(track.poses, [[1.0, 0, wrap_angle(7.0)], [2.0, 0, 0]])
    assert_poses(
        track.at(np.array([0.0, 1.5, 5.0])),
        np.array([[1.0, 0, wrap_angle(7.0)], [1.5, 0, wrap_angle(7.0) / 2], [2, 0, 0]]),
    )


def test_odom_lines_re_anchored_at_every_scan_give_back_the_raw_drifting_odometry(tmp_path):
    # As the corrected logs are written: after each laser line an ODOM line repeats its corrected pose (stamp 0),
    # and the following lines integrate the odometry from there.
    rng = np.random.default_rng(4)
    steps = np.column_stack([np.full(40, 0.3), rng.normal(0, 0.02, 40), rng.normal(0.08, 0.05, 40)])
    raw = np.zeros((41, 3))
    for index, step in enumerate(steps):
        raw[index + 1] = compose(raw[index], step)
    stamps = 0.5 * np.arange(41)
    scans = np.arange(4, 41, 4)  # a scan at every fourth odometry line
    correction = np.column_stack([0.01 * scans, -0.02 * np.sqrt(scans), 0.004 * scans])
    corrected = compose(raw[scans], correction)  # what SLAM made of the drifting odometry
    lines, anchor = [], None  # anchor: (corrected pose, raw pose) of the last scan
    for index in range(41):
        written = raw[index] if anchor is None else compose(anchor[0], compose(inverse(anchor[1][None])[0], raw[index]))
        lines.append(odom(written, stamps[index]))
        if index in scans:
            pose = corrected[list(scans).index(index)]
            lines += [flaser(pose, stamps[index]), odom(pose, 0.0), "NEFF 10"]
            anchor = (pose, raw[index])
    graph = parse(tmp_path, lines)
    assert_poses(scan_odometry(graph), raw[scans])
    assert_poses(graph.scans.pose, corrected)
    # the repeated poses are no part of the track (their stamp 0 would put them first)
    np.testing.assert_array_equal(graph.odometry.stamps, stamps)
    assert_poses(graph.odometry.poses, raw)


@pytest.mark.parametrize(
    "line, message",
    [
        ("ODOM 1 2 3 0 0 0 4.0 host", "odom.log:2: ODOM needs 9 values, found 8"),
        ("ODOM 1 x 3 0 0 0 4.0 host 4.0", "odom.log:2: not a number: 'x'"),
        ("ODOM 1 2 3 0 0 0 nan host 4.0", "odom.log:2: non-finite"),
    ],
)
def test_a_malformed_odom_line_is_refused_naming_its_line(tmp_path, line, message):
    with pytest.raises(InputError, match=message):
        parse(tmp_path, [flaser([0, 0, 0], 1.0), line])


def test_a_log_without_odom_lines_or_vertices_has_no_odometry(tmp_path):
    graph = parse(tmp_path, [flaser([0, 0, 0], 1.0), flaser([1, 0, 0], 2.0)])
    assert graph.odometry is None and scan_odometry(graph) is None


def robotlaser(pose, stamp: float) -> str:
    return (
        f"ROBOTLASER1 0 -1.5708 3.1416 1.0472 50.0 0.1 0 4 {READINGS} 0 {text(*pose, *pose)} 0 0 0 0 0 {stamp} host 0"
    )


VERTICES = np.array([[1.0, 2.0, 0.1], [2.0, 2.2, 0.3], [2.9, 2.7, 0.6], [3.5, 3.5, 1.2]])
MEASUREMENTS = np.array([[1.1, 0.1, 0.25], [0.9, 0.2, 0.35], [0.8, 0.1, 0.5]])  # odometry, not the vertices'


def g2o(edges: list[tuple[int, int, np.ndarray]]) -> list[str]:
    lines = []
    for index, pose in enumerate(VERTICES):
        lines += [f"VERTEX_SE2 {index} {text(*pose)}", robotlaser(pose, 100.0 + index)]
    information = "500 0 0 500 0 5000"
    lines += [f"EDGE_SE2 {i} {j} {text(*m)} {information}" for i, j, m in edges]
    return lines


def test_a_g2o_files_odometry_is_its_chain_of_consecutive_edges(tmp_path):
    loop = (3, 0, np.array([-2.0, -1.0, -1.1]))  # a loop closure: no odometry
    graph = parse(tmp_path, g2o([(i, i + 1, MEASUREMENTS[i]) for i in range(3)] + [loop]))
    expected = [VERTICES[0]]
    for step in MEASUREMENTS:
        expected.append(compose(expected[-1], step))
    odometry = scan_odometry(graph)
    assert_poses(odometry, np.array(expected))
    assert np.hypot(*(odometry[1:, :2] - VERTICES[1:, :2]).T).min() > 0.03  # the vertices are the corrected poses
    np.testing.assert_array_equal(graph.scans.stamp, [100.0, 101.0, 102.0, 103.0])
    assert_poses(relative(odometry), MEASUREMENTS)


def test_a_g2o_file_missing_a_consecutive_edge_has_no_odometry(tmp_path):
    graph = parse(tmp_path, g2o([(0, 1, MEASUREMENTS[0]), (2, 3, MEASUREMENTS[2]), (0, 2, MEASUREMENTS[1])]))
    assert graph.odometry is None and scan_odometry(graph) is None
    assert len(graph.scans) == 4  # the scans themselves are read as ever


def test_travelled_is_the_cumulative_path_length():
    poses = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 1.0], [3.0, 4.0, 2.0], [3.0, 6.0, 0.0]])
    np.testing.assert_allclose(travelled(poses), [0.0, 5.0, 5.0, 7.0])
    assert travelled(np.zeros((0, 3))).shape == (0,)


@pytest.mark.parametrize("name", sorted(datasets.DATASETS))
def test_the_corrected_logs_odometry_moves_like_their_poses_and_drifts_from_them(carmen, name):
    path = Path(os.environ["SLAMBENCH_DATA"]) / datasets.DATASETS[name].filename
    if not path.is_file():
        pytest.skip(f"{path} is absent")
    graph = read_g2o(path)
    odometry, corrected = scan_odometry(graph), graph.scans.pose
    assert odometry.shape == corrected.shape and np.isfinite(odometry).all() and np.isfinite(graph.scans.stamp).all()
    step = np.hypot(*(relative(odometry)[:, :2] - relative(corrected)[:, :2]).T)
    # From one scan to the next (0.1 to 1 m) the odometry is a few cm off the corrected motion: Intel 5.3 cm on
    # 0.67 m steps (its odometry runs 3 % long), csail 8.9 cm, the others 2.7 to 6.5 cm...
    assert np.median(step) < (0.06 if name == "intel" else 0.1)
    # ... and its poses, in their own frame, drift metres away (Intel: 15 m median, 62 m at the end).
    assert np.median(np.hypot(*(odometry[:, :2] - corrected[:, :2]).T)) > 1.0


def test_killians_odometry_is_its_edge_chain_drifting_metres_in_1000_scans():
    graph = resolve_options({"scan": 0}, Path("."))[1].graph()
    odometry, corrected = scan_odometry(graph), graph.scans.pose
    assert odometry.shape == (3873, 3) and np.isfinite(odometry).all()
    assert_poses(odometry[:1], corrected[:1])  # chained from the first vertex
    assert np.median(np.hypot(*(relative(odometry)[:, :2] - relative(corrected)[:, :2]).T)) < 0.01
    drift = np.hypot(*(odometry[1000, :2] - corrected[1000, :2]))
    assert 3.0 < drift < 30.0  # 9.7 m after 1000 scans (about 500 m of path)
