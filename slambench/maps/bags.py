"""A robot's own ROS bags as logs: `{name: mybot, bag: run.bag, scan_topic: /scan, pose_topic: /amcl_pose}`.

Read with rosbags (pure Python): a ROS 1 `.bag` file, or a ROS 2 bag (its folder, or the `.db3` / `.mcap` file
in it, whose folder holds metadata.yaml).
- `scan_topic`: a sensor_msgs/LaserScan topic. Each message is one scan: beam i at angle_min + i angle_increment
  in the laser frame; readings that are not finite, below range_min or at or beyond range_max are no-returns.
- the pose of each scan, one of
  - `pose_topic`: a geometry_msgs/PoseStamped, geometry_msgs/PoseWithCovarianceStamped or nav_msgs/Odometry
    topic (its planar part: x, y and the yaw of the quaternion);
  - `pose_frames: [FIXED, LASER]`: the tf tree (/tf and /tf_static), the transform from frame FIXED to LASER.
  At the scan's header stamp, interpolated linearly between the two pose stamps around it (yaw unwrapped);
  scans stamped before the first pose or after the last are left out. The pose is the laser's: name the laser
  frame in `pose_frames`, or give a pose topic of the laser (a pose of the base with the laser off its centre
  moves every map point alike, as it moves the query).
- `odom_topic` (optional): a nav_msgs/Odometry topic, the robot's raw odometry (its header stamps and planar
  poses, the graph's `odometry`: maps.odometry gives it at each scan's stamp). A pose topic of that type is the
  truth, never the odometry: without `odom_topic` the bag has none. An entry without it keeps the resolved
  options and cache keys it had before the option existed.
- `map:` the robot's map: a map_server YAML file (maps.ros; a value ending in .yaml / .yml), or a
  nav_msgs/OccupancyGrid topic of the bag (its last message; cells above 65 occupied, map_server's threshold).
  Without it the map is built from the other scans, as for a CARMEN log (maps.logs). Either way each
  instance's map is the region around its query scan, cut from that map.
The bag's scans are then a log's: `scan: INDEX` (in the order of the kept scans) or `queries: N` (the rule of
maps.suites), with the options of `real` (region, exclude, query_range, frame, holdout).
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.geometry import compose, wrap_angle
from slambench.maps.carmen import PoseGraph, Scans
from slambench.maps.logs import DATASET_OPTIONS, check_regional_options, regional_map_data
from slambench.maps.odometry import Odometry
from slambench.maps.options import check_counts, with_defaults
from slambench.store.cache import MemoryCache, content_hash

LASER_SCAN = "sensor_msgs/msg/LaserScan"
POSE_TYPES = (
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "nav_msgs/msg/Odometry",
)
ODOMETRY = "nav_msgs/msg/Odometry"
OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
TF_TOPICS = ("/tf", "/tf_static")
TF_TYPE = "tf2_msgs/msg/TFMessage"
OCCUPIED = 65  # an OccupancyGrid cell above this (percent) is occupied (map_server's occupied_thresh 0.65)
MAP_SUFFIXES = (".yaml", ".yml")


BAG_OPTIONS: dict[str, Any] = {
    "bag": None,
    "scan_topic": None,
    "pose_topic": None,
    "pose_frames": None,
    "odom_topic": None,
    "map": None,
    **DATASET_OPTIONS,
}
# Per process: each bag file's digest while it is unchanged, and the graphs read from the bags.
_FILE_DIGESTS: MemoryCache[str] = MemoryCache(32, "bag file digests")
_GRAPHS: MemoryCache[PoseGraph] = MemoryCache(4, "bag graphs")


@dataclass(frozen=True)
class BagSource:
    """A bag and what to read from it: the log-like source of maps.logs' regional maps (label, digest, graph)."""

    label: str
    path: str
    topics: str  # JSON of scan_topic, pose_topic, pose_frames, map (odom_topic when given): with the bag's content,
    # the cache key
    bag_digest: str

    @property
    def digest(self) -> str:
        return content_hash(self.bag_digest, self.topics)

    def graph(self) -> PoseGraph:
        return _GRAPHS.get_or_build(
            (self.path, self.topics, self.bag_digest), lambda: _read_graph(self.path, self.topics)
        )


def bag_map(name: str, options: dict[str, Any], base_dir: Path) -> Any:
    """The map entry {name, bag: PATH, scan_topic, pose_topic | pose_frames, [map], scan: INDEX, ...}."""
    resolved, source = resolve_bag_options(name, options, base_dir)
    if resolved["scan"] is None:
        raise InputError(
            "a bag entry needs 'scan:' (the query scan's index) or 'queries:' (a suite)", key=f"maps.{name}"
        )
    return regional_map_data(name, resolved, source)


def resolve_bag_options(name: str, options: dict[str, Any], base_dir: Path) -> tuple[dict[str, Any], BagSource]:
    """The options of a bag entry, checked, and its source."""
    resolved = with_defaults(name, options, BAG_OPTIONS)
    key = f"maps.{name}"
    bag = _path(resolved["bag"], base_dir, f"{key}.bag")
    resolved["bag"] = str(bag)
    if not isinstance(resolved["scan_topic"], str):
        raise InputError("a bag entry needs 'scan_topic:' (its sensor_msgs/LaserScan topic)", key=f"{key}.scan_topic")
    if (resolved["pose_topic"] is None) == (resolved["pose_frames"] is None):
        raise InputError(
            "a bag entry needs one pose source: 'pose_topic:' (PoseStamped, PoseWithCovarianceStamped, Odometry) "
            "or 'pose_frames: [FIXED, LASER]' (tf)",
            key=key,
        )
    # Absent rather than None when not given: the resolved options and the topics are cache keys (maps.logs'
    # map_cache_path, the source's digest), unchanged for every entry that existed before the option.
    odom_topic = resolved.pop("odom_topic")
    if odom_topic is not None:
        if not isinstance(odom_topic, str) or not odom_topic:
            raise InputError("'odom_topic' is a nav_msgs/Odometry topic of the bag", key=f"{key}.odom_topic")
        resolved["odom_topic"] = odom_topic
    frames = resolved["pose_frames"]
    if frames is not None and not (
        isinstance(frames, list) and len(frames) == 2 and all(isinstance(f, str) and f for f in frames)
    ):
        raise InputError("'pose_frames' is two frame names [FIXED, LASER]", key=f"{key}.pose_frames")
    given_map = resolved["map"]
    if isinstance(given_map, str) and given_map.lower().endswith(MAP_SUFFIXES):
        given_map = resolved["map"] = str(_path(given_map, base_dir, f"{key}.map"))
        if not Path(given_map).is_file():
            raise InputError("file not found", source=given_map, key=f"{key}.map")
    elif given_map is not None and not isinstance(given_map, str):
        raise InputError("'map' is a map_server YAML file or an OccupancyGrid topic of the bag", key=f"{key}.map")
    if resolved["scan"] is not None:
        check_counts(name, resolved, ["scan"])
    check_regional_options(name, {**resolved, "scan": resolved["scan"] or 0})
    read = {k: resolved[k] for k in ("scan_topic", "pose_topic", "pose_frames", "map")} | {"name": name}
    if odom_topic is not None:
        read["odom_topic"] = odom_topic
    topics = json.dumps(read, sort_keys=True)
    return resolved, BagSource(str(bag), str(bag), topics, _bag_digest(bag, f"{key}.bag"))


def _path(value: Any, base_dir: Path, key: str) -> Path:
    if not isinstance(value, str | Path):
        raise InputError("must be a path", key=key)
    path = Path(value).expanduser()
    return path if path.is_absolute() else base_dir / path


def _bag_files(bag: Path) -> list[Path]:
    if bag.is_dir():
        return sorted(p for p in bag.iterdir() if p.is_file())
    return [bag]


def _bag_digest(bag: Path, key: str) -> str:
    if not bag.exists():
        raise InputError("file not found", source=bag, key=key)
    files = _bag_files(bag)
    return content_hash(*[_file_digest(p) for p in files])


def _file_digest(path: Path) -> str:
    status = path.stat()
    key = (str(path), status.st_mtime_ns, status.st_size)
    return _FILE_DIGESTS.get_or_build(key, lambda: content_hash(path.read_bytes()))


# ------------------------------------------------------------------------------------------------ reading


def _read_graph(path: str, topics_json: str) -> PoseGraph:
    """The bag's scans at their poses (and its map) as a carmen.PoseGraph."""
    topics = json.loads(topics_json)
    name = topics["name"]
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise InputError(
            "reading ROS bags needs rosbags: pip install 'slambench[bags]'", key=f"maps.{name}.bag"
        ) from None
    bag = Path(path)
    folder = bag.parent if bag.suffix.lower() in (".db3", ".mcap") else bag
    try:
        reader = AnyReader([folder], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as error:  # noqa: BLE001 - rosbags raises its own error types, or OS and parse errors
        reason = " ".join(str(error).split())[:120] or type(error).__name__
        raise InputError(f"not a readable ROS bag ({reason})", source=bag, key=f"maps.{name}.bag") from None
    try:
        by_topic = {c.topic: c for c in reader.connections}
        scan_connection = _connection(by_topic, topics["scan_topic"], (LASER_SCAN,), bag, f"maps.{name}.scan_topic")
        stamps, rows, headers = [], [], []
        for connection, _, raw in reader.messages(connections=[scan_connection]):
            msg = reader.deserialize(raw, connection.msgtype)
            stamps.append(_stamp(msg.header.stamp))
            ranges = np.asarray(msg.ranges, dtype=float)
            no_return = ~np.isfinite(ranges) | (ranges < msg.range_min) | (ranges >= msg.range_max)
            rows.append(np.where(no_return, np.nan, ranges))
            headers.append((float(msg.angle_min), float(msg.angle_increment)))
        if not rows:
            raise InputError(f"no messages on {topics['scan_topic']}", source=bag, key=f"maps.{name}.scan_topic")
        if topics["pose_topic"] is not None:
            key = f"maps.{name}.pose_topic"
            pose_connection = _connection(by_topic, topics["pose_topic"], POSE_TYPES, bag, key)
            pose_times, poses = _pose_messages(reader, pose_connection)
            poses_at = functools.partial(_interpolate, pose_times, poses)
        else:
            poses_at = _tf_poses(reader, by_topic, topics["pose_frames"], bag, f"maps.{name}.pose_frames")
        odometry = None
        if topics.get("odom_topic") is not None:
            odometry = _odometry(reader, by_topic, topics["odom_topic"], bag, f"maps.{name}.odom_topic")
        map_points = None
        if isinstance(topics["map"], str) and not topics["map"].lower().endswith(MAP_SUFFIXES):
            key = f"maps.{name}.map"
            map_points = _occupancy_points(reader, _connection(by_topic, topics["map"], (OCCUPANCY_GRID,), bag, key))
    finally:
        reader.close()
    if isinstance(topics["map"], str) and topics["map"].lower().endswith(MAP_SUFFIXES):
        from slambench.maps.ros import read_ros_map

        map_points = read_ros_map(Path(topics["map"]))
    scan_times = np.array(stamps)
    pose, kept = poses_at(scan_times)
    if not kept.any():
        raise InputError("no scan is stamped within the span of the poses", source=bag, key=f"maps.{name}")
    beams = max(len(r) for r in rows)
    ranges = np.full((len(rows), beams), np.nan)
    for index, row in enumerate(rows):
        ranges[index, : len(row)] = row
    header = np.array(headers)
    count = int(kept.sum())
    scans = Scans(
        ranges=ranges[kept],
        start_angle=header[kept, 0],
        resolution=header[kept, 1],
        max_range=np.full(count, np.inf),  # no-returns are NaN already
        offset=np.zeros((count, 3)),
        pose=pose[kept],
        vertex=np.full(count, -1),
        line=np.flatnonzero(kept) + 1,  # the message's number on the scan topic
        stamp=scan_times[kept],
    )
    empty = np.empty((0,))
    return PoseGraph(
        empty.astype(np.int64),
        np.empty((0, 3)),
        np.empty((0, 2), np.int64),
        np.empty((0, 3)),
        scans,
        map_points,
        odometry,
    )


def _connection(by_topic: dict[str, Any], topic: str, types: tuple[str, ...], bag: Path, key: str) -> Any:
    if topic not in by_topic:
        known = ", ".join(sorted(by_topic)) or "none"
        raise InputError(f"topic {topic} is not in the bag (its topics: {known})", source=bag, key=key)
    connection = by_topic[topic]
    if connection.msgtype not in types:
        raise InputError(f"topic {topic} is {connection.msgtype}, not {' or '.join(types)}", source=bag, key=key)
    return connection


def _stamp(stamp: Any) -> float:
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def yaw_of(q: Any) -> float:
    """The yaw of a quaternion (x, y, z, w attributes), the planar part of a 3D orientation."""
    return float(np.arctan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))


def _pose_messages(reader: Any, connection: Any) -> tuple[np.ndarray, np.ndarray]:
    times, poses = [], []
    for _, _, raw in reader.messages(connections=[connection]):
        msg = reader.deserialize(raw, connection.msgtype)
        pose = msg.pose if connection.msgtype.endswith("PoseStamped") else msg.pose.pose
        times.append(_stamp(msg.header.stamp))
        poses.append([pose.position.x, pose.position.y, yaw_of(pose.orientation)])
    return _sorted_track(np.array(times), np.array(poses).reshape(-1, 3))


def _sorted_track(times: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    order = np.argsort(times, kind="stable")
    times, poses = times[order], poses[order]
    if len(poses):
        poses[:, 2] = np.unwrap(poses[:, 2])
    return times, poses


def _interpolate(times: np.ndarray, poses: np.ndarray, at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses (n, 3) at the times `at`, linear between the two around each; kept: within [first, last] stamp."""
    if len(times) == 0:
        return np.zeros((len(at), 3)), np.zeros(len(at), dtype=bool)
    kept = (at >= times[0]) & (at <= times[-1])
    pose = np.column_stack([np.interp(at, times, poses[:, axis]) for axis in range(3)])
    pose[:, 2] = wrap_angle(pose[:, 2])
    return pose, kept


def _odometry(reader: Any, by_topic: dict[str, Any], topic: str, bag: Path, key: str) -> Odometry:
    """The raw odometry track of a nav_msgs/Odometry topic: its header stamps and planar poses."""
    times, poses = _pose_messages(reader, _connection(by_topic, topic, (ODOMETRY,), bag, key))
    if len(times) == 0:
        raise InputError(f"no messages on {topic}", source=bag, key=key)
    return Odometry.track(times, poses)


def _tf_poses(reader: Any, by_topic: dict[str, Any], frames: list[str], bag: Path, key: str):
    """A function of the scan times: the pose of frame LASER in frame FIXED from the tf tree, and which are known."""
    fixed, laser = frames
    edges: dict[str, tuple[str, list[float], list[list[float]], bool]] = {}  # child -> parent, times, poses, static
    for topic in TF_TOPICS:
        if topic not in by_topic:
            continue
        connection = _connection(by_topic, topic, (TF_TYPE,), bag, key)
        for _, _, raw in reader.messages(connections=[connection]):
            for transform in reader.deserialize(raw, connection.msgtype).transforms:
                child = transform.child_frame_id.lstrip("/")
                parent = transform.header.frame_id.lstrip("/")
                entry = edges.setdefault(child, (parent, [], [], topic == "/tf_static"))
                t, r = transform.transform.translation, transform.transform.rotation
                entry[1].append(_stamp(transform.header.stamp))
                entry[2].append([t.x, t.y, yaw_of(r)])
    chain, frame = [], laser.lstrip("/")
    while frame != fixed.lstrip("/"):
        if frame not in edges or len(chain) > len(edges):
            raise InputError(f"the tf tree of the bag has no chain from {fixed} to {laser}", source=bag, key=key)
        chain.append(edges[frame])
        frame = edges[frame][0]

    def poses_at(at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pose, kept = np.zeros((len(at), 3)), np.ones(len(at), dtype=bool)
        for _, times, values, static in chain:  # from the laser up: parent_T_child applied on the left
            if static:
                step, known = np.tile(values[-1], (len(at), 1)), np.ones(len(at), dtype=bool)
            else:
                step, known = _interpolate(*_sorted_track(np.array(times), np.array(values)), at)
            pose = compose(step, pose)
            kept &= known
        return pose, kept

    return poses_at


def _occupancy_points(reader: Any, connection: Any) -> np.ndarray:
    """The world points of the occupied cells of the topic's last OccupancyGrid."""
    last = None
    for _, _, raw in reader.messages(connections=[connection]):
        last = raw
    if last is None:
        raise InputError(f"no messages on {connection.topic}", key="map")
    grid = reader.deserialize(last, connection.msgtype)
    info = grid.info
    cells = np.asarray(grid.data, dtype=np.int16).reshape(info.height, info.width)
    rows, columns = np.nonzero(cells > OCCUPIED)
    if len(rows) == 0:
        raise InputError(f"the OccupancyGrid on {connection.topic} has no occupied cell", key="map")
    local = np.column_stack([(columns + 0.5) * info.resolution, (rows + 0.5) * info.resolution])
    origin = info.origin
    centre = np.array([origin.position.x, origin.position.y, yaw_of(origin.orientation)])
    c, s = np.cos(centre[2]), np.sin(centre[2])
    return np.column_stack(
        [centre[0] + c * local[:, 0] - s * local[:, 1], centre[1] + s * local[:, 0] + c * local[:, 1]]
    )
