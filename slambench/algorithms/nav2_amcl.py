"""`amcl`: Nav2's AMCL itself, through the `amcl` Python bindings (Nav2's nav2_amcl C code; GPLv3, extra `field`).

The map is an occupancy grid rasterised from the map points (occupied cells at the points, every other cell free),
the scan the ranges and bearings of the scan points. The bindings run the whole filter in C; this module feeds it
one frozen scan, update after update, and reads the library's pose estimate. What the bindings do, read in their
source (amcl_python 0.1.2) and checked by hand:

- `AMCL.update(scan, odom)` always runs the motion model, the sensor model and a resampling: it has no
  update_min_d / update_min_a gate (Nav2's node has) and no force-update. An odometry that does not change is a
  zero motion delta; the motion model then adds no noise, so the particles do not move and repeated updates only
  reweight and resample them (multinomial, KLD-adaptive between min and max particles).
- The sensor model is the beam model (ray casting, z_hit, z_short, z_max, z_rand, amcl's p = 1 + sum pz^3); the
  bindings build no likelihood field, Nav2's default. The ray caster counts cells outside the grid as occupied.
- `pose` is the weighted mean of the whole sample set (the cluster statistics are computed but not exposed), not
  Nav2's mean of the heaviest cluster.
- The only initialisation is `set_initial_pose(mean, covariance)`: a Gaussian set (no global localisation over free
  cells). Its draw is seeded by the library from a process-wide counter (srand48(++pf_pdf_seed)), every later draw
  by libc's drand48; the recovery particles (alpha_slow, alpha_fast) come from an unseeded std::random_device.
"""

from __future__ import annotations

import ctypes
import math
import re
import threading
from typing import Any, Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.extras import import_extra
from slambench.algorithms.tracking import BestSoFar
from slambench.errors import SlambenchError
from slambench.search.prior import refuse_truth_centred
from slambench.search.problem import Problem

# drand48's state and the library's counter are process-wide: one run at a time seeds and updates.
_LIBRARY_LOCK = threading.Lock()
# pf_pdf_gaussian_alloc's `srand48(++pf_pdf_seed)`: mov pf_pdf_seed(%rip),%eax; lea 1(%rax),%edi;
# mov %edi,pf_pdf_seed(%rip); call srand48 (x86-64).
_SEED_INCREMENT = re.compile(rb"\x8b\x05(.{4})\x8d\x78\x01\x89\x3d(.{4})\xe8", re.DOTALL)
_counter_cache: dict[str, ctypes.c_uint] = {}


def pdf_seed_counter(library: Any) -> ctypes.c_uint:
    """The library's pf_pdf_seed, found through the instruction of pf_pdf_gaussian_alloc that increments it.

    The initial Gaussian set is drawn right after srand48(++pf_pdf_seed); setting this counter from the run's
    Generator makes that draw a function of the seed. Refused in one line when the code is not as expected.
    """
    path = library._amcl_impl.__file__
    if path not in _counter_cache:
        shared = ctypes.CDLL(path)  # the already loaded extension: dlopen hands back the same image
        start = ctypes.cast(shared.pf_pdf_gaussian_alloc, ctypes.c_void_p).value or 0
        code = ctypes.string_at(start, 1024)
        match = _SEED_INCREMENT.search(code)
        if match is None:
            raise SlambenchError(f"amcl: cannot find the seed counter of pf_pdf_gaussian_alloc in {path}")
        read = start + match.start() + 6 + int.from_bytes(match.group(1), "little", signed=True)
        written = start + match.start() + 15 + int.from_bytes(match.group(2), "little", signed=True)
        if read != written:
            raise SlambenchError(f"amcl: pf_pdf_gaussian_alloc in {path} does not increment one counter")
        _counter_cache[path] = ctypes.c_uint.from_address(read)
    return _counter_cache[path]


def occupancy_grid(library: Any, points: np.ndarray, lower: np.ndarray, upper: np.ndarray, resolution: float) -> Any:
    """The library's grid over the points and the box's x, y (plus 1 m): cells at map points occupied, others free.

    Cell (i, j) is centred at origin + (i, j) resolution, as amcl's MAP_GXWX rounds (its cells are centred on the
    multiples of the scale from the origin it is given).
    """
    low = np.minimum(points.min(axis=0), lower[:2]) - 1.0
    high = np.maximum(points.max(axis=0), upper[:2]) + 1.0
    size = np.ceil((high - low) / resolution).astype(int) + 1
    cells = np.zeros((size[1], size[0]), dtype=np.int8)  # rows are y, as create_occupancy_grid_from_list reads them
    index = np.rint((points - low) / resolution).astype(int)
    cells[index[:, 1], index[:, 0]] = 100
    grid = library.OccupancyGrid(int(size[0]), int(size[1]), float(resolution), float(low[0]), float(low[1]))
    grid.data = cells.ravel().tolist()
    return grid


def laser_scan(library: Any, scan_points: np.ndarray, range_max: float) -> tuple[Any, int]:
    """The library's scan: (range, bearing) of each scan point, in bearing order, and its number of beams."""
    bearings = np.arctan2(scan_points[:, 1], scan_points[:, 0])
    order = np.argsort(bearings, kind="stable")
    ranges = np.column_stack([np.hypot(scan_points[:, 0], scan_points[:, 1]), bearings])[order]
    ranges = ranges[ranges[:, 0] <= range_max]
    return library.create_laser_scan_from_list(ranges.tolist(), float(range_max)), len(ranges)


class FilterParams(AlgorithmParams):
    """The parameters of the library's filter, Nav2's defaults where the bindings accept them (the `amcl` methods')."""

    min_particles: int = Field(500, ge=1, description="KLD's least particles (Nav2: 500)")
    max_particles: int = Field(2000, ge=1, description="KLD's most particles, and the initial set (Nav2: 2000)")
    alpha1: float = Field(0.2, ge=0.0, description="rotation noise from rotation (Nav2: 0.2)")
    alpha2: float = Field(0.2, ge=0.0, description="rotation noise from translation (Nav2: 0.2)")
    alpha3: float = Field(0.2, ge=0.0, description="translation noise from translation (Nav2: 0.2)")
    alpha4: float = Field(0.2, ge=0.0, description="translation noise from rotation (Nav2: 0.2)")
    alpha5: float = Field(0.2, ge=0.0, description="omni: strafe noise (Nav2: 0.2)")
    robot_model_type: Literal["differential", "omni"] = "differential"
    z_hit: float = Field(0.5, ge=0.0, description="Nav2: 0.5")
    z_short: float = Field(0.05, ge=0.0, description="Nav2: 0.05")
    z_max: float = Field(0.05, ge=0.0, description="Nav2: 0.05")
    z_rand: float = Field(0.5, ge=0.0, description="Nav2: 0.5")
    sigma_hit: float = Field(0.2, gt=0.0, description="metres (Nav2: 0.2)")
    lambda_short: float = Field(0.1, gt=0.0, description="Nav2: 0.1")
    chi_outlier: float = Field(0.05, ge=0.0, description="the bindings' README: 0.05 (unused by the beam model)")
    max_beams: int = Field(60, ge=2, description="beams read per particle (Nav2: 60)")
    laser_max_range: float = Field(100.0, gt=0.0, description="metres (Nav2: 100)")
    resolution_m: float = Field(0.05, gt=0.0, le=1.0, description="the occupancy grid's cell, metres")


def libc_srand48() -> Any:
    """libc's srand48, which seeds the drand48 the extension draws from."""
    srand48 = ctypes.CDLL(None).srand48
    srand48.argtypes = [ctypes.c_long]
    return srand48


def new_filter(
    library: Any, config: FilterParams, beams: int, map_points: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> Any:
    """The library's filter of `config` on the occupancy grid of `map_points` over the box, laser at the robot's origin.

    `beams` is the scan's number of beams: the beam model steps by (beams - 1) // (max_beams - 1) without the floor
    of 1 Nav2 has, so a scan of fewer beams than max_beams would loop forever; the model then reads all of them.
    Recovery (alpha_slow, alpha_fast) stays off: its draws are unseeded (module docstring).
    """
    laser = library.LaserParameters(
        config.z_hit,
        config.z_short,
        config.z_max,
        config.z_rand,
        config.sigma_hit,
        config.lambda_short,
        config.chi_outlier,
        min(config.max_beams, beams),
    )
    motion = library.MotionParameters(config.alpha1, config.alpha2, config.alpha3, config.alpha4, config.alpha5)
    minimum = min(config.min_particles, config.max_particles)
    amcl = library.AMCL(minimum, config.max_particles, 0.0, 0.0, motion, laser, config.robot_model_type)
    amcl.set_map(occupancy_grid(library, np.asarray(map_points, dtype=float), lower, upper, config.resolution_m))
    amcl.set_laser_pose(library.Vector3D(0.0, 0.0, 0.0))
    return amcl


def seeded_initial_pose(
    library: Any, amcl: Any, rng: np.random.Generator, mean: np.ndarray, variances: np.ndarray
) -> None:
    """`set_initial_pose` of a diagonal Gaussian, its draw seeded from `rng` (the library's counter, under the lock)."""
    counter = pdf_seed_counter(library)
    with _LIBRARY_LOCK:
        counter.value = int(rng.integers(2**31 - 1))
        amcl.set_initial_pose(library.Vector3D(*mean), library.create_diagonal_covariance(*variances))


@register("amcl")
class Nav2Amcl(Algorithm):
    """Nav2's AMCL on one scan: the library's filter, updated without motion, one update per step.

    - Local problem: `set_initial_pose` at the prior's estimate (`problem.prior`, the box's centre: a start drawn
      away from the truth, which lies uniformly in the box) with the box's covariance (diagonal, each variance that
      of a uniform over the box: (half-width)^2 / 3, so that the Gaussian's 1.7 sigma reach the box's faces).
      Global problem: the same from the global box (the bindings offer no spread over free cells), so some
      particles start outside the box. Refused on a truth-centred prior (the paper's boxes).
    - One step = one `update(scan, odom)` with an unchanging odometry (a zero motion delta), then the library's
      estimate (`pose`, the weighted mean of its set) and E there. The method finishes when the set has collapsed
      (the library's covariance: sqrt(var x + var y) < `collapsed_m`, the angle's deviation < `collapsed_deg`;
      without motion nothing changes after that) or after `max_updates`.
    - Evaluations: one per step, E at the estimate. AMCL's own beam-model likelihoods (particles x beams per update)
      are not E and are not counted. The rows' best so far is the lowest-E estimate so far.
    - Randomness: before each library call the run's Generator seeds drand48 and the library's initial-draw counter
      (module docstring), under a process-wide lock; a run is a function of its seed.

    Parameters are Nav2's defaults (nav2_amcl, configuring-amcl) where the bindings accept them; the KLD's
    pf_err and pf_z are fixed by the bindings at pf.c's 0.01 and 3 (Nav2 sets 0.05 and 0.99), recovery
    (alpha_slow, alpha_fast) stays at Nav2's 0 (its draws are unseeded), lambda_short and chi_outlier are passed
    as the bindings' README does (the beam model does not read chi_outlier). `resolution_m` is the grid's cell.
    """

    class Params(FilterParams):
        collapsed_m: float = Field(0.001, ge=0.0, description="finished when the set's spread is below this")
        collapsed_deg: float = Field(0.01, ge=0.0, description="... and its angular spread below this")
        max_updates: int = Field(20, ge=1, description="finished after this many updates of the scan")

    version = "1"  # bump when a run with the same parameters and seed could change
    population_method = False  # the library's own particle set, not the grid's population
    takes_estimate = True

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.library = import_extra("amcl", "amcl method")
        self.counter = pdf_seed_counter(self.library)
        self.srand48 = libc_srand48()  # the libc drand48 the extension draws from

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        del population, budget  # the library's particle counts; one evaluation per step
        lib, config = self.library, self.config
        self.problem, self.rng = problem, rng
        prior = problem.prior
        refuse_truth_centred(prior, "amcl", problem.name)
        lower, upper = np.asarray(problem.lower, dtype=float), np.asarray(problem.upper, dtype=float)
        self.scan, beams = laser_scan(lib, np.asarray(problem.scan_points, dtype=float), config.laser_max_range)
        if beams < 2:
            raise SlambenchError("amcl needs at least two scan points within laser_max_range")
        self.filter = new_filter(lib, config, beams, problem.map_points, lower, upper)
        centre, half = prior.estimate, prior.spread
        variances = np.maximum(half**2 / 3.0, 1e-12)
        seeded_initial_pose(lib, self.filter, rng, centre, variances)
        self.odometry = lib.Vector3D(0.0, 0.0, 0.0)
        self.updates = 0
        self.estimate = centre.copy()
        self.estimate_error = math.inf
        self.best = BestSoFar()
        self.finished = False

    def step(self) -> StepReport:
        with _LIBRARY_LOCK:
            self.srand48(int(self.rng.integers(2**31 - 1)))
            self.filter.update(self.scan, self.odometry)  # the same odometry: a zero motion delta
            pose = self.filter.pose
        covariance = np.array(self.filter.covariance.to_list(), dtype=float)
        self.estimate = np.array([pose.x, pose.y, pose.theta], dtype=float)
        self.updates += 1
        errors = self.problem.error(self.estimate[None, :])  # the one evaluation of E per step
        self.estimate_error = float(errors[0])
        self.spread_m = math.sqrt(max(covariance[0, 0] + covariance[1, 1], 0.0))
        self.spread_rad = math.sqrt(max(covariance[2, 2], 0.0))
        collapsed = self.spread_m < self.config.collapsed_m and self.spread_rad < math.radians(
            self.config.collapsed_deg
        )
        self.finished = collapsed or self.updates >= self.config.max_updates
        return self.best.report(self.estimate[None, :], errors)
