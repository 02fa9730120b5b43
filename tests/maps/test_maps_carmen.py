"""CARMEN logs beyond Killian: FLASER lines, own poses or a g2o poses file, `log:` entries and their suites."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from support.carmen_logs import flaser_line, lap_poses, wall_distance, write_log

from slambench.errors import InputError
from slambench.geometry import transform_points
from slambench.maps import carmen, load_map, logs
from slambench.maps.suites import instances


@pytest.fixture(scope="module")
def ring(tmp_path_factory) -> tuple[Path, np.ndarray]:
    folder = tmp_path_factory.mktemp("ring")
    poses = lap_poses()
    return write_log(folder, poses), poses


def test_flaser_lines_are_read_with_their_poses_and_beams(ring):
    path, poses = ring
    scans = carmen.read_g2o(path).scans
    assert len(scans) == len(poses)
    np.testing.assert_allclose(scans.pose, poses, atol=1e-6)
    assert np.allclose(scans.start_angle, -np.pi / 2) and np.allclose(scans.resolution, np.pi / 180)
    assert np.all(scans.vertex == -1) and np.all(scans.offset == 0)
    world = scans.world_points(np.arange(0, len(scans), 37), max_range=30.0)
    assert wall_distance(world).max() < 1e-3


def test_a_flaser_line_of_181_readings_spans_180_degrees_inclusive(tmp_path):
    pose = np.array([30.0, 4.0, 0.0])
    path = tmp_path / "one.log"
    path.write_text(flaser_line(pose, count=181) + "\n")
    scans = carmen.read_g2o(path).scans
    assert scans.resolution[0] == pytest.approx(np.pi / 180)
    points = transform_points(pose, scans.robot_points(0, 30.0))[0]
    assert wall_distance(points).max() < 1e-3


def test_a_log_entry_is_a_regional_map_around_its_scan(ring):
    path, poses = ring
    data = load_map({"name": "ring", "log": str(path), "scan": 30, "frame": "log"})
    np.testing.assert_allclose(data.truth, poses[30], atol=1e-6)
    assert wall_distance(data.map_points).max() < 0.05
    assert data.name == "ring"


def test_a_log_suite_works_like_real_with_each_pass_held_out(ring):
    path, poses = ring
    entry = {"name": "ring", "log": str(path), "queries": 4, "query_seed": 3}
    suite = instances(entry)
    assert len(suite) == 4 and suite == instances(dict(entry))
    lap = len(poses) // 2
    for instance in suite:
        assert instance.id == f"scan-{instance.entry['scan']}" and instance.entry["holdout"] == "pass"
        data = load_map(instance.entry)
        assert wall_distance(transform_points(poses[instance.entry["scan"]], data.scan_points)[0]).max() < 1e-3
        arrays = logs.regional_map(carmen.read_g2o(path), instance.entry["scan"], 20.0, 10, 30.0, "pass")
        # The map comes from the other lap only: the query's own lap drove through the region once.
        assert np.all(arrays["sources"] // lap != instance.entry["scan"] // lap)
    with pytest.raises(InputError, match="maps.ring.queries: asked for 500 queries"):
        instances({**entry, "queries": 500})


def test_a_g2o_poses_file_replaces_the_logs_poses(tmp_path):
    poses = lap_poses()
    drifted = poses + np.column_stack([np.linspace(0, 3, len(poses)), np.zeros(len(poses)), np.zeros(len(poses))])
    log = write_log(tmp_path, poses, written=drifted)  # the log's own poses drift (odometry)
    g2o = tmp_path / "corrected.g2o"
    g2o.write_text("".join(f"VERTEX_SE2 {i} {x!r} {y!r} {a!r}\n" for i, (x, y, a) in enumerate(poses.tolist())))
    entry = {"name": "ring", "log": str(log), "scan": 100, "frame": "log"}
    assert wall_distance(load_map(entry).map_points).max() > 0.5
    corrected = load_map({**entry, "poses": str(g2o)})
    assert wall_distance(corrected.map_points).max() < 0.05
    np.testing.assert_allclose(corrected.truth, poses[100], atol=1e-9)
    g2o.write_text("VERTEX_SE2 0 0 0 0\n")
    with pytest.raises(InputError, match="the poses file has 1 VERTEX_SE2 poses but the log has"):
        load_map({**entry, "poses": str(g2o), "scan": 10})


@pytest.mark.parametrize(
    "lines, message",
    [
        (["PARAM x 1", "ODOM 0 0 0 0 0 0 1 h 1"], "ring.log: no laser scans \\(ROBOTLASER1 or FLASER lines\\)"),
        (["FLASER 3 1.0 2.0 0 0 0 0 0 0 1 h 1"], "ring.log:1: the reading count says 3 readings"),
        (["FLASER 2 1.0 nan 0 0 0 0 0 0 1 h 1"], "ring.log:1: non-finite"),
        (["FLASER 0 0 0 0 0 0 0 1 h 1"], "ring.log:1: the reading count must be a positive"),
    ],
)
def test_bad_logs_name_the_file_and_the_line(tmp_path, lines, message):
    path = tmp_path / "ring.log"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=message):
        load_map({"name": "ring", "log": str(path), "scan": 0})


def test_log_entries_need_a_scan_or_queries_and_an_existing_file(tmp_path, ring):
    path, _ = ring
    with pytest.raises(InputError, match="maps.ring: a log entry needs 'scan:'"):
        load_map({"name": "ring", "log": str(path)})
    with pytest.raises(InputError, match="missing.log: maps.ring.log: file not found"):
        load_map({"name": "ring", "log": str(tmp_path / "missing.log"), "scan": 1})
    with pytest.raises(InputError, match="maps.ring.poses: file not found"):
        load_map({"name": "ring", "log": str(path), "scan": 1, "poses": str(tmp_path / "none.g2o")})
