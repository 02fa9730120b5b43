"""A synthetic room with a known answer for the sequential methods: walls, a trajectory, ray-cast scans, odometry.

`room_sequence(seed)` is a 12 m x 8 m room with an L-shaped wall stub in one corner and a square pillar in the
other (the pose is unique: the rectangle's half-turn symmetry is broken), a smooth loop through it (0.2-0.4 m per
step, always turning), the forward laser's scans ray-cast on the walls' segments with seeded Gaussian range noise,
and raw odometry: the truth's relative motions with a scale error, a heading bias per metre and noise, composed
from an arbitrary start frame (the odometry frame is not the map's).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from slambench.geometry import compose, wrap_angle
from slambench.maps.priors import LOCAL_HALF_WIDTH, drawn_start
from slambench.search.prior import Prior
from slambench.search.sequence import SequenceWorld, relative_motion

ROOM_SIZE = (12.0, 8.0)
ROOM_SEGMENTS = (  # outer walls, an L-shaped stub from the top wall (left), a 0.5 m pillar (right)
    ((0.0, 0.0), (12.0, 0.0)),
    ((12.0, 0.0), (12.0, 8.0)),
    ((12.0, 8.0), (0.0, 8.0)),
    ((0.0, 8.0), (0.0, 0.0)),
    ((3.0, 8.0), (3.0, 6.3)),
    ((3.0, 6.3), (4.2, 6.3)),
    ((9.0, 5.6), (9.5, 5.6)),
    ((9.5, 5.6), (9.5, 6.1)),
    ((9.5, 6.1), (9.0, 6.1)),
    ((9.0, 6.1), (9.0, 5.6)),
)
REACH = 15.0


@dataclass
class RoomSequence:
    """The room's map, the truth at each scan, the scans (robot frame), the raw odometry and its deltas."""

    map_points: np.ndarray  # (m, 2)
    truth: np.ndarray  # (n, 3)
    scans: list[np.ndarray]  # each (k, 2), robot frame
    odometry: np.ndarray  # (n, 3) raw odometry poses, in the odometry's own frame
    deltas: np.ndarray  # (n, 3) relative_motion(odometry[i - 1], odometry[i]); zeros first
    reach: float = REACH
    _world: SequenceWorld | None = field(default=None, repr=False)

    def world(self) -> SequenceWorld:
        """A SequenceWorld of the map (its evaluation counter at zero; the distance field built once)."""
        if self._world is None:
            self._world = SequenceWorld(self.map_points, reach=self.reach)
        fresh = copy.copy(self._world)
        fresh._own = 0
        fresh._problems = []
        return fresh

    def tracking_box(self) -> Prior:
        """The tracking problem's prior as the engine gives it: +- the local half-width (0.3 m, 0.3 m, 30 degrees)
        around a start the prior rule draws from the first truth (maps.priors), never the truth itself."""
        start = drawn_start(self.truth[0])
        return Prior.of_box(start - LOCAL_HALF_WIDTH, start + LOCAL_HALF_WIDTH, "drawn")

    def head(self, count: int) -> RoomSequence:
        """The first `count` scans (the same map and world)."""
        return RoomSequence(
            self.map_points,
            self.truth[:count],
            self.scans[:count],
            self.odometry[:count],
            self.deltas[:count],
            self.reach,
            self._world,
        )


def wall_points(spacing: float = 0.03) -> np.ndarray:
    """The walls' points, every `spacing` metres along each segment."""
    points = [np.linspace(a, b, int(math.ceil(math.dist(a, b) / spacing)) + 1) for a, b in ROOM_SEGMENTS]
    return np.unique(np.concatenate(points).round(9), axis=0)


def ray_cast(poses: np.ndarray, bearings: np.ndarray, max_range: float) -> np.ndarray:
    """The range (n, k) from each pose (n, 3) along each bearing (k,) to the nearest wall segment; inf beyond
    `max_range`. Vectorised over poses and beams, one pass per segment."""
    origin = poses[:, None, :2]
    angle = poses[:, 2:3] + bearings[None, :]
    direction = np.stack([np.cos(angle), np.sin(angle)], axis=-1)  # (n, k, 2)
    ranges = np.full(angle.shape, np.inf)
    for a, b in ROOM_SEGMENTS:
        a, edge = np.asarray(a, dtype=float), np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        offset = a - origin  # (n, 1, 2)
        denominator = direction[..., 0] * edge[1] - direction[..., 1] * edge[0]  # cross(d, e)
        with np.errstate(divide="ignore", invalid="ignore"):
            distance = (offset[..., 0] * edge[1] - offset[..., 1] * edge[0]) / denominator  # cross(a - o, e) / ...
            along = (offset[..., 0] * direction[..., 1] - offset[..., 1] * direction[..., 0]) / denominator
        hit = (np.abs(denominator) > 1e-12) & (distance > 0.0) & (along >= 0.0) & (along <= 1.0)
        ranges = np.where(hit, np.minimum(ranges, distance), ranges)
    return np.where(ranges <= max_range, ranges, np.inf)


def loop_trajectory(rng: np.random.Generator, steps: int) -> np.ndarray:
    """A smooth counter-clockwise loop (a wobbling ellipse around the room's middle) from a random phase, the robot
    heading along it; steps of 0.2-0.4 m (a slow sine of the step index)."""
    t = np.linspace(0.0, 2.0 * np.pi, 4001)
    phase = rng.uniform(0.0, 2.0 * np.pi)
    curve = np.column_stack(
        [
            6.2 + 3.4 * np.cos(t + phase) + 0.25 * np.cos(3.0 * (t + phase)),
            3.8 + 1.9 * np.sin(t + phase) + 0.15 * np.sin(2.0 * (t + phase)),
        ]
    )
    length = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(curve, axis=0).T))])
    step_lengths = 0.3 + 0.1 * np.sin(0.45 * np.arange(steps - 1) + rng.uniform(0.0, 2.0 * np.pi))
    along = np.concatenate([[0.0], np.cumsum(step_lengths)]) % length[-1]
    x = np.interp(along, length, curve[:, 0], period=length[-1])
    y = np.interp(along, length, curve[:, 1], period=length[-1])
    ahead = (along + 0.05) % length[-1]
    heading = np.arctan2(
        np.interp(ahead, length, curve[:, 1], period=length[-1]) - y,
        np.interp(ahead, length, curve[:, 0], period=length[-1]) - x,
    )
    return np.column_stack([x, y, heading])


def room_sequence(
    seed: int = 0,
    steps: int = 60,
    beams: int = 181,
    field_of_view: float = math.pi,
    range_noise: float = 0.01,
    max_range: float = REACH,
    scale_error: float = 0.03,
    heading_bias: float = 0.02,
    translation_noise: float = 0.01,
    rotation_noise: float = 0.005,
    spacing: float = 0.03,
) -> RoomSequence:
    """The room, a loop of `steps` scans and its odometry, all drawn from `seed`.

    Scans: `beams` bearings evenly over `field_of_view` (181 over 180 degrees, the forward laser), ranges ray-cast on
    the walls plus N(0, range_noise) metres, beyond `max_range` dropped. Odometry: each of the truth's relative
    motions (dx, dy, da) becomes (dx, dy) (1 + s) + N(0, translation_noise * step), da (1 + s / 2) + b * step +
    N(0, rotation_noise), with s = +-scale_error and b = +-heading_bias rad/m (their signs drawn), composed from a
    start frame drawn far from the map's (x, y in [-20, 20] m, any heading).
    """
    rng = np.random.default_rng(seed)
    truth = loop_trajectory(rng, steps)
    bearings = np.linspace(-field_of_view / 2.0, field_of_view / 2.0, beams)
    if field_of_view >= 2.0 * np.pi - 1e-9:
        bearings = np.linspace(-np.pi, np.pi, beams, endpoint=False)
    ranges = ray_cast(truth, bearings, max_range)
    ranges = ranges + rng.normal(0.0, range_noise, ranges.shape)
    scans = []
    for row in ranges:
        seen = np.isfinite(row)
        scans.append(np.column_stack([row[seen] * np.cos(bearings[seen]), row[seen] * np.sin(bearings[seen])]))
    scale = scale_error * rng.choice([-1.0, 1.0])
    bias = heading_bias * rng.choice([-1.0, 1.0])
    odometry = np.empty_like(truth)
    odometry[0] = [rng.uniform(-20.0, 20.0), rng.uniform(-20.0, 20.0), rng.uniform(-np.pi, np.pi)]
    for index in range(1, steps):
        dx, dy, da = relative_motion(truth[index - 1], truth[index])
        step = math.hypot(dx, dy)
        measured = np.array(
            [
                dx * (1.0 + scale) + rng.normal(0.0, translation_noise * step),
                dy * (1.0 + scale) + rng.normal(0.0, translation_noise * step),
                da * (1.0 + scale / 2.0) + bias * step + rng.normal(0.0, rotation_noise),
            ]
        )
        odometry[index] = compose(odometry[index - 1], measured)
    odometry[:, 2] = wrap_angle(odometry[:, 2])
    deltas = np.zeros_like(truth)
    for index in range(1, steps):
        deltas[index] = relative_motion(odometry[index - 1], odometry[index])
    return RoomSequence(wall_points(spacing), truth, scans, odometry, deltas)
