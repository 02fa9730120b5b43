"""Monte Carlo localisation from one scan: a single-scan particle filter with AMCL's likelihood field model
(Thrun, Burgard and Fox, Probabilistic Robotics, ch. 8; the model of section 6.4 as ROS's and Nav2's amcl compute
it, with Nav2's defaults). It is not AMCL's filter: AMCL never updates without motion, resamples multinomially
with a KLD-adaptive particle count and no roughening, draws its global particles over the map's free cells and
reports the mean of its heaviest cluster. This method updates one scan repeatedly at a fixed count, roughening
the resampled set (the robot does not move, so resampling alone would collapse it); options bring three of
AMCL's choices in (`init: free`, `resample: multinomial`, `estimate: cluster`).
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.space import Tune
from slambench.algorithms.tracking import BestSoFar
from slambench.errors import SlambenchError
from slambench.geometry import transform_points, wrap_angle
from slambench.search.problem import Problem
from slambench.search.spacing import median_spacing

# AMCL's cluster histogram (pf_kdtree_alloc): cells of 0.5 m x 0.5 m x 10 degrees
CLUSTER_CELL = np.array([0.5, 0.5, math.radians(10.0)])
FREE_DRAW_ROUNDS = 1000  # rejection rounds for `init: free` before the box is declared to hold no free cell


def beam_indices(count: int, max_beams: int) -> np.ndarray:
    """The scan points amcl's likelihood field model reads: every ((count - 1) // (max_beams - 1))-th."""
    step = max(1, (count - 1) // max(1, max_beams - 1))
    return np.arange(0, count, step)


def low_variance_indices(weights: np.ndarray, r: float) -> np.ndarray:
    """Thrun's low-variance resampler (Probabilistic Robotics, Table 4.4) with its one draw r in [0, 1/M).

    The M pointers r + m / M (m = 0..M-1) pick, each, the first particle whose cumulative normalised weight
    reaches it: particle i is drawn floor(M w_i) or ceil(M w_i) times, M w_i times on average over r.
    """
    weights = np.asarray(weights, dtype=float)
    count = weights.size
    cumulative = np.cumsum(weights / weights.sum())
    pointers = r + np.arange(count) / count
    return np.minimum(np.searchsorted(cumulative, pointers, side="left"), count - 1)


def multinomial_indices(weights: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """AMCL's resampler (pf_update_resample): M independent draws by weight, as numpy's multinomial counts."""
    weights = np.asarray(weights, dtype=float)
    counts = rng.multinomial(weights.size, weights / weights.sum())
    return np.repeat(np.arange(weights.size), counts)


def cluster_estimate(particles: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """AMCL's estimate: the weighted mean of the heaviest cluster of `particles` (n, 3).

    As pf_kdtree_cluster and pf_cluster_stats: particles share a cell of CLUSTER_CELL (keys floor(pose / cell),
    the angle as stored, not wrapped); occupied cells that touch (the 26 neighbours) form a cluster; a
    cluster's weight is its particles' sum, its mean the weighted mean of x and y and the angle
    atan2(sum w sin, sum w cos). Of equal weights the first cluster (by its lowest key) wins.
    """
    keys = np.floor(particles / CLUSTER_CELL).astype(np.int64)
    cells, cell_of = np.unique(keys, axis=0, return_inverse=True)
    cell_of = cell_of.ravel()
    rows, columns = touching_cells(cells)
    graph = coo_matrix((np.ones(rows.size), (rows, columns)), shape=(len(cells), len(cells)))
    _, cluster_of_cell = connected_components(graph, directed=False)
    cluster = cluster_of_cell[cell_of]
    totals = np.bincount(cluster, weights=weights)
    members = cluster == int(np.argmax(totals))
    w = weights[members]
    chosen = particles[members]
    x, y = w @ chosen[:, :2] / w.sum()
    alpha = math.atan2(float(w @ np.sin(chosen[:, 2])), float(w @ np.cos(chosen[:, 2])))
    return np.array([x, y, alpha])


def touching_cells(cells: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i, j) of rows of `cells` (c, 3) (distinct integer keys) that touch: each key within 1 of the
    other's (the cell itself and its 26 neighbours), found by looking each neighbour's key up among the sorted codes."""
    low = cells.min(axis=0) - 1
    extent = cells.max(axis=0) - low + 2  # every neighbour's shifted key lies in [0, extent)
    strides = np.array([extent[1] * extent[2], extent[2], 1], dtype=np.int64)
    codes = (cells - low) @ strides
    order = np.argsort(codes, kind="stable")
    sorted_codes = codes[order]
    offsets = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T
    rows, columns = [], []
    for offset in offsets @ strides:
        wanted = codes + offset
        at = np.minimum(np.searchsorted(sorted_codes, wanted), len(codes) - 1)
        found = np.nonzero(sorted_codes[at] == wanted)[0]
        rows.append(found)
        columns.append(order[at[found]])
    return np.concatenate(rows), np.concatenate(columns)


def model_beams(scan: np.ndarray, max_beams: int, max_range: float) -> np.ndarray:
    """The scan points (b, 2) the likelihood field model reads: amcl's subsampling (`beam_indices`), then those
    short of `max_range` (amcl skips max-range readings)."""
    scan = np.asarray(scan, dtype=float)
    beams = scan[beam_indices(len(scan), max_beams)]
    return beams[np.hypot(beams[:, 0], beams[:, 1]) < max_range]


class LikelihoodFieldParams(AlgorithmParams):
    """AMCL's likelihood field model's parameters with Nav2's defaults: mcl's and mcl-seq's (`likelihood_field`)."""

    z_hit: Annotated[float, Tune(0.05, 1.0)] = Field(0.5, ge=0.0, description="weight of the hit Gaussian (Nav2: 0.5)")
    z_rand: Annotated[float, Tune(0.0, 1.0)] = Field(
        0.5, ge=0.0, description="weight of random measurements (Nav2: 0.5)"
    )
    sigma_hit: Annotated[float, Tune(0.02, 1.0, log=True)] = Field(
        0.2, gt=0.0, description="the hit Gaussian's deviation, metres (Nav2: 0.2)"
    )
    likelihood_max_dist: Annotated[float, Tune(0.5, 5.0)] = Field(
        2.0, gt=0.0, description="distances capped here, metres (Nav2: 2.0)"
    )
    max_range: float = Field(100.0, gt=0.0, description="the laser's maximum range, metres (Nav2: 100)")
    max_beams: Annotated[int, Tune(10, 240, log=True)] = Field(
        60, ge=2, description="beams read per particle (Nav2: 60)"
    )


def likelihood_field(
    distances: np.ndarray,
    z_hit: float,
    z_rand: float,
    sigma_hit: float,
    likelihood_max_dist: float,
    max_range: float,
    combine: str = "amcl",
) -> np.ndarray:
    """The likelihood field model's weight of each pose (n,) from its beams' end-point distances (n, b).

    Distances are capped at `likelihood_max_dist`; per beam pz = z_hit exp(-d^2 / (2 sigma_hit^2)) + z_rand /
    max_range; `combine` "amcl" is amcl's p = 1 + sum pz^3, "product" the textbook prod pz (computed in logs and
    scaled so that the largest weight is 1). Unnormalised.
    """
    distances = np.minimum(distances, likelihood_max_dist)
    pz = z_hit * np.exp(-np.square(distances) / (2.0 * sigma_hit**2)) + z_rand / max_range
    if combine == "amcl":
        return 1.0 + np.sum(pz**3, axis=1)
    logs = np.sum(np.log(pz), axis=1)  # pz > 0 when z_rand > 0; a zero weight everywhere is the caller's to handle
    return np.exp(logs - logs.max())


def free_poses(
    rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray, count: int, occupied: np.ndarray, cell: float
) -> np.ndarray | None:
    """`count` poses uniform in the box (lower, upper) whose positions fall in no occupied cell (`occupied_keys` of
    side `cell`): drawn in the box, a batch of `count` at a time, the free ones kept; None when FREE_DRAW_ROUNDS
    batches found too few (the box holds no free cell)."""
    kept: list[np.ndarray] = []
    found = 0
    for _ in range(FREE_DRAW_ROUNDS):
        draw = lower + rng.random((count, 3)) * (upper - lower)
        free = draw[~in_occupied_cell(draw[:, :2], occupied, cell)]
        kept.append(free)
        found += len(free)
        if found >= count:
            return np.concatenate(kept)[:count]
    return None


def occupied_keys(points: np.ndarray, cell: float) -> np.ndarray:
    """The sorted keys of the `cell` x `cell` squares (origin 0) that hold at least one of `points` (k, 2)."""
    return np.unique(_cell_keys(points, cell))


def _cell_keys(points: np.ndarray, cell: float) -> np.ndarray:
    index = np.floor(np.asarray(points, dtype=float) / cell).astype(np.int64)
    return index[:, 0] * (1 << 32) + (index[:, 1] + (1 << 31))


def in_occupied_cell(points: np.ndarray, keys: np.ndarray, cell: float) -> np.ndarray:
    """Whether each of `points` (k, 2) falls in a square of `keys` (occupied_keys)."""
    wanted = _cell_keys(points, cell)
    at = np.minimum(np.searchsorted(keys, wanted), max(len(keys) - 1, 0))
    return keys[at] == wanted if len(keys) else np.zeros(len(points), dtype=bool)


@register("mcl")
class MonteCarloLocalisation(Algorithm):
    """A particle filter on one scan with AMCL's likelihood field model, one sensor update per generation.

    - Start (`init`): `population` particles uniform in the search box (`box`, the default), or (`free`) uniform
      over the box's free cells, as amcl's `global_localization` spreads them over the map's free space: a cell
      of the map's grid (squares of the map's median point spacing, its resolution) is occupied when it holds a
      map point, free otherwise (a point map knows no unknown space: outside the walls is free too). amcl puts
      each particle at a free cell's centre; here it is uniform within the cell (drawn in the box, redrawn
      while it falls in an occupied cell).
    - One generation = one sensor update: every particle is scored by the likelihood field model on at most
      `max_beams` of the scan's points (amcl's subsampling: every ((m - 1) // (max_beams - 1))-th point). Per
      beam, d is the distance of its end point to the nearest map point (capped at `likelihood_max_dist`), and
      pz = z_hit exp(-d^2 / (2 sigma_hit^2)) + z_rand / max_range. amcl combines the beams by its ad hoc
      p = 1 + sum pz^3 (`combine: amcl`, the default, as Nav2 runs it); `combine: product` is the textbook
      prod pz (computed in logs). With amcl's resample_interval 1 the weights are those of the last update.
    - Then resampling at the fixed count: Thrun's low-variance sampler (`resample: low-variance`, the default,
      Table 4.4, `low_variance_indices`) or M independent draws by weight (`multinomial`, amcl's, whose
      low-variance sampler is commented out; `multinomial_indices`); amcl's KLD-adaptive count is not offered.
      Since the robot does not move (amcl would not update at all), roughening (Gordon, Salmond and Smith
      1993, section 4.3 of Probabilistic Robotics): each resampled particle gets Gaussian noise of standard
      deviation K E_j N^(-1/3) in dimension j, E_j the range of the resampled set in j, N the particles,
      K = `roughening` (0.2, Gordon's); never less than `min_sigma_m` / `min_sigma_deg`, so that a set
      collapsed to copies of one particle still explores around it. Roughened particles are clipped to the box.

    Nav2's defaults (configuring-amcl): z_hit 0.5, z_rand 0.5, sigma_hit 0.2 m, laser_likelihood_max_dist
    2.0 m, laser_max_range 100 m, max_beams 60. The particle count is the grid's population (Nav2 runs 500 to
    2000).

    The answer (`estimate`):
    - `particle` (the default): each scored particle's E (the run's objective, `Problem.error`) is what the rows
      report: the generation's best and mean over the particles, and the best so far, the lowest-E particle
      scored so far. Evaluations: one per particle scored (its grid lookups, like bnb's bounds). amcl-like
      bookkeeping beside it: `estimate` is the particle of the largest weight at the last update.
    - `cluster`: amcl's estimate, the mean of the heaviest cluster (`cluster_estimate`) of the resampled set
      (equal weights, before roughening), as pf_update_resample computes the clusters amcl reports. E is
      evaluated at that estimate only: the generation's best and mean error are its E, and the best so far is
      the estimate of lowest E so far (the best-so-far every method reports). Evaluations: one per particle
      scored plus one for E at the estimate. Its angle is written nearest the box's centre angle.
    The distances of the sensor model come from the same objective (`Problem.map_distances`).
    """

    class Params(LikelihoodFieldParams):
        added_later: ClassVar[tuple[str, ...]] = ("init", "estimate", "resample")
        combine: Literal["amcl", "product"] = "amcl"
        roughening: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.2, ge=0.0, description="Gordon's K: sigma_j = K range_j N^(-1/3)"
        )
        min_sigma_m: float = Field(0.005, ge=0.0, description="the roughening's least deviation, metres")
        min_sigma_deg: float = Field(0.1, ge=0.0, description="the roughening's least deviation, degrees")
        init: Annotated[Literal["box", "free"], Tune()] = Field(
            "box", description="particles over the box, or its free cells"
        )
        estimate: Annotated[Literal["particle", "cluster"], Tune()] = Field(
            "particle", description="the lowest-E particle, or amcl's heaviest-cluster mean"
        )
        resample: Annotated[Literal["low-variance", "multinomial"], Tune()] = Field(
            "low-variance", description="Thrun's low-variance sampler, or amcl's multinomial draws"
        )

    version = "1"  # bump when a run with the same parameters and seed could change

    @property
    def stays_in_box(self) -> bool:  # particles are, roughened ones clipped; a cluster's mean angle may not be
        return self.config.estimate == "particle"

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.problem = problem
        self.rng = rng
        self.lower = np.asarray(problem.lower, dtype=float)
        self.upper = np.asarray(problem.upper, dtype=float)
        if self.config.init == "free":
            self.particles = self.free_particles(population)
        else:
            self.particles = self.lower + rng.random((population, 3)) * (self.upper - self.lower)
        self.beams = model_beams(problem.scan_points, self.config.max_beams, self.config.max_range)
        self.floor = np.array(
            [self.config.min_sigma_m, self.config.min_sigma_m, math.radians(self.config.min_sigma_deg)]
        )
        self.best = BestSoFar()
        self.weights = np.full(population, 1.0 / population)
        self.estimate = self.particles[0].copy()
        self.estimate_error = math.inf

    def free_cell(self) -> float:
        """The side of the map's grid: its median distance between neighbouring points (its resolution)."""
        return median_spacing(self.problem.map_points)

    def free_particles(self, count: int) -> np.ndarray:
        """`count` poses uniform over the box's free cells (positions), angles uniform in the box."""
        self.cell = self.free_cell()
        self.occupied = occupied_keys(self.problem.map_points, self.cell)
        poses = free_poses(self.rng, self.lower, self.upper, count, self.occupied, self.cell)
        if poses is None:
            raise SlambenchError(f"mcl init: free: no free cell of the map's grid in the box (cell {self.cell:g} m)")
        return poses

    def likelihoods(self, poses: np.ndarray) -> np.ndarray:
        """The likelihood field model's weight of each pose (amcl's p, or the product of the pz), unnormalised."""
        config = self.config
        world = transform_points(poses, self.beams)
        distances = self.problem.map_distances(world).reshape(len(poses), -1)
        return likelihood_field(
            distances,
            config.z_hit,
            config.z_rand,
            config.sigma_hit,
            config.likelihood_max_dist,
            config.max_range,
            config.combine,
        )

    def step(self) -> StepReport:
        cluster = self.config.estimate == "cluster"
        if cluster:
            self.problem.count_evaluations(len(self.particles))  # the particles scored; E only at the estimate
        else:
            errors = self.problem.error(self.particles)  # one evaluation per particle scored
        weights = self.likelihoods(self.particles)
        if not np.isfinite(weights).all() or weights.sum() <= 0.0:
            weights = np.ones_like(weights)  # no information (z_rand = 0 and every beam far): keep them all
        self.weights = weights / weights.sum()
        chosen = self.particles[self.resampled_indices()]
        if cluster:
            estimate = cluster_estimate(chosen, np.full(len(chosen), 1.0 / len(chosen)))
            centre = 0.5 * (self.lower[2] + self.upper[2])
            estimate[2] = centre + wrap_angle(estimate[2] - centre)  # the same angle, written near the box's
            error = self.problem.error(estimate[None, :])
            self.estimate, self.estimate_error = estimate, float(error[0])
            report = self.best.report(estimate[None, :], error, evaluations=len(self.particles) + 1)
        else:
            heaviest = int(np.argmax(self.weights))
            self.estimate = self.particles[heaviest].copy()
            self.estimate_error = float(errors[heaviest])
            report = self.best.report(self.particles, errors)
        self.roughen(chosen)
        return report

    def resampled_indices(self) -> np.ndarray:
        if self.config.resample == "multinomial":
            return multinomial_indices(self.weights, self.rng)
        return low_variance_indices(self.weights, self.rng.random() / len(self.weights))

    def roughen(self, chosen: np.ndarray) -> None:
        count = len(chosen)
        spread = chosen.max(axis=0) - chosen.min(axis=0)
        sigma = np.maximum(self.config.roughening * spread * count ** (-1.0 / 3.0), self.floor)
        moved = chosen + self.rng.standard_normal(chosen.shape) * sigma
        self.particles = np.clip(moved, self.lower, self.upper)
