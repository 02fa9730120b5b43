"""Monte Carlo localisation from one scan: AMCL's global localisation (Thrun, Burgard and Fox, Probabilistic
Robotics, ch. 8; the likelihood field model of section 6.4, as ROS's and Nav2's amcl compute it), with Nav2's
defaults, low-variance resampling and roughening (the robot does not move, so resampling alone would collapse
the set). The rows report E of the particles, as every method does; amcl's own estimate is kept beside them.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.tracking import BestSoFar
from slambench.geometry import transform_points
from slambench.search.problem import Problem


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


@register("mcl")
class MonteCarloLocalisation(Algorithm):
    """AMCL's global localisation from one scan, one sensor update per generation.

    - Start: `population` particles uniform in the search box (amcl's `global_localization` spreads them over
      the map's free space; the box is what the benchmark knows of it).
    - One generation = one sensor update: every particle is scored by the likelihood field model on at most
      `max_beams` of the scan's points (amcl's subsampling: every ((m - 1) // (max_beams - 1))-th point). Per
      beam, d is the distance of its end point to the nearest map point (capped at `likelihood_max_dist`), and
      pz = z_hit exp(-d^2 / (2 sigma_hit^2)) + z_rand / max_range. amcl combines the beams by its ad hoc
      p = 1 + sum pz^3 (`combine: amcl`, the default, as Nav2 runs it); `combine: product` is the textbook
      prod pz (computed in logs). With amcl's resample_interval 1 the weights are those of the last update.
    - Then low-variance resampling (Thrun's Table 4.4, `low_variance_indices`) and, since the robot does not
      move and amcl's motion noise is zero without motion, roughening (Gordon, Salmond and Smith 1993, section
      4.3 of Probabilistic Robotics): each resampled particle gets Gaussian noise of standard deviation
      K E_j N^(-1/3) in dimension j, E_j the range of the resampled set in j, N the particles, K = `roughening`
      (0.2, Gordon's); never less than `min_sigma_m` / `min_sigma_deg`, so that a set collapsed to copies of
      one particle still explores around it. Roughened particles are clipped to the box.

    Nav2's defaults (configuring-amcl): z_hit 0.5, z_rand 0.5, sigma_hit 0.2 m, laser_likelihood_max_dist
    2.0 m, laser_max_range 100 m, max_beams 60. The particle count is the grid's population (Nav2 runs 500 to
    2000).

    Evaluations: one per particle scored (its grid lookups, like bnb's bounds). Each scored particle's E (the
    run's objective, `Problem.error`) is what the rows report: the generation's best and mean over the
    particles, and the best so far, the lowest-E particle scored so far (what every method reports). amcl's
    own estimate, the particle of the largest weight at the last update, is `estimate` (with `estimate_error`,
    its E). The distances of the sensor model come from the same objective (`Problem.map_distances`).
    """

    class Params(AlgorithmParams):
        z_hit: float = Field(0.5, ge=0.0, description="weight of the hit Gaussian (Nav2: 0.5)")
        z_rand: float = Field(0.5, ge=0.0, description="weight of random measurements (Nav2: 0.5)")
        sigma_hit: float = Field(0.2, gt=0.0, description="the hit Gaussian's deviation, metres (Nav2: 0.2)")
        likelihood_max_dist: float = Field(2.0, gt=0.0, description="distances capped here, metres (Nav2: 2.0)")
        max_range: float = Field(100.0, gt=0.0, description="the laser's maximum range, metres (Nav2: 100)")
        max_beams: int = Field(60, ge=2, description="beams read per particle (Nav2: 60)")
        combine: Literal["amcl", "product"] = "amcl"
        roughening: float = Field(0.2, ge=0.0, description="Gordon's K: sigma_j = K range_j N^(-1/3)")
        min_sigma_m: float = Field(0.005, ge=0.0, description="the roughening's least deviation, metres")
        min_sigma_deg: float = Field(0.1, ge=0.0, description="the roughening's least deviation, degrees")

    version = "1"  # bump when a run with the same parameters and seed could change
    stays_in_box = True  # uniform in the box, roughened particles clipped to it

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.problem = problem
        self.rng = rng
        self.lower = np.asarray(problem.lower, dtype=float)
        self.upper = np.asarray(problem.upper, dtype=float)
        self.particles = self.lower + rng.random((population, 3)) * (self.upper - self.lower)
        scan = np.asarray(problem.scan_points, dtype=float)
        beams = scan[beam_indices(len(scan), self.config.max_beams)]
        self.beams = beams[np.hypot(beams[:, 0], beams[:, 1]) < self.config.max_range]  # amcl skips max-range
        self.floor = np.array(
            [self.config.min_sigma_m, self.config.min_sigma_m, math.radians(self.config.min_sigma_deg)]
        )
        self.best = BestSoFar()
        self.weights = np.full(population, 1.0 / population)
        self.estimate = self.particles[0].copy()
        self.estimate_error = math.inf

    def likelihoods(self, poses: np.ndarray) -> np.ndarray:
        """The likelihood field model's weight of each pose (amcl's p, or the product of the pz), unnormalised."""
        config = self.config
        world = transform_points(poses, self.beams)
        distances = self.problem.map_distances(world).reshape(len(poses), -1)
        distances = np.minimum(distances, config.likelihood_max_dist)
        pz = (
            config.z_hit * np.exp(-np.square(distances) / (2.0 * config.sigma_hit**2))
            + config.z_rand / config.max_range
        )
        if config.combine == "amcl":
            return 1.0 + np.sum(pz**3, axis=1)
        logs = np.sum(np.log(pz), axis=1)  # pz > 0 when z_rand > 0; a zero weight everywhere is handled below
        return np.exp(logs - logs.max())

    def step(self) -> StepReport:
        errors = self.problem.error(self.particles)  # one evaluation per particle scored
        weights = self.likelihoods(self.particles)
        if not np.isfinite(weights).all() or weights.sum() <= 0.0:
            weights = np.ones_like(weights)  # no information (z_rand = 0 and every beam far): keep them all
        self.weights = weights / weights.sum()
        heaviest = int(np.argmax(self.weights))
        self.estimate = self.particles[heaviest].copy()
        self.estimate_error = float(errors[heaviest])
        report = self.best.report(self.particles, errors)
        self.resample_and_roughen()
        return report

    def resample_and_roughen(self) -> None:
        count = len(self.particles)
        chosen = self.particles[low_variance_indices(self.weights, self.rng.random() / count)]
        spread = chosen.max(axis=0) - chosen.min(axis=0)
        sigma = np.maximum(self.config.roughening * spread * count ** (-1.0 / 3.0), self.floor)
        moved = chosen + self.rng.standard_normal(chosen.shape) * sigma
        self.particles = np.clip(moved, self.lower, self.upper)
