"""OpenKarto's correlative scan matcher (the one slam_toolbox uses), run through the `karto_scanmatcher` binding.

Karto matches a range scan against a list of localised reference range scans: it rasterises the references'
points seen from the query's pose into a correlation grid (each hit smeared by a Gaussian), then searches a
window around the query's pose, coarse (every second cell, the coarse angle step) then fine (every cell, the
fine angle step, around the coarse optimum), and returns the pose of best response, the response and its
covariance. A zero coarse response widens the angle window by 20 degrees, up to three times (response expansion).

What the method gives it, since a problem holds map points and scan points, not laser readings:
- the query: the scan points' ranges and bearings on the laser's beams: the scan's own lattice when its
  bearings sit on one (a real laser's: the median gap, every point within 1 mm of its beam), else beams
  `beam_deg` apart (0.25 degrees: a point moves by at most 2.2 cm at 10 m), the nearest point where two share
  a beam; empty beams read 0, below the minimum range (Karto's cost grows with the beams, empty ones included);
- the references (`reference`): on a map cut from a log, the log's own scans the map was made of (`log`:
  the other passes' scans, each at its laser's position, its points within the map's area), those whose
  laser stood within the range threshold of the window's centre; on any other map (`map`; `auto`, the
  default, takes `log` where it can), per window, virtual scans synthesised from the map: from the window's
  centre and its four translation corners (heading 0, a full turn), the map points within range that are
  visible, ray-cast against discs of the map's half point spacing on beams 0.25 degrees apart (a point is
  seen when within one spacing of the nearest disc on a beam it covers). Either way each reference point is
  a reading on its own beam of a full turn 10^-4 rad apart around its viewpoint (placed to within 0.5 mm at
  10 m); Karto then keeps those facing the window's centre. On a log map both give the same match
  (tests/algorithms/test_karto.py).
- the window: the local problem's prior (`problem.prior`: its estimate, the box's centre, drawn away from the
  truth; its half-widths: `search_size_m` = twice the larger half
  width, `search_angle_offset_deg` = the angle half-width), one match; the global problem's box tiled with
  such windows (the local box's size: 0.6 m, +-30 degrees; centres on a grid spaced by the window, position
  by position), one match per window, matched `batch` windows per step.

Counting: one evaluation of E (Problem.error) at each match's pose; the answer is the match of lowest E so far.
Karto's own scores (the correlation responses over the window's poses: 31 coarse angles x 31^2 coarse
positions + 11 fine angles x 3^2 fine positions = 29,890 per local match with the defaults, more after a
response expansion) are not E and are not counted: `responses` counts them (without expansions), `response`
and `covariance` are the last match's. Deterministic: the rng is not used.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from pydantic import Field

from slambench.algorithms.base import Algorithm, AlgorithmParams, StepReport, register
from slambench.algorithms.extras import import_extra
from slambench.geometry import wrap_angle
from slambench.search.prior import refuse_truth_centred
from slambench.search.problem import LOCAL_HALF_WIDTH, Problem
from slambench.search.spacing import median_spacing

LATTICE_TOLERANCE_M = 1e-3  # a scan whose bearings sit on a lattice to within this (at their range) keeps it
REFERENCE_BEAM_RAD = math.radians(0.25)  # the virtual scans' ray-casting beams
REFERENCE_FINE_RAD = 1e-4  # the virtual scans' readings: each visible point on its own beam (0.5 mm at 10 m)
MIN_RANGE = 1e-3  # readings below it are empty beams (Karto drops them)


def import_karto() -> Any:
    return import_extra("karto_scanmatcher", "karto method")


def beam_lattice(ranges: np.ndarray, bearings: np.ndarray, fallback: float) -> tuple[float, float]:
    """(first bearing, spacing) of the laser's beams: the scan's own lattice when its bearings sit on one (the
    median gap between sorted bearings, every point within LATTICE_TOLERANCE_M of its beam), else `fallback`."""
    order = np.sort(bearings)
    gaps = np.diff(order)
    gaps = gaps[gaps > 1e-9]
    if len(gaps):
        spacing = float(np.median(gaps))
        offsets = (bearings - order[0]) / spacing
        if float(np.max(np.abs(offsets - np.rint(offsets)) * spacing * ranges)) <= LATTICE_TOLERANCE_M:
            return float(order[0]), spacing
    return float(order[0]) if len(order) else -math.pi, fallback


def beam_readings(ranges: np.ndarray, bearings: np.ndarray, first: float, spacing: float) -> np.ndarray:
    """Readings on beams `spacing` apart from `first` up to the last bearing, each (range, bearing) on its
    nearest beam (the nearest range where two share one), the other beams 0 (empty)."""
    beams = np.rint((bearings - first) / spacing).astype(np.int64)
    count = int(beams.max(initial=0)) + 1
    readings = np.full(count, np.inf)
    np.minimum.at(readings, beams, ranges)
    readings[~np.isfinite(readings)] = 0.0
    return readings


def visible_points(points: np.ndarray, viewpoint: np.ndarray, spacing: float, max_range: float) -> np.ndarray:
    """The map points a laser at `viewpoint` sees within max_range, the points being discs of radius spacing/2."""
    relative = points - viewpoint
    ranges = np.hypot(relative[:, 0], relative[:, 1])
    near = (ranges > MIN_RANGE) & (ranges < max_range)
    relative, ranges = relative[near], ranges[near]
    if len(ranges) == 0:
        return relative
    bearings = np.arctan2(relative[:, 1], relative[:, 0]) + math.pi
    half = np.arctan2(0.5 * spacing, ranges)
    first = np.ceil((bearings - half) / REFERENCE_BEAM_RAD).astype(np.int64)
    last = np.floor((bearings + half) / REFERENCE_BEAM_RAD).astype(np.int64)
    lone = last < first  # narrower than a beam: its nearest beam
    first[lone] = last[lone] = np.rint(bearings[lone] / REFERENCE_BEAM_RAD).astype(np.int64)
    spans = last - first + 1
    owner = np.repeat(np.arange(len(ranges)), spans)
    beams = first[owner] + np.arange(len(owner)) - np.repeat(np.cumsum(spans) - spans, spans)
    count = math.ceil(2.0 * math.pi / REFERENCE_BEAM_RAD)
    beams %= count
    nearest = np.full(count, np.inf)
    np.minimum.at(nearest, beams, ranges[owner])
    seen = np.zeros(len(ranges), dtype=bool)
    seen[owner[ranges[owner] <= nearest[beams] + spacing]] = True
    return relative[seen] + viewpoint


@register("karto")
class Karto(Algorithm):
    """OpenKarto's scan matcher; parameters are the library's (ScanMatcherConfig's defaults) unless noted."""

    class Params(AlgorithmParams):
        search_size_m: float | None = Field(
            None, gt=0.0, description="the window's side (default: the local box's; the library's: 0.3 m)"
        )
        search_angle_offset_deg: float | None = Field(
            None, gt=0.0, le=180.0, description="the window's angle half-width (default: the box's; library: 20)"
        )
        resolution_m: float = Field(0.01, gt=0.0, le=1.0, description="the correlation grid's cell")
        smear_deviation_m: float = Field(0.03, ge=0.0, description="the hits' Gaussian smear")
        range_threshold_m: float | None = Field(
            None, gt=0.0, description="readings beyond it are dropped (default: the scan's reach; the library's: 40)"
        )
        coarse_angle_resolution_deg: float = Field(2.0, gt=0.0, description="the coarse search's angle step")
        fine_search_angle_resolution_deg: float = Field(0.2, gt=0.0, description="the fine search's angle step")
        distance_variance_penalty: float = Field(0.5, gt=0.0)
        angle_variance_penalty_deg: float = Field(20.0, gt=0.0)
        minimum_distance_penalty: float = Field(1.0, ge=0.0, le=1.0)
        minimum_angle_penalty: float = Field(0.9, ge=0.0, le=1.0)
        use_response_expansion: bool = True
        penalize: bool = Field(True, description="Karto's penalty for distance and angle from the window's centre")
        refine: bool = Field(True, description="the fine search after the coarse one")
        beam_deg: float = Field(
            0.25, gt=0.0, le=5.0, description="the query's beam spacing when its bearings are on no lattice"
        )
        batch: int | None = Field(
            None, ge=1, description="global windows matched per step (default: the population; 1 under a time budget)"
        )
        reference: Literal["auto", "log", "map"] = Field(
            "auto", description="the log's own scans (log), scans synthesised from the map (map), log where it can"
        )

    version = "2"  # bump when a run with the same parameters and seed could change
    deterministic = True
    population_method = False  # one match per window, not a population
    takes_estimate = True  # the local window is centred on the prior's estimate
    long_steps = True  # a step is `batch` whole matches

    def __init__(self, **params: Any) -> None:
        super().__init__(**params)
        self.karto = import_karto()  # refused here, so that a grid naming it without the extra fails at load

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        del rng  # deterministic
        config = self.config
        karto = self.karto
        self.problem = problem
        self.budget = budget
        # Under a time budget alone (no evaluation budget) one match a step, so that the run stops within a match
        # (0.05 to 0.6 s) of its budget rather than a population of them.
        self.batch = config.batch or (population if budget is not None else 1)
        lower, upper = np.asarray(problem.lower, dtype=float), np.asarray(problem.upper, dtype=float)
        if problem.kind != "global":
            refuse_truth_centred(problem.prior, "karto", problem.name)
        scan = np.asarray(problem.scan_points, dtype=float)
        ranges = np.hypot(scan[:, 0], scan[:, 1])
        reach = float(max(np.ceil(ranges.max(initial=0.0)), 1.0))
        self.range_threshold = config.range_threshold_m or reach + 1.0  # past the farthest reading
        half = LOCAL_HALF_WIDTH if problem.kind == "global" else problem.prior.spread
        size = config.search_size_m or 2.0 * float(max(half[0], half[1]))
        angle_offset = math.radians(config.search_angle_offset_deg) if config.search_angle_offset_deg else half[2]
        resolution = config.resolution_m
        size = resolution * max(2, round(size / (2.0 * resolution))) * 2  # an even number of cells: Karto's assert
        self.size, self.angle_offset = size, float(angle_offset)
        self.windows = self._windows(lower, upper, problem.kind, problem.prior.estimate)
        coarse = math.radians(config.coarse_angle_resolution_deg)
        fine = math.radians(config.fine_search_angle_resolution_deg)
        coarse_side = round(size / (2.0 * resolution)) + 1  # Karto's coarse search: every second cell
        self.responses_per_match = (round(2.0 * self.angle_offset / coarse) + 1) * coarse_side**2 + (
            (round(coarse / fine) + 1) * 9 if config.refine else 0
        )
        matcher = karto.ScanMatcherConfig()
        matcher.search_size = size
        matcher.resolution = resolution
        matcher.smear_deviation = config.smear_deviation_m
        matcher.range_threshold = self.range_threshold
        matcher.coarse_angle_resolution = math.radians(config.coarse_angle_resolution_deg)
        matcher.coarse_search_angle_offset = self.angle_offset
        matcher.fine_search_angle_resolution = math.radians(config.fine_search_angle_resolution_deg)
        matcher.distance_variance_penalty = config.distance_variance_penalty
        matcher.angle_variance_penalty = math.radians(config.angle_variance_penalty_deg)
        matcher.minimum_distance_penalty = config.minimum_distance_penalty
        matcher.minimum_angle_penalty = config.minimum_angle_penalty
        matcher.use_response_expansion = config.use_response_expansion
        self.wrapper = karto.Wrapper(matcher)
        bearings = np.arctan2(scan[:, 1], scan[:, 0])
        first, spacing = beam_lattice(ranges, bearings, math.radians(config.beam_deg))
        self.beam_spacing = spacing
        self.query = self._scan(beam_readings(ranges, bearings, first, spacing), first, spacing, np.zeros(2))
        self.spacing = median_spacing(problem.map_points)
        self._references: tuple[tuple[float, float], list[Any]] | None = None
        if config.reference == "log" and problem.reference_scans is None:
            raise ValueError("reference: log needs a map cut from a log (this map has no scans of its own)")
        self.log_scans = self._log_scans(problem) if config.reference != "map" else None
        self.next_window = 0
        self.evaluations = 0
        self.matches = 0
        self.responses = 0
        self.response = math.nan
        self.covariance = np.full((3, 3), math.nan)
        self.best_error = math.inf
        self.best_pose = problem.prior.estimate
        self.finished = False

    def _windows(self, lower: np.ndarray, upper: np.ndarray, kind: str, estimate: np.ndarray) -> np.ndarray:
        """(n, 3) window centres: the prior's estimate (local), or a grid over the box, position by position."""
        if kind != "global":
            return np.asarray(estimate, dtype=float)[None, :]

        def axis(d: int, spacing: float) -> np.ndarray:
            count = max(1, math.ceil((upper[d] - lower[d]) / spacing - 1e-9))
            return lower[d] + (np.arange(count) + 0.5) * (upper[d] - lower[d]) / count

        xs, ys, alphas = axis(0, self.size), axis(1, self.size), axis(2, 2.0 * self.angle_offset)
        x, y, alpha = np.meshgrid(xs, ys, alphas, indexing="ij")
        return np.column_stack([x.ravel(), y.ravel(), alpha.ravel()])

    def _scan(self, readings: np.ndarray, first: float, spacing: float, viewpoint: np.ndarray) -> Any:
        """A LocalizedRangeScan of `readings` (beams `spacing` apart from `first`) at `viewpoint`, heading 0."""
        last = first + (len(readings) - 1) * spacing
        laser = self.karto.LaserScanConfig(
            first, last, spacing, MIN_RANGE, self.range_threshold, self.range_threshold, "laser"
        )
        pose = self.karto.Pose2(float(viewpoint[0]), float(viewpoint[1]), 0.0)
        return self.karto.LocalizedRangeScan(laser, readings.tolist(), pose, pose, 0, 0.0)

    def _reference(self, points: np.ndarray, viewpoint: np.ndarray) -> Any:
        relative = points - viewpoint
        bearings = np.arctan2(relative[:, 1], relative[:, 0])
        readings = beam_readings(np.hypot(relative[:, 0], relative[:, 1]), bearings, -math.pi, REFERENCE_FINE_RAD)
        return self._scan(readings, -math.pi, REFERENCE_FINE_RAD, viewpoint)

    def _log_scans(self, problem: Problem) -> tuple[np.ndarray, list[Any]] | None:
        """The log's own scans as Karto's reference scans, with their viewpoints; None on a map without them."""
        scans = problem.reference_scans
        if scans is None:
            return None
        viewpoints = np.asarray(scans.viewpoints, dtype=float)
        references = [
            self._reference(points, viewpoint)
            for points, viewpoint in zip(scans.scan_points(), viewpoints, strict=True)
        ]
        return viewpoints, references

    def references(self, centre: np.ndarray) -> list[Any]:
        """The reference scans of a window's position (kept while the next windows share it)."""
        key = (float(centre[0]), float(centre[1]))
        if self._references is not None and self._references[0] == key:
            return self._references[1]
        if self.log_scans is not None:
            viewpoints, scans = self.log_scans
            near = np.hypot(*(viewpoints - centre[:2]).T) <= self.range_threshold
            if near.any():  # else no scan of the log saw the window: the map's virtual scans below
                self._references = (key, [scan for scan, keep in zip(scans, near, strict=True) if keep])
                return self._references[1]
        half = 0.5 * self.size
        views = [centre[:2]] + [centre[:2] + np.array([sx * half, sy * half]) for sx in (-1, 1) for sy in (-1, 1)]
        points = self.problem.map_points
        scans = [
            self._reference(visible_points(points, view, self.spacing, self.range_threshold), view) for view in views
        ]
        self._references = (key, scans)
        return scans

    def match(self, centre: np.ndarray) -> np.ndarray:
        """Karto's pose for the query in the window around `centre`, its heading near the centre's."""
        references = self.references(centre)
        self.query.corrected_pose = self.karto.Pose2(*(float(v) for v in centre))
        result = self.wrapper.match_scan(self.query, references, self.config.penalize, self.config.refine)
        self.matches += 1
        self.responses += self.responses_per_match
        self.response = float(result.response)
        self.covariance = np.asarray(result.covariance, dtype=float)
        pose = result.best_pose
        return np.array([pose.x, pose.y, centre[2] + float(wrap_angle(pose.yaw - centre[2]))])

    def step(self) -> StepReport:
        count = min(self.batch, len(self.windows) - self.next_window)
        if self.budget is not None:
            count = min(count, max(1, self.budget - self.evaluations))
        poses = np.array([self.match(centre) for centre in self.windows[self.next_window : self.next_window + count]])
        self.next_window += count
        errors = self.problem.error(poses)
        self.evaluations += count
        best = int(np.argmin(errors))
        if errors[best] < self.best_error:
            self.best_error, self.best_pose = float(errors[best]), poses[best].copy()
        if self.next_window >= len(self.windows):
            self.finished = True
        return StepReport(
            best_error=float(errors[best]),
            mean_error=float(np.mean(errors)),
            best_so_far_error=self.best_error,
            best_so_far_pose=self.best_pose.copy(),
            evaluations=self.evaluations,
        )
