"""`mcl-seq`: Monte Carlo localisation on the stream of scans, as Probabilistic Robotics and Nav2's AMCL do it.

The filter of Thrun, Burgard and Fox (Probabilistic Robotics, ch. 8) in the form Nav2's nav2_amcl runs it, with
Nav2's defaults, vectorised over the particles:

- Motion: `sample_motion_model_odometry` (Table 5.6) on the odometry's motion since the last filter update. The
  motion (dx, dy, da) in the frame of the earlier odometry pose is rot1 = atan2(dy, dx) (0 when the translation is
  under 1 cm, as AMCL's "avoid computing a bearing from two poses that are extremely near each other"), trans =
  hypot(dx, dy), rot2 = da - rot1; each particle moves by rot1 - e1, trans - e2, rot2 - e3 with e zero-mean
  Gaussians of variances alpha1 rot1^2 + alpha2 trans^2, alpha3 trans^2 + alpha4 (rot1^2 + rot2^2) and
  alpha1 rot2^2 + alpha2 trans^2. `motion_noise: nav2` (the default) is AMCL's differential model, which takes
  the rotations' noise terms as min(|rot|, |rot - pi|) so that driving backwards is as noisy as forwards; `thrun`
  takes |rot| as Table 5.6 does. They differ only where |rot1| or |rot2| exceeds pi / 2.
- Sensor: AMCL's likelihood field (mcl.py's `likelihood_field`, p = 1 + sum pz^3 over at most `max_beams` beams,
  `model_beams`), the beams' end-point distances read through `world.distances`; one evaluation counted per
  particle scored (`world.count_evaluations`).
- Gate (Nav2's update_min_d, update_min_a): the filter updates when the odometry has moved more than
  `update_min_d` (hypot of the composed motion) or turned more than `update_min_a` (its net heading change) since
  the last filter update. Nav2 tests |dx| and |dy| apart, in the odometry frame, so that its gate opens between
  0.25 and 0.35 m depending on the heading; here the distance is the frame's own. The first scan always updates
  the weights (Nav2's first laser message), without motion. While gated nothing moves (as Nav2: the particles
  wait, the motions compose, the whole composed motion is applied as one when the gate opens) and the estimate
  returned is the last filter update's composed with the odometry since (what Nav2's map -> odom transform gives).
- Weights multiply between resamplings (pf_update_sensor); every `resample_interval` filter updates (Nav2: 1)
  KLD-adaptive multinomial resampling (Fox 2003, AMCL's pf_update_resample): samples are drawn until their count
  exceeds Fox's bound for the number k of occupied bins (0.5 m x 0.5 m x 10 degrees, mcl.py's CLUSTER_CELL),
  ceil((k - 1) / (2 pf_err) (1 - 2 / (9 (k - 1)) + sqrt(2 / (9 (k - 1))) pf_z)^3) clipped to [min_particles,
  max_particles] (max_particles while k <= 1), as AMCL does, which passes Nav2's `pf_z` (0.99) as the quantile
  z itself.
- Recovery (Augmented MCL, Table 8.3, as AMCL): w_avg is the filter's expected likelihood sum_i w_i p_i (the
  weights normalised before the update: the mean of p after a resampling, Thrun's; AMCL's is that divided by the
  particle count, so that its averages also move when KLD changes the count); w_slow, w_fast follow it at rates
  alpha_slow, alpha_fast (set to w_avg at their first update, as AMCL); each resampled particle is, with
  probability max(0, 1 - w_fast / w_slow), a random pose instead, and both averages restart whenever that
  probability is positive (AMCL's "to avoid spiraling off into complete randomness"). Random poses are uniform
  over the free cells of the whole map (`world.global_box`), for tracking as well: a tracked robot can get lost
  too. AMCL's p = 1 + sum pz^3 is never below 1, so a lost filter's w_avg falls by a fraction only (2.5 to 2.0
  in the synthetic room of the tests) and, with the restart, recovery injects a few particles once and stops:
  a robot kidnapped mid-stream there is not recovered within 50 scans, with recovery on or off (without the
  restart, steady injections spoil tracking and still do not recover it). It matters little for the kidnapped
  start, whose particles already cover the map.
- Start (`init`): max_particles poses, uniform over the box's free cells (mcl.py's `free_poses`: squares of the
  map's point spacing that hold no map point, AMCL's global localisation) when the box is the kidnapped problem's
  (it covers the map's x and y extent), uniform in the box otherwise (`auto`); `free` and `box` force one.
- Estimate: AMCL's, the mean of the heaviest cluster of the resampled set (mcl.py's `cluster_estimate`;
  between resamplings, of the weighted set); its angle in [-pi, pi). Particle angles are kept in [-pi, pi), so a
  cluster heading near +-pi is split in two as AMCL's are (its estimate is then one half's mean).
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar, Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import register
from slambench.algorithms.mcl import (
    CLUSTER_CELL,
    LikelihoodFieldParams,
    cluster_estimate,
    free_poses,
    likelihood_field,
    model_beams,
    occupied_keys,
)
from slambench.algorithms.sequential import Box, SequentialAlgorithm, as_prior
from slambench.algorithms.space import Tune
from slambench.errors import SlambenchError
from slambench.geometry import compose, transform_points, wrap_angle
from slambench.search.sequence import SequenceWorld
from slambench.search.spacing import median_spacing

TINY_TRANSLATION_M = 0.01  # AMCL's differential model: rot1 = 0 below this translation


def motion_noise_terms(rot1: float, rot2: float, kind: str) -> tuple[float, float]:
    """The rotations as the noise variances read them: |rot| (Thrun), or min(|rot|, |rot - pi|) (AMCL)."""
    if kind == "thrun":
        return abs(float(wrap_angle(rot1))), abs(float(wrap_angle(rot2)))
    return tuple(  # type: ignore[return-value]
        min(abs(float(wrap_angle(rot))), abs(float(wrap_angle(rot - math.pi)))) for rot in (rot1, rot2)
    )


def sample_motion_model_odometry(
    particles: np.ndarray,
    motion: np.ndarray,
    alphas: tuple[float, float, float, float],
    rng: np.random.Generator,
    noise: str = "nav2",
) -> np.ndarray:
    """Probabilistic Robotics' Table 5.6 on every particle (n, 3): the odometry's `motion` (dx, dy, da) in the
    frame of the earlier odometry pose, noise variances from `alphas` (module docstring). Angles wrapped."""
    dx, dy, da = (float(value) for value in motion)
    trans = math.hypot(dx, dy)
    rot1 = 0.0 if trans < TINY_TRANSLATION_M else math.atan2(dy, dx)
    rot2 = float(wrap_angle(da - rot1))
    a1, a2, a3, a4 = alphas
    n1, n2 = motion_noise_terms(rot1, rot2, noise)
    sigma = np.sqrt([a1 * n1**2 + a2 * trans**2, a3 * trans**2 + a4 * (n1**2 + n2**2), a1 * n2**2 + a2 * trans**2])
    draws = rng.standard_normal((len(particles), 3)) * sigma
    rot1_hat = rot1 - draws[:, 0]
    trans_hat = trans - draws[:, 1]
    rot2_hat = rot2 - draws[:, 2]
    heading = particles[:, 2] + rot1_hat
    moved = np.empty_like(particles)
    moved[:, 0] = particles[:, 0] + trans_hat * np.cos(heading)
    moved[:, 1] = particles[:, 1] + trans_hat * np.sin(heading)
    moved[:, 2] = wrap_angle(heading + rot2_hat)
    return moved


def kld_limit(bins: np.ndarray, pf_err: float, pf_z: float, minimum: int, maximum: int) -> np.ndarray:
    """AMCL's pf_resample_limit for each count of occupied bins: Fox's bound, clipped; `maximum` for k <= 1."""
    k = np.asarray(bins, dtype=float)
    safe = np.maximum(k - 1.0, 1.0)
    b = 2.0 / (9.0 * safe)
    x = 1.0 - b + np.sqrt(b) * pf_z
    n = np.ceil(safe / (2.0 * pf_err) * x**3)
    return np.where(k <= 1.0, maximum, np.clip(n, minimum, maximum)).astype(np.int64)


def kld_count(poses: np.ndarray, pf_err: float, pf_z: float, minimum: int, maximum: int) -> int:
    """How many of `poses` (drawn in order, at least `maximum` of them) AMCL's KLD loop keeps: it adds one at a
    time and stops once its count exceeds the limit for the bins occupied so far (pf_update_resample)."""
    keys = np.floor(poses[:maximum] / CLUSTER_CELL).astype(np.int64)
    _, first = np.unique(keys, axis=0, return_index=True)
    new_bin = np.zeros(len(keys), dtype=bool)
    new_bin[first] = True
    bins = np.cumsum(new_bin)
    counts = np.arange(1, len(keys) + 1)
    stops = np.nonzero(counts > kld_limit(bins, pf_err, pf_z, minimum, maximum))[0]
    return int(stops[0] + 1) if len(stops) else len(keys)


@register("mcl-seq")
class SequentialMonteCarloLocalisation(SequentialAlgorithm):
    """AMCL's particle filter on the stream: odometry motion model, likelihood field, Nav2's gate, KLD, recovery.

    The module docstring is the full description. Defaults are Nav2's (nav2_amcl, configuring-amcl) except
    recovery, which Nav2 leaves off (alpha_slow = alpha_fast = 0.0) and this method turns on at the values ROS's
    amcl documentation suggests (0.001, 0.1: "good values"), as a kidnapped robot needs them; set both to 0 for
    Nav2's behaviour. Randomness: the rng given to `reset` only.
    """

    class Params(LikelihoodFieldParams):
        min_particles: Annotated[int, Tune(100, 2000, log=True)] = Field(
            500, ge=1, description="KLD's least particles (Nav2: 500)"
        )
        max_particles: Annotated[int, Tune(500, 10000, log=True)] = Field(
            2000, ge=1, description="KLD's most particles, and the initial set (Nav2: 2000)"
        )
        alpha1: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.2, ge=0.0, description="rotation noise from rotation (Nav2's differential model: 0.2)"
        )
        alpha2: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.2, ge=0.0, description="rotation noise from translation (Nav2: 0.2)"
        )
        alpha3: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.2, ge=0.0, description="translation noise from translation (Nav2: 0.2)"
        )
        alpha4: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.2, ge=0.0, description="translation noise from rotation (Nav2: 0.2)"
        )
        motion_noise: Literal["nav2", "thrun"] = Field(
            "nav2", description="rotations' noise terms: AMCL's min(|rot|, |rot - pi|), or Table 5.6's |rot|"
        )
        update_min_d: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.25, ge=0.0, description="filter update after this much translation, metres (Nav2: 0.25)"
        )
        update_min_a: Annotated[float, Tune(0.0, 1.0)] = Field(
            0.2, ge=0.0, description="... or this much rotation, radians (Nav2: 0.2)"
        )
        resample_interval: int = Field(1, ge=1, description="filter updates between resamplings (Nav2: 1)")
        pf_err: Annotated[float, Tune(0.005, 0.2, log=True)] = Field(
            0.05, gt=0.0, description="KLD's error bound (Nav2: 0.05; ROS amcl's kld_err: 0.01)"
        )
        pf_z: float = Field(0.99, gt=0.0, description="KLD's quantile z, used as given, as AMCL does (Nav2: 0.99)")
        alpha_slow: Annotated[float, Tune(0.0, 0.01)] = Field(
            0.001, ge=0.0, description="recovery's slow average rate (Nav2: 0.0 = off; ROS amcl docs: 0.001)"
        )
        alpha_fast: Annotated[float, Tune(0.0, 0.5)] = Field(
            0.1, ge=0.0, description="recovery's fast average rate (Nav2: 0.0 = off; ROS amcl docs: 0.1)"
        )
        init: Literal["auto", "free", "box"] = Field(
            "auto", description="start over the box's free cells (auto: when the box covers the map), or the box"
        )

    version = "1"  # bump when a run with the same parameters and seed could change
    reproducible: ClassVar[bool] = True

    def reset(self, world: SequenceWorld, box: Box, rng: np.random.Generator) -> None:
        config = self.config
        self.world, self.rng = world, rng
        prior = as_prior(box)
        self.lower, self.upper = prior.lower.copy(), prior.upper.copy()
        self.cell = median_spacing(world.map_points)
        self.occupied = occupied_keys(world.map_points, self.cell)
        self.maximum = config.max_particles
        self.minimum = min(config.min_particles, config.max_particles)
        self.alphas = (config.alpha1, config.alpha2, config.alpha3, config.alpha4)
        init = config.init
        if init == "auto":
            init = "free" if self.covers_the_map() else "box"
        if init == "free":
            self.particles = self.free(self.lower, self.upper, self.maximum, "the box")
        else:
            self.particles = self.lower + rng.random((self.maximum, 3)) * (self.upper - self.lower)
        self.particles[:, 2] = wrap_angle(self.particles[:, 2])
        self.weights = np.full(self.maximum, 1.0 / self.maximum)
        self.w_slow = self.w_fast = 0.0
        self.pending = np.zeros(3)  # the odometry's motion since the last filter update, composed
        self.started = False
        self.filter_updates = 0
        self.resampled_counts: list[int] = []
        self.estimate = prior.estimate  # before the first update only: the particles are uniform over the box

    def covers_the_map(self) -> bool:
        """Whether the box spans the map's x and y extent (the kidnapped problem's box)."""
        low, high = self.world.global_box
        return bool(np.all(self.lower[:2] <= low[:2] + 1e-9) and np.all(self.upper[:2] >= high[:2] - 1e-9))

    def free(self, lower: np.ndarray, upper: np.ndarray, count: int, where: str) -> np.ndarray:
        poses = free_poses(self.rng, lower, upper, count, self.occupied, self.cell)
        if poses is None:
            raise SlambenchError(f"mcl-seq: no free cell of the map's grid in {where} (cell {self.cell:g} m)")
        return poses

    def update(self, scan: np.ndarray, odometry_delta: np.ndarray) -> np.ndarray:
        config = self.config
        self.pending = compose(self.pending, np.asarray(odometry_delta, dtype=float))
        moved = math.hypot(self.pending[0], self.pending[1]) > config.update_min_d
        turned = abs(float(self.pending[2])) > config.update_min_a
        if self.started and not (moved or turned):
            return compose(self.estimate, self.pending)  # gated: the last estimate carried by the odometry
        if self.started:
            self.particles = sample_motion_model_odometry(
                self.particles, self.pending, self.alphas, self.rng, config.motion_noise
            )
        self.started = True
        self.pending = np.zeros(3)
        self.sense(np.asarray(scan, dtype=float))
        self.filter_updates += 1
        if self.filter_updates % config.resample_interval == 0:
            self.resample()  # the estimate below is then the resampled set's (equal weights), as AMCL's
        estimate = cluster_estimate(self.particles, self.weights)
        estimate[2] = wrap_angle(estimate[2])
        self.estimate = estimate
        return estimate.copy()

    def sense(self, scan: np.ndarray) -> None:
        """The likelihood field's update of the weights and of the recovery's averages (pf_update_sensor)."""
        config = self.config
        count = len(self.particles)
        beams = model_beams(scan, config.max_beams, config.max_range) if len(scan) else np.zeros((0, 2))
        self.world.count_evaluations(count)  # one per particle scored, as mcl counts its sensor updates
        if len(beams) == 0:
            likelihoods = np.ones(count)  # nothing seen: amcl's p = 1 for every particle
        else:
            world_points = transform_points(self.particles, beams)
            distances = self.world.distances(world_points.reshape(-1, 2)).reshape(count, -1)
            likelihoods = likelihood_field(
                distances, config.z_hit, config.z_rand, config.sigma_hit, config.likelihood_max_dist, config.max_range
            )
        weights = self.weights * likelihoods
        total = float(weights.sum())
        if not (np.isfinite(total) and total > 0.0):
            self.weights = np.full(count, 1.0 / count)  # AMCL's zero total: equal weights, averages untouched
            return
        w_avg = total / float(self.weights.sum())  # sum_i w_i p_i over normalised prior weights
        self.weights = weights / total
        self.w_slow = w_avg if self.w_slow == 0.0 else self.w_slow + config.alpha_slow * (w_avg - self.w_slow)
        self.w_fast = w_avg if self.w_fast == 0.0 else self.w_fast + config.alpha_fast * (w_avg - self.w_fast)

    def resample(self) -> None:
        """AMCL's KLD-adaptive multinomial resampling with random particles at rate 1 - w_fast / w_slow."""
        config, rng = self.config, self.rng
        w_diff = max(0.0, 1.0 - self.w_fast / self.w_slow) if self.w_slow > 0.0 else 0.0
        random = rng.random(self.maximum) < w_diff
        cumulative = np.cumsum(self.weights)
        drawn = np.searchsorted(cumulative, rng.random(self.maximum) * cumulative[-1], side="right")
        candidates = self.particles[np.minimum(drawn, len(self.particles) - 1)]
        injected = int(random.sum())
        if injected:
            low, high = self.world.global_box
            candidates[random] = self.free(low, high, injected, "the map")
            candidates[random, 2] = wrap_angle(candidates[random, 2])
        if w_diff > 0.0:
            self.w_slow = self.w_fast = 0.0  # AMCL: the averages restart whenever it injects at a positive rate
        count = kld_count(candidates, config.pf_err, config.pf_z, self.minimum, self.maximum)
        self.particles = candidates[:count].copy()
        self.weights = np.full(count, 1.0 / count)
        self.resampled_counts.append(count)

    def candidates(self) -> np.ndarray | None:
        return self.particles.copy()
