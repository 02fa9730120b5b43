"""ROS bags as logs: bags written with rosbags' own writers (both ROS versions) from scans simulated in a ring
corridor read back to the same instances as the equivalent CARMEN log; bad bags one line each."""

from __future__ import annotations

import json
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore
from support.carmen_logs import WALLS, lap_poses, wall_distance
from typer.testing import CliRunner

from slambench.cli import app
from slambench.errors import InputError
from slambench.geometry import wrap_angle
from slambench.maps import bags, load_map
from slambench.maps.laser import cast_rays
from slambench.maps.logs import map_cache_path
from slambench.maps.odometry import scan_odometry
from slambench.maps.suites import instances

BEAMS = 180
START = float(np.float32(-np.pi / 2))  # what a LaserScan (float32 fields) carries
STEP = float(np.float32(np.pi / BEAMS))
RANGE_MAX = 81.0
KINDS = ("ros1", "ros2-sqlite", "ros2-mcap")


def simulated(poses: np.ndarray) -> np.ndarray:
    """float32 ranges (n, BEAMS) of the ring's walls, no-returns at 81.91 m (beyond RANGE_MAX)."""
    angles = START + STEP * np.arange(BEAMS)
    ranges = np.array([cast_rays(p[:2], p[2] + angles, WALLS) for p in poses])
    ranges[~np.isfinite(ranges)] = 81.91
    return ranges.astype(np.float32)


def quaternion(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2))


def write_bag(path: Path, kind: str, poses: np.ndarray, pose_type: str = "PoseStamped", extra=None) -> Path:
    """A bag of /scan (LaserScan) and /pose (pose_type) stamped alike, with rosbags' writer for `kind`."""
    ros1 = kind == "ros1"
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
    t = store.types
    ranges = simulated(poses)

    def header(index: int, frame: str):
        stamp = t["builtin_interfaces/msg/Time"](sec=1 + index // 10, nanosec=(index % 10) * 100_000_000)
        if ros1:
            return t["std_msgs/msg/Header"](seq=index, stamp=stamp, frame_id=frame)
        return t["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def pose_msg(pose):
        return t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](x=float(pose[0]), y=float(pose[1]), z=0.0),
            orientation=t["geometry_msgs/msg/Quaternion"](*quaternion(pose[2])),
        )

    def covariance(pose):
        return t["geometry_msgs/msg/PoseWithCovariance"](pose=pose_msg(pose), covariance=np.zeros(36))

    writer = Writer1(path) if ros1 else Writer2(path, version=9, storage_plugin=_plugin(kind))
    serialize = store.serialize_ros1 if ros1 else store.serialize_cdr
    pose_msgtype = {
        "PoseStamped": "geometry_msgs/msg/PoseStamped",
        "PoseWithCovarianceStamped": "geometry_msgs/msg/PoseWithCovarianceStamped",
        "Odometry": "nav_msgs/msg/Odometry",
    }[pose_type]
    with writer:
        scan_connection = writer.add_connection("/scan", bags.LASER_SCAN, typestore=store)
        pose_connection = writer.add_connection("/pose", pose_msgtype, typestore=store)
        for index, pose in enumerate(poses):
            time_ns = (1 + index // 10) * 10**9 + (index % 10) * 100_000_000
            scan = t[bags.LASER_SCAN](
                header=header(index, "laser"),
                angle_min=START,
                angle_max=START + STEP * (BEAMS - 1),
                angle_increment=STEP,
                time_increment=0.0,
                scan_time=0.1,
                range_min=0.0,
                range_max=RANGE_MAX,
                ranges=ranges[index],
                intensities=np.zeros(0, dtype=np.float32),
            )
            writer.write(scan_connection, time_ns, serialize(scan, bags.LASER_SCAN))
            if pose_type == "PoseStamped":
                message = t[pose_msgtype](header=header(index, "map"), pose=pose_msg(pose))
            elif pose_type == "PoseWithCovarianceStamped":
                message = t[pose_msgtype](header=header(index, "map"), pose=covariance(pose))
            else:
                twist = t["geometry_msgs/msg/TwistWithCovariance"](
                    twist=t["geometry_msgs/msg/Twist"](
                        linear=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                        angular=t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0),
                    ),
                    covariance=np.zeros(36),
                )
                message = t[pose_msgtype](
                    header=header(index, "map"), child_frame_id="laser", pose=covariance(pose), twist=twist
                )
            writer.write(pose_connection, time_ns, serialize(message, pose_msgtype))
        if extra is not None:
            extra(writer, store, serialize)
    return path


def _plugin(kind: str):
    return StoragePlugin.MCAP if kind == "ros2-mcap" else StoragePlugin.SQLITE3


def equivalent_log(path: Path, poses: np.ndarray) -> Path:
    """The CARMEN log (ROBOTLASER1 lines) of the same data: the bag's float32 beams and the yaw its quaternion gives."""
    ranges = simulated(poses)
    lines = []
    for index, pose in enumerate(poses):
        yaw = bags.yaw_of(SimpleNamespace(**dict(zip("xyzw", quaternion(pose[2]), strict=True))))
        at = f"{float(pose[0])!r} {float(pose[1])!r} {yaw!r}"
        readings = " ".join(repr(float(r)) for r in ranges[index])
        lines.append(
            f"ROBOTLASER1 0 {START!r} {np.pi!r} {STEP!r} {RANGE_MAX!r} 0.01 0 {BEAMS} {readings} 0 "
            f"{at} {at} 0 0 0 0 0 {index / 10} host 0"
        )
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def ring(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bags")
    poses = lap_poses()
    return folder, poses, equivalent_log(folder / "ring.log", poses)


def bag_entry(bag: Path, **options) -> dict:
    return {"name": "mybot", "bag": str(bag), "scan_topic": "/scan", "pose_topic": "/pose", **options}


def assert_same_poses(found: np.ndarray, expected: np.ndarray) -> None:
    np.testing.assert_allclose(found[:, :2], expected[:, :2], atol=1e-9)
    assert np.abs(wrap_angle(found[:, 2] - expected[:, 2])).max() < 1e-9


def bag_source(entry: dict) -> bags.BagSource:
    return bags.resolve_bag_options("mybot", {k: v for k, v in entry.items() if k != "name"}, Path("."))[1]


@pytest.mark.parametrize("kind", KINDS)
def test_a_bag_gives_the_instances_and_maps_of_the_equivalent_log(ring, kind):
    folder, poses, log = ring
    bag = write_bag(folder / f"run-{kind}{'.bag' if kind == 'ros1' else ''}", kind, poses)
    suite = instances(bag_entry(bag, queries=4, query_seed=1))
    expected = instances({"name": "mybot", "log": str(log), "queries": 4, "query_seed": 1})
    assert [i.id for i in suite] == [i.id for i in expected]
    for mine, theirs in zip(suite, expected, strict=True):
        data, reference = load_map(mine.entry), load_map(theirs.entry)
        np.testing.assert_allclose(data.map_points, reference.map_points, atol=1e-9)
        np.testing.assert_allclose(data.scan_points, reference.scan_points, atol=1e-9)
        np.testing.assert_allclose(data.truth[:2], reference.truth[:2], atol=1e-9)
        assert abs(wrap_angle(data.truth[2] - reference.truth[2])) < 1e-9  # pi and -pi are one heading
        assert wall_distance(data.map_points + np.round(poses[mine.entry["scan"], :2])).max() < 0.05


@pytest.mark.parametrize("pose_type", ["PoseWithCovarianceStamped", "Odometry"])
def test_every_pose_message_type_gives_the_same_poses(ring, pose_type):
    folder, poses, _ = ring
    bag = write_bag(folder / f"{pose_type}.bag", "ros1", poses, pose_type)
    scans = bag_source(bag_entry(bag)).graph().scans
    assert_same_poses(scans.pose, poses)


def test_a_bag_file_of_ros2_is_read_through_its_folder(ring):
    folder, poses, _ = ring
    bag = write_bag(folder / "file-ros2", "ros2-sqlite", poses[:40])
    db3 = next(bag.glob("*.db3"))
    data = load_map(bag_entry(db3, scan=20, frame="log"))
    assert_same_poses(data.truth[None], poses[20:21])


def test_tf_frames_are_a_pose_source(ring):
    folder, poses, _ = ring

    def tf(writer, store, serialize):
        t = store.types
        connection = writer.add_connection("/tf", bags.TF_TYPE, typestore=store)
        static = writer.add_connection("/tf_static", bags.TF_TYPE, typestore=store)

        def transform(index, parent, child, pose):
            stamp = t["builtin_interfaces/msg/Time"](sec=1 + index // 10, nanosec=(index % 10) * 100_000_000)
            qx, qy, qz, qw = quaternion(pose[2])
            return t["geometry_msgs/msg/TransformStamped"](
                header=t["std_msgs/msg/Header"](stamp=stamp, frame_id=parent),
                child_frame_id=child,
                transform=t["geometry_msgs/msg/Transform"](
                    translation=t["geometry_msgs/msg/Vector3"](x=float(pose[0]), y=float(pose[1]), z=0.0),
                    rotation=t["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw),
                ),
            )

        # map -> odom is a fixed 1 m shift, odom -> base the robot minus it, base -> laser 0.2 m forward (static).
        mount = np.array([0.2, 0.0, 0.0])
        for index, pose in enumerate(poses):
            base = pose.copy()
            base[:2] -= [1.0, 0.0] + np.array([np.cos(pose[2]), np.sin(pose[2])]) * 0.2
            message = t[bags.TF_TYPE](
                transforms=[transform(index, "map", "odom", [1.0, 0, 0]), transform(index, "odom", "base", base)]
            )
            writer.write(connection, (1 + index // 10) * 10**9 + (index % 10) * 10**8, serialize(message, bags.TF_TYPE))
        message = t[bags.TF_TYPE](transforms=[transform(0, "base", "laser", mount)])
        writer.write(static, 10**9, serialize(message, bags.TF_TYPE))

    bag = write_bag(folder / "tf", "ros2-mcap", poses, extra=tf)
    entry = bag_entry(bag, pose_frames=["map", "laser"])
    entry.pop("pose_topic")
    assert_same_poses(bag_source(entry).graph().scans.pose, poses)
    with pytest.raises(InputError, match="maps.mybot.pose_frames: the tf tree of the bag has no chain from map to x"):
        load_map({**entry, "pose_frames": ["map", "x"], "scan": 3})


@pytest.mark.slow
def test_a_map_server_map_or_an_occupancy_grid_topic_is_the_map(ring, tmp_path):
    folder, poses, _ = ring
    resolution = 0.05
    cells = np.zeros((1240, 1240), dtype=np.int8)  # 62 x 62 m from (-1, -1): the ring's walls occupied
    for x0, y0, x1, y1 in WALLS:  # every cell a wall crosses (sampled at a quarter cell), rows for y
        along = np.linspace(0.0, 1.0, int(np.hypot(x1 - x0, y1 - y0) / (resolution / 4)) + 2)
        columns = np.floor((x0 + along * (x1 - x0) + 1.0) / resolution).astype(int)
        rows = np.floor((y0 + along * (y1 - y0) + 1.0) / resolution).astype(int)
        cells[rows, columns] = 100

    def grid(writer, store, serialize):
        t = store.types
        connection = writer.add_connection("/map", bags.OCCUPANCY_GRID, typestore=store)
        info = t["nav_msgs/msg/MapMetaData"](
            map_load_time=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
            resolution=resolution,
            width=1240,
            height=1240,
            origin=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=-1.0, y=-1.0, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
        )
        header = t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](sec=1, nanosec=0), frame_id="map")
        message = t[bags.OCCUPANCY_GRID](header=header, info=info, data=cells.reshape(-1))
        writer.write(connection, 10**9, serialize(message, bags.OCCUPANCY_GRID))

    bag = write_bag(tmp_path / "mapped", "ros2-sqlite", poses, extra=grid)
    data = load_map(bag_entry(bag, map="/map", scan=30, frame="log"))
    assert wall_distance(data.map_points).max() < resolution and "the given map" in data.description
    assert len(instances({**bag_entry(bag, map="/map"), "queries": 3})) == 3
    from PIL import Image

    Image.fromarray(np.where(cells[::-1] > 0, 0, 255).astype(np.uint8)).save(tmp_path / "ring.pgm")
    (tmp_path / "ring.yaml").write_text(f"image: ring.pgm\nresolution: {resolution}\norigin: [-1.0, -1.0, 0.0]\n")
    from_yaml = load_map(bag_entry(bag, map=str(tmp_path / "ring.yaml"), scan=30, frame="log"))
    # The same cells; the topic's resolution is a float32.
    np.testing.assert_allclose(np.sort(from_yaml.map_points, axis=0), np.sort(data.map_points, axis=0), atol=1e-6)


@pytest.fixture(scope="module")
def small_bag(ring):
    folder, poses, _ = ring
    return write_bag(folder / "small.bag", "ros1", poses[:30])


@pytest.mark.parametrize(
    "change, message",
    [
        ({"bag": "nope.bag"}, "nope.bag: maps.mybot.bag: file not found"),
        (
            {"scan_topic": "/laser"},
            r"maps.mybot.scan_topic: topic /laser is not in the bag \(its topics: /pose, /scan\)",
        ),
        ({"pose_topic": "/scan"}, "maps.mybot.pose_topic: topic /scan is sensor_msgs/msg/LaserScan, not geometry_msgs"),
        (
            {"scan_topic": "/pose"},
            "maps.mybot.scan_topic: topic /pose is geometry_msgs/msg/PoseStamped, not sensor_msgs",
        ),
        ({"map": "/scan"}, "maps.mybot.map: topic /scan is sensor_msgs/msg/LaserScan, not nav_msgs/msg/OccupancyGrid"),
        ({"scan_topic": None}, "maps.mybot.scan_topic: a bag entry needs 'scan_topic:'"),
        ({"pose_topic": None}, "maps.mybot: a bag entry needs one pose source"),
        ({"pose_frames": ["map"]}, "maps.mybot: a bag entry needs one pose source"),
        ({"scan": None}, "maps.mybot: a bag entry needs 'scan:'"),
        ({"map": "none.yaml"}, "none.yaml: maps.mybot.map: file not found"),
        ({"holdout": "all"}, "maps.mybot.holdout: 'holdout' must be one of index, pass"),
        ({"odom_topic": "/odom"}, r"maps.mybot.odom_topic: topic /odom is not in the bag \(its topics: /pose, /scan\)"),
        ({"odom_topic": "/scan"}, "maps.mybot.odom_topic: topic /scan is sensor_msgs/msg/LaserScan, not nav_msgs"),
        ({"odom_topic": "/pose"}, "maps.mybot.odom_topic: topic /pose is geometry_msgs/msg/PoseStamped, not nav_msgs"),
        ({"odom_topic": 3}, "maps.mybot.odom_topic: 'odom_topic' is a nav_msgs/Odometry topic of the bag"),
    ],
)
def test_bad_bag_entries_are_one_line_each(small_bag, change, message):
    entry = {**bag_entry(small_bag), "scan": 3, **change}
    entry = {k: v for k, v in entry.items() if v is not None}
    with pytest.raises(InputError, match=message):
        load_map(entry)


def test_a_file_that_is_no_bag_is_one_line_exit_2(tmp_path, small_bag):
    fake = tmp_path / "fake.bag"
    fake.write_text("not a bag\n")
    with pytest.raises(InputError, match=r"fake.bag: maps.mybot.bag: not a readable ROS bag"):
        load_map({**bag_entry(fake), "scan": 1})
    result = CliRunner().invoke(
        app, ["maps", "show", f"{{name: mybot, bag: {fake}, scan_topic: /s, pose_topic: /p, scan: 1}}"]
    )
    assert result.exit_code == 2 and result.stderr.count("\n") == 1 and "not a readable ROS bag" in result.stderr


def test_a_bag_in_a_grid_is_a_path_and_its_stream_follows_its_content_not_its_place(small_bag, tmp_path):
    import shutil

    from slambench.engine.grid_file import load_grid
    from slambench.engine.identity import expand

    def specs(bag: Path, map_value: str | None):
        entry = {**bag_entry(bag), "scan": 3, "truth": "log"} | ({"map": map_value} if map_value else {})
        grid = tmp_path / "grid.yaml"
        keys = {"name": "g", "seeds": 1, "maps": [entry], "problems": ["local"], "algorithms": ["random"]}
        grid.write_text(yaml.safe_dump(keys | {"generations": 2, "population": 4, "optimum": False}))
        return expand(load_grid(grid))

    elsewhere = tmp_path / "copy" / small_bag.name
    elsewhere.parent.mkdir()
    (shutil.copytree if small_bag.is_dir() else shutil.copy)(small_bag, elsewhere)
    here, there = specs(small_bag, None)[0], specs(elsewhere, None)[0]
    assert here.map_entry["bag"] == str(small_bag.resolve())
    assert here.stream_key == there.stream_key  # the same bytes give the same random stream


def scan_stamps(count: int) -> np.ndarray:
    """The header stamps write_bag gives its scans: 10 a second from 1 s."""
    index = np.arange(count)
    return (1 + index // 10) + 1e-9 * ((index % 10) * 100_000_000)


def odometry_messages(track: np.ndarray, stamps: np.ndarray):
    """write_bag's `extra`: /odom (nav_msgs/Odometry) with `track` at `stamps`, a robot's raw odometry."""

    def extra(writer, store, serialize):
        t = store.types
        connection = writer.add_connection("/odom", bags.ODOMETRY, typestore=store)
        zero = t["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
        twist = t["geometry_msgs/msg/TwistWithCovariance"](
            twist=t["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36)
        )
        for pose, stamp in zip(track, stamps, strict=True):
            nanoseconds = round(stamp * 1e9)
            time = t["builtin_interfaces/msg/Time"](sec=nanoseconds // 10**9, nanosec=nanoseconds % 10**9)
            planar = t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=float(pose[0]), y=float(pose[1]), z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](*quaternion(pose[2])),
            )
            message = t[bags.ODOMETRY](
                header=t["std_msgs/msg/Header"](seq=0, stamp=time, frame_id="odom"),
                child_frame_id="base",
                pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=planar, covariance=np.zeros(36)),
                twist=twist,
            )
            writer.write(connection, nanoseconds, serialize(message, bags.ODOMETRY))

    return extra


def test_an_odom_topic_is_the_bags_odometry_interpolated_at_the_scans_stamps(ring):
    folder, poses, _ = ring
    poses = poses[120:180]  # along the side where the lap heads pi, then round the corner to -pi/2
    # Odometry at its own rate and stamps (half a period after each scan), drifting away from the poses; its
    # headings drift across +-pi.
    count = np.arange(len(poses))
    track = poses + np.column_stack([0.01 * count, -0.02 * count, 0.003 * count])
    stamps = scan_stamps(len(poses)) + 0.05
    bag = write_bag(folder / "odom.bag", "ros1", poses, extra=odometry_messages(track, stamps))
    graph = bag_source(bag_entry(bag, odom_topic="/odom")).graph()
    np.testing.assert_allclose(graph.scans.stamp, scan_stamps(len(poses)), atol=1e-9)
    written = np.array(
        [bags.yaw_of(SimpleNamespace(**dict(zip("xyzw", quaternion(a), strict=True)))) for a in track[:, 2]]
    )
    expected = np.column_stack(
        [np.interp(graph.scans.stamp, stamps, v) for v in (track[:, 0], track[:, 1], np.unwrap(written))]
    )
    assert_same_poses(scan_odometry(graph), expected)
    assert (written > 3.1).any() and (written < -3.1).any()  # the track does cross +-pi
    assert_same_poses(expected[:1], track[:1])  # the first scan is stamped before the odometry: clamped
    assert_same_poses(graph.scans.pose, poses)  # the poses are still the pose topic's


@pytest.mark.parametrize("pose_type", ["PoseStamped", "Odometry"])
def test_without_odom_topic_a_bag_has_no_odometry_even_when_its_pose_topic_is_odometry(ring, pose_type):
    folder, poses, _ = ring
    bag = write_bag(folder / f"no-odom-{pose_type}.bag", "ros1", poses[:20], pose_type)
    graph = bag_source(bag_entry(bag)).graph()
    assert graph.odometry is None and scan_odometry(graph) is None
    np.testing.assert_allclose(graph.scans.stamp, scan_stamps(20), atol=1e-9)


def test_an_entry_without_odom_topic_keeps_the_options_and_cache_keys_it_had_before_the_option(small_bag):
    options = {"bag": str(small_bag), "scan_topic": "/scan", "pose_topic": "/pose", "scan": 3}
    resolved, source = bags.resolve_bag_options("mybot", options, Path("."))
    assert "odom_topic" not in resolved
    before = {"map": None, "name": "mybot", "pose_frames": None, "pose_topic": "/pose", "scan_topic": "/scan"}
    assert source.topics == json.dumps(before, sort_keys=True)  # the source's digest, as before the option
    explicit, same = bags.resolve_bag_options("mybot", {**options, "odom_topic": None}, Path("."))
    assert explicit == resolved and same == source
    with_odom, other = bags.resolve_bag_options("mybot", {**options, "odom_topic": "/odom"}, Path("."))
    assert with_odom["odom_topic"] == "/odom" and other.digest != source.digest  # the graph differs
    assert map_cache_path(explicit, same) == map_cache_path(resolved, source)


def test_a_bag_with_an_odom_topic_gives_sequence_windows_with_its_odometry(ring):
    """The ring's two laps as a bag with a drifting odometry: its windows are the log's rule's, and each window's
    odometry is the odom topic at the scans' stamps."""
    from slambench.maps import load_sequence

    folder, poses, _ = ring
    count = np.arange(len(poses))
    track = poses + np.column_stack([0.01 * count, -0.02 * count, 0.001 * count])
    stamps = scan_stamps(len(poses)) + 0.05
    bag = write_bag(folder / "odom-sequences.bag", "ros1", poses, extra=odometry_messages(track, stamps))
    windows = instances(bag_entry(bag, odom_topic="/odom", sequences=2, length_m=15.0, truth="log"))
    assert [window.id for window in windows] == sorted((window.id for window in windows), key=lambda i: int(i[4:]))
    assert all(window.id.startswith("seq-") and window.entry["length_m"] == 15.0 for window in windows)
    graph = bag_source(bag_entry(bag, odom_topic="/odom")).graph()
    expected = scan_odometry(graph)
    for window in windows:
        data = load_sequence(window.entry)
        assert data.travelled()[-1] >= 15.0
        np.testing.assert_allclose(data.odometry, expected[data.scan_indices], atol=1e-9)
        assert not np.allclose(data.odometry, data.truth, atol=0.05)  # the odometry, not the truth, drifting


def test_a_bag_without_odometry_gives_no_sequences(ring):
    folder, poses, _ = ring
    bag = write_bag(folder / "no-odometry-sequences.bag", "ros1", poses)
    with pytest.raises(InputError, match="the log has no odometry"):
        instances(bag_entry(bag, sequences=1, truth="log"))
