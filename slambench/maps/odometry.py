"""The raw odometry of a log, at each scan: what a robot localising from a stream of scans knows of its own motion
before any correction. It is in its own frame and drifts away from the corrected poses: only its relative
motion compares with them.

Every log the project reads holds it in one of three forms:
- a CARMEN log's `ODOM x y theta tv rv accel timestamp host logger_timestamp` lines (`carmen_odometry`). The
  corrected logs (Kümmerle et al., all nine of maps.datasets) re-anchor them after every scan: the first ODOM
  line after each laser line repeats that line's corrected pose and the following ones integrate the odometry
  from there. Read as they stand they would be the corrected poses plus one scan's odometry, never drifting;
  the relative motion between consecutive ODOM lines is the odometry's, so the track is rebuilt from it, a
  repeated pose taken as no motion. A FLASER line's own odom fields are the corrected pose too: not odometry.
  Each scan's odometry is that of the last ODOM line before its laser line (in every corrected log it carries
  the scan's stamp), interpolated linearly towards the next ODOM line when the scan's stamp lies strictly
  between theirs (a raw log's lines at their own rate). File order, not stamps, places scans on the track
  (`Odometry.scan_poses`): several logs' stamps are unusable (csail's are rounded to 6 digits, freiburg-campus's
  all 0, most of infinite-corridor's 2^32), so that their track sorted by stamp is a few poses, and Intel's go
  back in time 629 times;
- a g2o file without ODOM lines: its consecutive edges (EDGE_SE2 i i+1) are the odometry measurements, chained
  from the first vertex's pose (its vertices are the corrected poses, not odometry). A graph missing one of
  them has no odometry: composing across the gap from a corrected pose would mix the two frames;
- a ROS bag's `odom_topic` (nav_msgs/Odometry, maps.bags), interpolated at the scans' header stamps. A pose
  topic of that type is the bag's truth, never its odometry.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from slambench.geometry import compose, wrap_angle


@dataclass(frozen=True)
class Odometry:
    """A raw odometry track: poses at stamps, sorted, one pose per stamp (build it with `Odometry.track`)."""

    stamps: np.ndarray  # (o,) seconds, strictly increasing
    poses: np.ndarray  # (o, 3) x, y, theta in the odometry's own frame, theta in [-pi, pi)
    # (n_scans, 3) the odometry at each scan when the log places scans on the track itself (a CARMEN log's file
    # order, a g2o file's vertices); None: interpolate the track at the scans' stamps (a bag).
    scan_poses: np.ndarray | None = None

    @classmethod
    def track(cls, stamps: np.ndarray, poses: np.ndarray, scan_poses: np.ndarray | None = None) -> Odometry:
        """The track of poses given in any order: sorted by stamp; of poses with one stamp the first given is
        kept (a logger writing a message twice must not make the interpolation divide by a zero interval)."""
        stamps = np.asarray(stamps, dtype=float).reshape(-1)
        poses = np.asarray(poses, dtype=float).reshape(-1, 3)
        order = np.argsort(stamps, kind="stable")
        stamps, poses = stamps[order], poses[order]
        first = np.concatenate([[True], np.diff(stamps) > 0]) if len(stamps) else np.zeros(0, dtype=bool)
        poses = poses[first].copy()
        poses[:, 2] = wrap_angle(poses[:, 2])
        return cls(stamps[first].copy(), poses, None if scan_poses is None else np.asarray(scan_poses, dtype=float))

    def __len__(self) -> int:
        return len(self.stamps)

    def at(self, stamps: np.ndarray) -> np.ndarray:
        """(n, 3) poses at `stamps`: linear between the two track stamps around each, theta unwrapped first (a
        step across +-pi is no turn the other way round); a stamp before the first or after the last takes the
        nearest pose."""
        stamps = np.asarray(stamps, dtype=float)
        heading = np.unwrap(self.poses[:, 2])
        pose = np.column_stack(
            [np.interp(stamps, self.stamps, values) for values in (self.poses[:, 0], self.poses[:, 1], heading)]
        )
        pose[:, 2] = wrap_angle(pose[:, 2])
        return pose


def scan_odometry(graph: Any) -> np.ndarray | None:
    """(n_scans, 3): the raw odometry pose at each scan's stamp, or None when the log has no odometry.

    None for a log without ODOM lines, `odom_topic` or complete chain of consecutive edges, and for a track
    that needs the scans' stamps when they carry none. A graph built by hand with edges and no `odometry` gets
    its edge chain, as read_g2o would have stored it.
    """
    odometry = graph.odometry
    if odometry is not None and odometry.scan_poses is not None:
        return odometry.scan_poses
    if odometry is not None and len(odometry):
        return None if graph.scans.stamp is None else odometry.at(graph.scans.stamp)
    chain = edge_chain(graph)
    if chain is None or np.any(graph.scans.vertex < 0):
        return None
    return chain[graph.scans.vertex]


def edge_chain(graph: Any) -> np.ndarray | None:
    """(v, 3), one row per vertex in file order: the consecutive edges (i, i + 1) composed from the pose of the
    vertex of the lowest id, pose_{i+1} = pose_i (+) measurement(i, i+1); None when the ids are not consecutive
    integers or an edge (i, i + 1) is missing. Of several edges (i, i + 1) the first in the file counts."""
    if len(graph.ids) == 0:
        return None
    order = np.argsort(graph.ids, kind="stable")
    ids = graph.ids[order]
    if np.any(np.diff(ids) != 1):
        return None
    consecutive = np.flatnonzero(graph.edges[:, 1] == graph.edges[:, 0] + 1)
    sources, first = np.unique(graph.edges[consecutive, 0], return_index=True)
    needed = ids[:-1]
    if len(needed) == 0:
        return graph.poses.copy()
    where = np.minimum(np.searchsorted(sources, needed), max(len(sources) - 1, 0))
    if len(sources) == 0 or np.any(sources[where] != needed):
        return None
    poses = np.empty_like(graph.poses)
    poses[order] = chain(graph.poses[order[0]], graph.measurements[consecutive[first[where]]])
    return poses


def carmen_odometry(odom: np.ndarray, repeats: np.ndarray, before: np.ndarray, scan_stamps: np.ndarray) -> Odometry:
    """A CARMEN log's raw odometry (see the module docstring) from its ODOM lines in file order.

    odom: (m, 4) stamp, x, y, theta of each ODOM line; repeats: (m,) whether the line is the first ODOM after a
    laser line and repeats its pose (the corrected logs' re-anchoring); before: (n,) for each laser line the
    number of ODOM lines above it; scan_stamps: (n,) the laser lines' stamps.
    """
    stamps, written = odom[:, 0], odom[:, 1:]
    repeats = repeats.copy()
    repeats[0] = False  # nothing before it to continue from
    # Each re-anchored run of lines is the raw track moved rigidly: the run's first line is at the raw pose of the
    # line above it, which fixes the move of every run, run after run.
    starts = np.flatnonzero(repeats)
    moves = compose(written[starts - 1], inverse(written[starts]))
    frames = chain(np.zeros(3), moves)  # frame of each run in the first run's (the track's) frame
    run = np.cumsum(repeats)
    raw = compose(frames[run], written)
    # The scan's pose is that of the last line above it, towards the next line that is not a repeat when the
    # scan's stamp lies strictly between theirs.
    last = np.maximum(before - 1, 0)
    following = np.flatnonzero(~repeats)
    after = following[np.minimum(np.searchsorted(following, before), len(following) - 1)]
    after = np.where(after >= before, after, last)
    between = (before > 0) & (stamps[last] < scan_stamps) & (scan_stamps < stamps[after])
    fraction = np.where(between, (scan_stamps - stamps[last]) / np.where(between, stamps[after] - stamps[last], 1.0), 0)
    turn = wrap_angle(raw[after, 2] - raw[last, 2])
    at_scans = np.column_stack(
        [
            raw[last, :2] + fraction[:, None] * (raw[after, :2] - raw[last, :2]),
            wrap_angle(raw[last, 2] + fraction * turn),
        ]
    )
    at_scans[before == 0] = raw[0]  # a scan above every ODOM line: the first one
    return Odometry.track(stamps[~repeats], raw[~repeats], at_scans)


def chain(start: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """(k + 1, 3): start, start (+) steps[0], (start (+) steps[0]) (+) steps[1], ... (geometry.compose in turn).

    Unrolled into cumulative sums (each heading is the start's plus the turns before it, each position the start's
    plus the steps rotated by the heading they leave from): one pass over thousands of steps instead of a loop.
    """
    heading = start[2] + np.concatenate([[0.0], np.cumsum(steps[:, 2])])
    c, s = np.cos(heading[:-1]), np.sin(heading[:-1])
    moves = np.column_stack([c * steps[:, 0] - s * steps[:, 1], s * steps[:, 0] + c * steps[:, 1]])
    positions = start[:2] + np.vstack([np.zeros((1, 2)), np.cumsum(moves, axis=0)])
    return np.column_stack([positions, wrap_angle(heading)])


def inverse(poses: np.ndarray) -> np.ndarray:
    """The inverse of each pose (n, 3): inverse(p) (+) p is the identity."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    x, y = poses[:, 0], poses[:, 1]
    return np.column_stack([-c * x - s * y, s * x - c * y, wrap_angle(-poses[:, 2])])


def travelled(poses: np.ndarray) -> np.ndarray:
    """(n,) the path length along the poses' x, y up to each (0 at the first): how far odometry has had to drift."""
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    steps = np.hypot(*np.diff(poses[:, :2], axis=0).T)
    return np.concatenate([[0.0], np.cumsum(steps)]) if len(poses) else np.zeros(0)
