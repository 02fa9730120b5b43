"""The CARMEN and g2o reader: laser scans and SLAM-corrected poses from a log's text, with line-numbered errors.

A g2o file (such as rtb-data's killian.g2o) holds
- `VERTEX_SE2 id x y theta`: the SLAM-corrected robot poses;
- `EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33`: the constraints between them;
- `ROBOTLASER1 laser_type start_angle fov resolution max_range accuracy remission_mode n r_1..r_n
  m e_1..e_m laser_x laser_y laser_theta robot_x robot_y robot_theta tv rv forward_safety
  side_safety turn_axis timestamp host logger_timestamp`: one scan, written right after the vertex
  it was taken at. Readings at or beyond max_range are no-returns.
Without ODOM lines, a g2o file's odometry is its chain of consecutive edges (maps.odometry).
The laser pose in a CARMEN line may differ from the robot pose (a sensor mounted off centre); the
offset between them is applied on top of the vertex pose. A file without vertices (a plain CARMEN
log) uses the robot poses of its laser lines.

Plain CARMEN logs (Intel, ACES, FR079, MIT CSAIL, ...) hold `FLASER n r_1..r_n x y theta odom_x
odom_y odom_theta timestamp host logger_timestamp` lines: a 180 degree front laser whose first beam
points at -90 degrees (n readings pi / n apart for even n, pi / (n - 1) for odd n, so that 181 or 361
readings span 180 degrees inclusive), with no maximum range (the query range clips them), taken at
the pose x y theta. A separate g2o file's VERTEX_SE2 lines, in file order, may replace a log's own poses
(`with_poses`). Files are read gzip-compressed or not, or as the one .g2o file of a zip archive.

Each scan keeps its line's `timestamp` (for FLASER the field after odom_theta). `ODOM x y theta tv rv accel
timestamp host logger_timestamp` lines are the raw odometry (the graph's `odometry`, rebuilt from them by
maps.odometry: the corrected logs re-anchor them at every scan); the FLASER odom fields are not, the corrected
logs overwrite them with the corrected pose.
"""

from __future__ import annotations

import gzip
import io
import zipfile
import zlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from slambench.errors import InputError
from slambench.geometry import compose, transform_points, wrap_angle
from slambench.maps.odometry import Odometry, carmen_odometry, edge_chain

# ROBOTLASER1 fields after the readings and the remissions: laser pose (3), robot pose (3),
# tv, rv, forward_safety, side_safety, turn_axis, timestamp; then host and logger_timestamp.
_LASER_TAIL = 12
# ODOM x y theta tv rv accel timestamp host logger_timestamp
_ODOM_FIELDS = 10
GZIP_MAGIC = b"\x1f\x8b"


@dataclass(frozen=True)
class Scans:
    """Laser scans, one row each; `ranges` is padded with NaN when scans have different beam counts."""

    ranges: np.ndarray  # (n, beams)
    start_angle: np.ndarray  # (n,) first beam, laser frame
    resolution: np.ndarray  # (n,) angle between beams
    max_range: np.ndarray  # (n,) readings at or beyond it are no-returns
    offset: np.ndarray  # (n, 3) the laser's pose in the robot frame
    pose: np.ndarray  # (n, 3) the robot pose of each scan (its vertex, or the line's own robot pose)
    vertex: np.ndarray  # (n,) index of the scan's vertex, -1 in a file without vertices
    line: np.ndarray  # (n,) line numbers, for messages
    # (n,) seconds: the laser line's timestamp (a bag's header stamp), where the scan lies on the odometry's track
    stamp: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ranges)

    def robot_points(self, index: int, max_range: float = np.inf) -> np.ndarray:
        """Points (k, 2) of one scan in its robot frame, no-returns dropped, readings beyond `max_range` too."""
        ranges = self.ranges[index]
        angles = self.start_angle[index] + self.resolution[index] * np.arange(len(ranges))
        keep = np.isfinite(ranges) & (ranges < self.max_range[index]) & (ranges <= max_range) & (ranges > 0.0)
        laser_points = np.column_stack([ranges[keep] * np.cos(angles[keep]), ranges[keep] * np.sin(angles[keep])])
        return transform_points(self.offset[index], laser_points)[0]

    def world_points(self, indices: np.ndarray, max_range: float = np.inf) -> np.ndarray:
        """All points of the scans `indices` in the world frame, merged (m, 2), vectorised over scans and beams."""
        return self.world_points_by_scan(indices, max_range)[0]

    def sensor_poses(self, indices: np.ndarray) -> np.ndarray:
        """(s, 3) the laser's pose in the world for the scans `indices`."""
        indices = np.asarray(indices, dtype=np.int64)
        return compose(self.pose[indices], self.offset[indices])

    def world_points_by_scan(self, indices: np.ndarray, max_range: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """The points of the scans `indices` in the world frame, scan after scan (m, 2), and each scan's count."""
        indices = np.asarray(indices, dtype=np.int64)
        ranges = self.ranges[indices]
        beams = np.arange(ranges.shape[1])
        angles = self.start_angle[indices, None] + self.resolution[indices, None] * beams
        keep = np.isfinite(ranges) & (ranges < self.max_range[indices, None]) & (ranges <= max_range) & (ranges > 0)
        sensor = self.sensor_poses(indices)
        heading = sensor[:, 2:3] + angles
        x = sensor[:, 0:1] + ranges * np.cos(heading)
        y = sensor[:, 1:2] + ranges * np.sin(heading)
        return np.column_stack([x[keep], y[keep]]), keep.sum(axis=1)


@dataclass(frozen=True)
class PoseGraph:
    ids: np.ndarray  # (v,) vertex ids in file order
    poses: np.ndarray  # (v, 3)
    edges: np.ndarray  # (e, 2) vertex ids
    measurements: np.ndarray  # (e, 3) relative pose of j in the frame of i
    scans: Scans
    # A map given with the scans (a robot's map_server map or OccupancyGrid, maps.bags), world frame (m, 2): the
    # regional maps are then cut from it instead of being built from the other passes.
    map_points: np.ndarray | None = None
    # The raw odometry (maps.odometry: a CARMEN log's ODOM lines, a g2o file's chain of consecutive edges, a bag's
    # odom_topic); None without one. maps.odometry.scan_odometry gives it at each scan.
    odometry: Odometry | None = None


LASER_TAGS = ("ROBOTLASER1", "FLASER")


def read_g2o(source: str | Path, text: str | None = None) -> PoseGraph:
    """Parse a g2o file or CARMEN log with laser lines; `text` gives the content when it is not a plain file."""
    if text is None:
        text = decode(_read_file(Path(source)), source)
    vertex_rows: list[list[str]] = []
    vertex_lines: list[int] = []
    edge_rows: list[list[str]] = []
    edge_lines: list[int] = []
    laser_rows: list[list[str]] = []
    laser_lines: list[int] = []
    laser_vertex: list[int] = []
    odom_rows: list[list[str]] = []
    odom_lines: list[int] = []
    odom_before: list[int] = []  # per laser line: the ODOM lines above it
    odom_follows: list[int] = []  # per ODOM line: the laser line right above it (no ODOM between), else -1
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if not tokens or tokens[0].startswith("#"):
            continue
        tag = tokens[0]
        if tag == "VERTEX_SE2":
            _expect_fields(tokens, 5, source, number)
            vertex_rows.append(tokens[1:5])
            vertex_lines.append(number)
        elif tag == "EDGE_SE2":
            _expect_fields(tokens, 12, source, number)
            edge_rows.append(tokens[1:6])
            edge_lines.append(number)
        elif tag in LASER_TAGS:
            if vertex_rows and laser_vertex and laser_vertex[-1] == len(vertex_rows) - 1:
                raise InputError(f"a second {tag} line for the same vertex", source=source, line=number)
            laser_rows.append(tokens)
            laser_lines.append(number)
            laser_vertex.append(len(vertex_rows) - 1)
            odom_before.append(len(odom_rows))
        elif tag == "ODOM":
            _expect_fields(tokens, _ODOM_FIELDS, source, number)
            odom_rows.append(tokens[1:8])  # x y theta tv rv accel timestamp: all checked, three poses used
            odom_lines.append(number)
            follows = len(laser_rows) - 1
            odom_follows.append(follows if follows >= 0 and odom_before[follows] == len(odom_rows) - 1 else -1)
        # Other record types (VERTEX_XY, FIX, PARAMS_..., NEFF, ...) carry nothing we use.
    if laser_rows and vertex_rows and laser_vertex[0] < 0:
        raise InputError("a laser line before any VERTEX_SE2", source=source, line=laser_lines[0])
    if not laser_rows:
        raise InputError("no laser scans (ROBOTLASER1 or FLASER lines) in the file", source=source)
    vertices = _numbers(vertex_rows, vertex_lines, source, 4)
    edges = _numbers(edge_rows, edge_lines, source, 5)
    ids = vertices[:, 0].astype(np.int64)
    if np.any(vertices[:, 0] != ids):
        bad = int(np.argmax(vertices[:, 0] != ids))
        raise InputError("a vertex id must be an integer", source=source, line=vertex_lines[bad])
    unknown = ~np.isin(edges[:, :2], ids).all(axis=1)
    if unknown.any():
        raise InputError(
            "EDGE_SE2 refers to a vertex id not in the file", source=source, line=edge_lines[int(np.argmax(unknown))]
        )
    scans, written = _scans(laser_rows, laser_lines, np.array(laser_vertex), vertices[:, 1:], source)
    graph = PoseGraph(
        ids=ids,
        poses=vertices[:, 1:].copy(),
        edges=edges[:, :2].astype(np.int64),
        measurements=edges[:, 2:].copy(),
        scans=scans,
    )
    odom = _numbers(odom_rows, odom_lines, source, 7)
    if len(odom):
        follows = np.array(odom_follows)
        repeats = (follows >= 0) & np.all(odom[:, :3] == written[np.maximum(follows, 0)], axis=1)
        track = np.column_stack([odom[:, 6], odom[:, :3]])
        return replace(graph, odometry=carmen_odometry(track, repeats, np.array(odom_before), scans.stamp))
    chain = edge_chain(graph) if len(ids) else None
    if chain is None:
        return graph
    return replace(graph, odometry=Odometry.track(scans.stamp, chain[scans.vertex], chain[scans.vertex]))


def read_g2o_vertices(source: str | Path, text: str) -> np.ndarray:
    """The VERTEX_SE2 poses (v, 3) of a g2o file, in file order."""
    rows, lines = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = line.split()
        if tokens and tokens[0] == "VERTEX_SE2":
            _expect_fields(tokens, 5, source, number)
            rows.append(tokens[2:5])
            lines.append(number)
    if not rows:
        raise InputError("no VERTEX_SE2 poses in the file", source=source, key="poses")
    return _numbers(rows, lines, source, 3)


def with_poses(graph: PoseGraph, poses: np.ndarray) -> PoseGraph:
    """The graph with its scans' poses replaced by `poses` (one per laser line, in order)."""
    scans = graph.scans
    if len(poses) != len(scans):
        raise InputError(
            f"the poses file has {len(poses)} VERTEX_SE2 poses but the log has {len(scans)} laser lines",
            key="poses",
        )
    return replace(graph, scans=replace(scans, pose=poses.copy()))


def decode(raw: bytes, source: str | Path) -> str:
    """The text of a g2o file or log, gzip-compressed or not, or of the one .g2o file inside a zip archive (such as
    rtb-data's). Compression is told by the content (its magic bytes), never by the file's name."""
    try:
        if raw[:2] == GZIP_MAGIC:
            raw = gzip.decompress(raw)
        if raw[:4] == b"PK\x03\x04":
            with zipfile.ZipFile(io.BytesIO(raw)) as archive:
                # rtb-data's archive also holds a __MACOSX/ folder of resource forks; only the .g2o file is data.
                names = [n for n in archive.namelist() if n.endswith(".g2o") and not n.startswith("__MACOSX")]
                if len(names) != 1:
                    raise InputError(f"expected one .g2o file in the archive, found {len(names)}", source=source)
                raw = archive.read(names[0])
        return raw.decode("utf-8")
    except (zipfile.BadZipFile, gzip.BadGzipFile, EOFError, zlib.error, UnicodeDecodeError) as error:
        raise InputError(f"cannot read the file ({error.__class__.__name__})", source=source) from None


def _read_file(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise InputError("file not found", source=path) from None
    except OSError as error:
        raise InputError(f"cannot read the file ({error.__class__.__name__})", source=path) from None


def _expect_fields(tokens: list[str], count: int, source: str | Path, number: int) -> None:
    if len(tokens) != count:
        raise InputError(f"{tokens[0]} needs {count - 1} values, found {len(tokens) - 1}", source=source, line=number)


def _numbers(rows: list[list[str]], lines: list[int], source: str | Path, width: int) -> np.ndarray:
    """Rows of numeric tokens as a float array, converted in one call; errors name the line at fault."""
    if not rows:
        return np.empty((0, width))
    try:
        values = np.array(rows, dtype=float)
    except ValueError:
        for row, number in zip(rows, lines, strict=True):
            _line_numbers(row, source, number)
        raise  # unreachable: one of the rows failed above
    bad = ~np.all(np.isfinite(values), axis=1)
    if bad.any():
        raise InputError("non-finite value (NaN or inf)", source=source, line=lines[int(np.argmax(bad))])
    return values


def _line_numbers(tokens: list[str], source: str | Path, number: int) -> np.ndarray:
    try:
        values = np.array(tokens, dtype=float)
    except ValueError:
        bad = next(t for t in tokens if not _is_float(t))
        raise InputError(f"not a number: {bad!r}", source=source, line=number) from None
    if not np.all(np.isfinite(values)):
        raise InputError("non-finite value (NaN or inf)", source=source, line=number)
    return values


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _scans(
    rows: list[list[str]], lines: list[int], vertex: np.ndarray, vertex_poses: np.ndarray, source: str | Path
) -> tuple[Scans, np.ndarray]:
    """The scans of the laser lines, and the robot pose (n, 3) each line writes (an ODOM line repeating it is
    a corrected log's re-anchoring, maps.odometry)."""
    fields = []
    for tokens, number in zip(rows, lines, strict=True):
        if tokens[0] == "FLASER":
            fields.append(_flaser_values(tokens, source, number))
            continue
        if len(tokens) < 10:
            raise InputError("ROBOTLASER1 line is too short", source=source, line=number)
        values = _line_numbers(tokens[1:-2], source, number)  # less the tag, the host name and logger time
        count = int(values[7])
        if values[7] != count or count < 0:
            raise InputError(f"the reading count must be a whole number, not {values[7]!r}", source=source, line=number)
        if count == 0:
            raise InputError("empty scan: the reading count is 0", source=source, line=number)
        remissions = values[8 + count] if len(values) > 8 + count else -1.0
        if remissions != int(remissions) or remissions < 0 or len(values) != 9 + count + int(remissions) + _LASER_TAIL:
            raise InputError(
                f"the reading count says {count} readings, which does not match the {len(tokens)} fields of the line",
                source=source,
                line=number,
            )
        fields.append(values)
    counts = np.array([int(v[7]) for v in fields])
    ranges = np.full((len(fields), counts.max()), np.nan)
    for row, values in enumerate(fields):
        ranges[row, : counts[row]] = values[8 : 8 + counts[row]]
    header = np.array([v[1:5] for v in fields])  # start_angle, fov, resolution, max_range
    tails = np.array([v[-_LASER_TAIL:] for v in fields])
    laser_pose, robot_pose = tails[:, 0:3], tails[:, 3:6]
    offset = _relative(robot_pose, laser_pose)
    pose = vertex_poses[vertex] if len(vertex_poses) else robot_pose
    scans = Scans(
        ranges=ranges,
        start_angle=header[:, 0],
        resolution=header[:, 2],
        max_range=header[:, 3],
        offset=offset,
        pose=pose.copy(),
        vertex=vertex if len(vertex_poses) else np.full(len(fields), -1),
        line=np.array(lines),
        stamp=tails[:, 11].copy(),
    )
    return scans, robot_pose


def _flaser_values(tokens: list[str], source: str | Path, number: int) -> np.ndarray:
    """A FLASER line in the layout of a ROBOTLASER1 line's values (see the module docstring for the beams)."""
    if len(tokens) < 2 or not _is_float(tokens[1]):
        raise InputError("FLASER line without its reading count", source=source, line=number)
    count = float(tokens[1])
    if count != int(count) or count <= 0:
        raise InputError(
            f"the reading count must be a positive whole number, not {tokens[1]!r}", source=source, line=number
        )
    count = int(count)
    if len(tokens) != count + 11:
        raise InputError(
            f"the reading count says {count} readings, which does not match the {len(tokens)} fields of the line",
            source=source,
            line=number,
        )
    values = _line_numbers(tokens[1:-2], source, number)  # count, readings, pose, odometry, timestamp
    ranges, pose = values[1 : 1 + count], values[1 + count : 4 + count]
    resolution = np.pi / count if count % 2 == 0 else np.pi / max(count - 1, 1)
    header = [0.0, -np.pi / 2, np.pi, resolution, np.inf, 0.0, 0.0, float(count)]
    tail = [*pose, *pose, 0.0, 0.0, 0.0, 0.0, 0.0, values[-1]]  # the laser pose is the robot pose
    return np.concatenate([header, ranges, [0.0], tail])


def _relative(base: np.ndarray, other: np.ndarray) -> np.ndarray:
    """The pose of `other` in the frame of `base` (both (n, 3))."""
    delta = other[:, :2] - base[:, :2]
    cos, sin = np.cos(base[:, 2]), np.sin(base[:, 2])
    return np.column_stack(
        [
            cos * delta[:, 0] + sin * delta[:, 1],
            -sin * delta[:, 0] + cos * delta[:, 1],
            wrap_angle(other[:, 2] - base[:, 2]),
        ]
    )
