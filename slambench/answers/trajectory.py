"""The figures of one sequential localisation run: a stream of n scans, each with the truth pose, the method's
estimate, the truth's travelled distance and the method's cumulative CPU seconds.

An estimate is *within the thresholds* at a scan when its translation error is at most `translation_m` and its
wrapped rotation error at most `rotation_rad`; a NaN estimate (the method gave none) is never within. Each figure
of `TrackingFigures`, defined once:

- `localise_index`: the first scan i whose estimate is within the thresholds and stays within at every scan j >= i
  with travelled[j] <= travelled[i] + settle_m (to the end of the stream when fewer than settle_m metres remain).
  A single scan within the thresholds can be luck (a particle cloud sweeping over the truth, a global search
  whose best guess passes by), so localisation must last for settle_m metres of travel; metres rather than scans
  so that the figure does not depend on the scan rate. `localised` says whether such a scan exists;
  `localise_distance_m`, `localise_scans` (= index + 1, the scans consumed) and `localise_cpu_s` are the travelled
  distance, scan count and cumulative CPU seconds at it (all None when not localised).
- `success`: within the thresholds at the last scan and at every scan of the last `final_m` metres of travel
  (travelled[j] >= travelled[-1] - final_m): a run succeeds when it ends localised, and a stretch rather than the
  last scan alone, for the same reason as settle_m.
- `localised_fraction`: the fraction of the n scans at which the estimate is within the thresholds.
- `lost_events`: the times the estimate, having been within the thresholds at an earlier scan, goes out by more
  than `lost_m` metres of translation error (or becomes NaN). One loss counts once however long it lasts, and the
  estimate must come back within the thresholds before another can count; a drift between the thresholds and
  lost_m is degraded tracking, not a loss.
- `ate_m`: evo's absolute pose error, translation part, RMSE, over the scans localise_index..n-1, with no alignment
  (truth and estimate share the map's frame, so an alignment would hide a real offset). It measures how well the
  method tracks once localised; the search before localisation is what the localise_* figures measure.
- `rpe_m`: evo's relative pose error, translation part, RMSE, over every pair of consecutive scans in the same
  range (delta 1 frame). Per pair it is the norm of the translation of (truth_i^-1 truth_j)^-1 (est_i^-1 est_j):
  the error of the estimated motion between two scans, expressed in the frame the truth reaches at j; a constant
  offset in the map's frame cancels out of it, an offset in the robot's frame does not once the robot turns.
  Both are None when not localised or when fewer than 2 scans remain from localise_index; NaN when an estimate in
  that range is NaN (a figure over the estimates that remain would flatter the method).
- `travelled_m`: travelled[-1]; `scans`: n.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from slambench.geometry import wrap_angle

if TYPE_CHECKING:
    from evo.core.trajectory import PoseTrajectory3D


@dataclass(frozen=True)
class TrackingFigures:
    """The figures of one sequential run (the module docstring defines each)."""

    success: bool
    localised: bool
    localise_index: int | None
    localise_distance_m: float | None
    localise_scans: int | None
    localise_cpu_s: float | None
    localised_fraction: float
    lost_events: int
    ate_m: float | None
    rpe_m: float | None
    travelled_m: float
    scans: int


def tracking_figures(
    truth: np.ndarray,
    estimates: np.ndarray,
    travelled: np.ndarray,
    cpu_s: np.ndarray,
    translation_m: float,
    rotation_rad: float,
    *,
    settle_m: float = 1.0,
    final_m: float = 2.0,
    lost_m: float = 1.0,
) -> TrackingFigures:
    """The figures of a run of n scans: truth and estimates (n, 3), travelled and cpu_s (n,) (see the module)."""
    truth, estimates, travelled, cpu_s = _validated(truth, estimates, travelled, cpu_s)
    n = truth.shape[0]
    translation = np.hypot(estimates[:, 0] - truth[:, 0], estimates[:, 1] - truth[:, 1])
    rotation = np.abs(wrap_angle(estimates[:, 2] - truth[:, 2]))
    finite = np.all(np.isfinite(estimates), axis=1)
    within = finite & (translation <= translation_m) & (rotation <= rotation_rad)
    beyond = ~finite | (translation > lost_m)

    index = _localise_index(within, travelled, settle_m)
    final = travelled >= travelled[-1] - final_m
    success = bool(within[-1] and np.all(within[final]))

    ate_m = rpe_m = None
    if index is not None and n - index >= 2:
        if np.all(finite[index:]):
            ate_m, rpe_m = _ate_rpe(truth[index:], estimates[index:])
        else:
            ate_m = rpe_m = math.nan
    return TrackingFigures(
        success=success,
        localised=index is not None,
        localise_index=index,
        localise_distance_m=None if index is None else float(travelled[index]),
        localise_scans=None if index is None else index + 1,
        localise_cpu_s=None if index is None else float(cpu_s[index]),
        localised_fraction=float(np.mean(within)),
        lost_events=_lost_events(within, beyond),
        ate_m=ate_m,
        rpe_m=rpe_m,
        travelled_m=float(travelled[-1]),
        scans=n,
    )


def _validated(truth, estimates, travelled, cpu_s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    truth = np.asarray(truth, dtype=float)
    estimates = np.asarray(estimates, dtype=float)
    travelled = np.asarray(travelled, dtype=float)
    cpu_s = np.asarray(cpu_s, dtype=float)
    if truth.ndim != 2 or truth.shape[1] != 3:
        raise ValueError(f"truth must have shape (n, 3), got {truth.shape}")
    n = truth.shape[0]
    if n == 0:
        raise ValueError("a run needs at least one scan, got n = 0")
    if estimates.shape != (n, 3):
        raise ValueError(f"estimates must have the truth's shape {(n, 3)}, got {estimates.shape}")
    for name, values in (("travelled", travelled), ("cpu_s", cpu_s)):
        if values.shape != (n,):
            raise ValueError(f"{name} must have shape {(n,)} (one value per scan), got {values.shape}")
    if not np.all(np.isfinite(truth)):
        raise ValueError("truth must be finite")
    if not np.all(np.isfinite(travelled)) or np.any(np.diff(travelled) < 0.0):
        raise ValueError("travelled must be finite and non-decreasing (a cumulative distance)")
    return truth, estimates, travelled, cpu_s


def _localise_index(within: np.ndarray, travelled: np.ndarray, settle_m: float) -> int | None:
    """The first i within the thresholds with every scan j >= i up to travelled[i] + settle_m within too."""
    end = np.searchsorted(travelled, travelled + settle_m, side="right")  # one past the settle window of each i
    out_before = np.concatenate([[0], np.cumsum(~within)])  # out_before[k]: scans out among 0..k-1
    settled = within & (out_before[end] - out_before[np.arange(within.size)] == 0)
    found = np.flatnonzero(settled)
    return int(found[0]) if found.size else None


def _lost_events(within: np.ndarray, beyond: np.ndarray) -> int:
    """Transitions from within the thresholds to beyond lost_m, each re-armed only by a return within."""
    events, armed = 0, False
    for is_within, is_beyond in zip(within, beyond, strict=True):
        if is_within:
            armed = True
        elif armed and is_beyond:
            events, armed = events + 1, False
    return events


def _ate_rpe(truth: np.ndarray, estimates: np.ndarray) -> tuple[float, float]:
    """evo's unaligned APE and delta-1 RPE, translation part, RMSE, of estimates against truth (both (m, 3))."""
    from evo.core import metrics

    data = (_evo_trajectory(truth), _evo_trajectory(estimates))
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data(data)
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=1, delta_unit=metrics.Unit.frames, all_pairs=False)
    rpe.process_data(data)
    return (
        float(ape.get_statistic(metrics.StatisticsType.rmse)),
        float(rpe.get_statistic(metrics.StatisticsType.rmse)),
    )


def _evo_trajectory(poses: np.ndarray) -> PoseTrajectory3D:
    """SE(2) poses (m, 3) as an evo trajectory in the plane z = 0, rotated about z, stamped by scan index."""
    from evo.core.trajectory import PoseTrajectory3D

    half = poses[:, 2] / 2.0
    zeros = np.zeros(poses.shape[0])
    return PoseTrajectory3D(
        positions_xyz=np.column_stack([poses[:, 0], poses[:, 1], zeros]),
        orientations_quat_wxyz=np.column_stack([np.cos(half), zeros, zeros, np.sin(half)]),
        timestamps=np.arange(poses.shape[0], dtype=float),
    )
