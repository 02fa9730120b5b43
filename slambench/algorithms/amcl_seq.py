"""`amcl-seq`: Nav2's AMCL through the `amcl` bindings (GPLv3, extra `field`), driven by the stream of scans.

Where `amcl` (nav2_amcl.py) feeds the library one frozen scan with a constant odometry, this method gives it the
stream: it keeps an odometry pose, accumulated from the deltas from zeros (the library reads only differences of
it), and calls the library's `update(scan, odom)` with each scan that opens Nav2's gate. What the bindings do
(amcl_python 0.1.2, read in its source; nav2_amcl.py's docstring has the rest):

- `update(scan, odom)` runs the motion model on odom - (the odom of the last update) (Nav2's differential model;
  checked by hand: with zero noise a particle moves exactly by the odometry's relative motion, forwards,
  backwards, on an arc, in any odometry frame), the beam model, and a resampling (multinomial, KLD-adaptive with
  the bindings' fixed pf_err 0.01 and pf_z 3). It has no gate: Nav2's node has (update_min_d, update_min_a), so
  this method applies it (`update_min_d` on the composed motion's hypot, `update_min_a` on its net turn; the
  first scan always updates). Between updates the estimate is the library's last one composed with the
  odometry since (what Nav2's map -> odom transform gives).
- The beam model steps through the scan by (beams - 1) // (max_beams - 1) without the floor of 1 Nav2 has: a
  scan with fewer beams than max_beams would loop forever. The filter is built for max_beams and a shorter scan
  is padded with NaN readings, which the model skips: it then reads every beam.
- `pose` is the weighted mean of the whole set (not Nav2's heaviest cluster): of a set spread over several
  places (a kidnapped start) it is between them.
- Initialisation: the bindings have only `set_initial_pose(mean, covariance)`, a Gaussian. This method puts it at
  the prior's estimate (the box's centre: a start drawn away from the first scan's truth) with the standard
  deviations the box's half-widths (tracking's local box: 0.3 m, 0.3 m, 30 degrees, so the truth is within one
  deviation on each axis; refused on a truth-centred prior; the kidnapped problem's box: half the map's extent in
  x and y, pi in angle, a very wide Gaussian).
  There is no global initialisation in the bindings (Nav2's node has its global_localization service, which
  spreads the set over the map's free cells; the bindings do not expose it): a kidnapped start is this Gaussian,
  with particles outside the map, and the bindings' limit.
- Recovery (alpha_slow, alpha_fast) stays off, Nav2's default: its random poses come from an unseeded
  std::random_device, so a run with it would not be a function of its seed.
- Randomness: as nav2_amcl.py, the initial draw's seed counter set from the run's Generator, drand48 seeded from
  it before each update, under the process-wide lock: a run is a function of its seed.
- Evaluations: as nav2_amcl.py, one per library update (its beam model's likelihoods are the library's own and
  not E; the library does not expose its sample count). A gated scan spends nothing.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from slambench.algorithms.base import register
from slambench.algorithms.extras import import_extra
from slambench.algorithms.nav2_amcl import (
    _LIBRARY_LOCK,
    FilterParams,
    libc_srand48,
    new_filter,
    pdf_seed_counter,
    seeded_initial_pose,
)
from slambench.algorithms.sequential import Box, SequentialAlgorithm, as_prior
from slambench.geometry import compose
from slambench.search.prior import refuse_truth_centred
from slambench.search.sequence import SequenceWorld, relative_motion


def padded_laser_scan(library: Any, scan_points: np.ndarray, range_max: float, min_beams: int) -> Any:
    """The library's scan of (range, bearing) of each scan point within `range_max`, in bearing order, padded with
    NaN readings (skipped by the beam model) to at least `min_beams` (module docstring)."""
    scan_points = np.asarray(scan_points, dtype=float).reshape(-1, 2)
    bearings = np.arctan2(scan_points[:, 1], scan_points[:, 0])
    order = np.argsort(bearings, kind="stable")
    ranges = np.column_stack([np.hypot(scan_points[:, 0], scan_points[:, 1]), bearings])[order]
    ranges = ranges[ranges[:, 0] <= range_max]
    if len(ranges) < min_beams:
        padding = np.zeros((min_beams - len(ranges), 2))
        padding[:, 0] = np.nan
        ranges = np.vstack([ranges, padding])
    return library.create_laser_scan_from_list(ranges.tolist(), float(range_max))


@register("amcl-seq")
class Nav2AmclSequence(SequentialAlgorithm):
    """Nav2's AMCL (the bindings' filter) on the stream, with Nav2's gate; the module docstring has the details.

    Parameters are `amcl`'s filter parameters (Nav2's defaults where the bindings take them) and Nav2's gate.
    """

    class Params(FilterParams):
        update_min_d: float = Field(
            0.25, ge=0.0, description="library update after this much translation, metres (Nav2: 0.25)"
        )
        update_min_a: float = Field(0.2, ge=0.0, description="... or this much rotation, radians (Nav2: 0.2)")

    version = "1"  # bump when a run with the same parameters and seed could change
    reproducible: ClassVar[bool] = True  # recovery, the bindings' one unseeded draw, stays off
    takes_estimate = True  # the initial Gaussian at the prior's estimate

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.library = import_extra("amcl", "amcl methods")
        self.counter = pdf_seed_counter(self.library)
        self.srand48 = libc_srand48()

    def reset(self, world: SequenceWorld, box: Box, rng: np.random.Generator) -> None:
        lib, config = self.library, self.config
        self.world, self.rng = world, rng
        prior = as_prior(box)
        refuse_truth_centred(prior, "amcl-seq", "this window")
        lower, upper = prior.lower, prior.upper
        self.filter = new_filter(lib, config, config.max_beams, world.map_points, lower, upper)
        centre, half = prior.estimate, prior.spread
        seeded_initial_pose(lib, self.filter, rng, centre, np.maximum(half**2, 1e-12))
        self.odometry = np.zeros(3)  # the odometry pose the library is given, accumulated from the deltas
        self.odometry_at_update = np.zeros(3)
        self.started = False
        self.library_updates = 0
        self.estimate = centre.copy()

    def update(self, scan: np.ndarray, odometry_delta: np.ndarray) -> np.ndarray:
        config = self.config
        self.odometry = compose(self.odometry, np.asarray(odometry_delta, dtype=float))
        since = relative_motion(self.odometry_at_update, self.odometry)
        moved = math.hypot(since[0], since[1]) > config.update_min_d
        turned = abs(float(since[2])) > config.update_min_a
        if self.started and not (moved or turned):
            return compose(self.estimate, since)  # gated: the library's last estimate carried by the odometry
        lib = self.library
        laser = padded_laser_scan(lib, scan, config.laser_max_range, config.max_beams)
        with _LIBRARY_LOCK:
            self.srand48(int(self.rng.integers(2**31 - 1)))
            self.filter.update(laser, lib.Vector3D(*self.odometry))
            pose = self.filter.pose
        self.world.count_evaluations(1)  # as nav2_amcl.py: one per library update
        self.started = True
        self.library_updates += 1
        self.odometry_at_update = self.odometry.copy()
        self.estimate = np.array([pose.x, pose.y, math.remainder(pose.theta, 2.0 * math.pi)], dtype=float)
        return self.estimate.copy()
