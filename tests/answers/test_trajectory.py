"""tracking_figures: the figures of one sequential run (localisation, success, losses, ATE and RPE through evo)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slambench.answers.trajectory import TrackingFigures, tracking_figures

TRANSLATION_M, ROTATION_RAD = 0.2, 0.1
N = 20  # scans of the straight line, 0.5 m apart: 9.5 m


def _line():
    """Truth along the x axis at 0.5 m spacing, its travelled distance and a CPU clock (0.01 s + 0.1 s a scan)."""
    truth = np.zeros((N, 3))
    truth[:, 0] = 0.5 * np.arange(N)
    travelled = 0.5 * np.arange(N)
    cpu_s = 0.01 + 0.1 * np.arange(N)
    return truth, travelled, cpu_s


def _estimates(truth, offsets_m):
    """The truth shifted by offsets_m[i] metres in y (0.05 m is within the thresholds, 2 m out)."""
    estimates = truth.copy()
    estimates[:, 1] += offsets_m
    return estimates


def _figures(estimates, **kwargs) -> TrackingFigures:
    truth, travelled, cpu_s = _line()
    return tracking_figures(truth, estimates, travelled, cpu_s, TRANSLATION_M, ROTATION_RAD, **kwargs)


def _se2(poses):
    """SE(2) poses (m, 3) as 3x3 homogeneous matrices (m, 3, 3)."""
    c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    matrices = np.zeros((poses.shape[0], 3, 3))
    matrices[:, 0, 0], matrices[:, 0, 1], matrices[:, 0, 2] = c, -s, poses[:, 0]
    matrices[:, 1, 0], matrices[:, 1, 1], matrices[:, 1, 2] = s, c, poses[:, 1]
    matrices[:, 2, 2] = 1.0
    return matrices


def _hand_ate_rpe(truth, estimates):
    """ATE = RMS translation error; RPE = RMS of |translation of (Q_i^-1 Q_i+1)^-1 (P_i^-1 P_i+1)|, in numpy."""
    ate = math.sqrt(np.mean(np.sum((estimates[:, :2] - truth[:, :2]) ** 2, axis=1)))
    q, p = _se2(truth), _se2(estimates)
    errors = []
    for i in range(truth.shape[0] - 1):
        q_rel = np.linalg.inv(q[i]) @ q[i + 1]
        p_rel = np.linalg.inv(p[i]) @ p[i + 1]
        errors.append(np.linalg.norm((np.linalg.inv(q_rel) @ p_rel)[:2, 2]))
    return ate, math.sqrt(np.mean(np.square(errors)))


def _evo_ate_rpe(truth, estimates):
    """evo's own unaligned APE and delta-1 RPE (translation part, RMSE), built from SE(3) matrices."""
    from evo.core import metrics
    from evo.core.trajectory import PoseTrajectory3D

    def trajectory(poses):
        matrices = []
        for x, y, alpha in poses:
            matrix = np.eye(4)
            matrix[:2, :2] = [[math.cos(alpha), -math.sin(alpha)], [math.sin(alpha), math.cos(alpha)]]
            matrix[:2, 3] = x, y
            matrices.append(matrix)
        return PoseTrajectory3D(poses_se3=matrices, timestamps=10.0 + 0.25 * np.arange(len(matrices)))

    data = (trajectory(truth), trajectory(estimates))
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data(data)
    rpe = metrics.RPE(metrics.PoseRelation.translation_part, delta=1, delta_unit=metrics.Unit.frames)
    rpe.process_data(data)
    return ape.get_statistic(metrics.StatisticsType.rmse), rpe.get_statistic(metrics.StatisticsType.rmse)


def _turning(n=30, step_rad=0.2):
    """Truth on a circle of radius 2 m, heading along it (turning step_rad a scan), and its travelled distance."""
    theta = step_rad * np.arange(n)
    truth = np.column_stack([2.0 * np.sin(theta), 2.0 * (1.0 - np.cos(theta)), theta])
    steps = np.hypot(np.diff(truth[:, 0]), np.diff(truth[:, 1]))
    return truth, np.concatenate([[0.0], np.cumsum(steps)]), 0.1 * np.arange(1, n + 1)


def test_wrong_for_five_scans_then_within_localises_at_scan_five():
    truth, travelled, cpu_s = _line()
    offsets = np.where(np.arange(N) < 5, 2.0, 0.05)
    figures = _figures(_estimates(truth, offsets))
    assert figures.localised and figures.localise_index == 5
    assert figures.localise_distance_m == 2.5 and figures.localise_scans == 6
    assert figures.localise_cpu_s == cpu_s[5]
    assert figures.localised_fraction == 15 / 20
    assert figures.success and figures.lost_events == 0  # out at the start is not a loss: never within before
    assert figures.travelled_m == 9.5 and figures.scans == 20
    assert figures.ate_m == pytest.approx(0.05, abs=1e-12) and figures.rpe_m == pytest.approx(0.0, abs=1e-12)


def test_a_loss_in_the_middle_counts_once_and_the_run_still_succeeds():
    truth, _, _ = _line()
    offsets = np.where(np.arange(N) < 5, 2.0, 0.05)
    offsets[12:14] = 1.5  # out by more than lost_m for two scans, back within from scan 14
    figures = _figures(_estimates(truth, offsets))
    assert figures.localise_index == 5  # scans 5..7 (2.5 m .. 3.5 m) are within: settled
    assert figures.lost_events == 1
    assert figures.localised_fraction == (20 - 5 - 2) / 20
    assert figures.success  # scans 15..19 (the last 2 m: 7.5 m .. 9.5 m) are within


def test_losses_need_a_return_within_and_a_drift_short_of_lost_m_is_none():
    truth, _, _ = _line()
    offsets = np.full(N, 0.05)
    offsets[4:6] = 1.5  # a loss
    offsets[6] = 0.5  # out of the thresholds, not beyond lost_m: re-arms nothing, counts nothing
    offsets[7] = 1.5  # still lost since scan 4 (never came back within): no second loss
    offsets[10] = 0.5  # a drift, not a loss
    offsets[12] = 3.0  # the second loss
    figures = _figures(_estimates(truth, offsets))
    assert figures.lost_events == 2
    assert figures.localise_index == 0


def test_out_within_the_last_two_metres_is_a_failure():
    truth, _, _ = _line()
    offsets = np.where(np.arange(N) < 5, 2.0, 0.05)
    offsets[16] = 0.5  # travelled 8.0 m >= 9.5 - 2.0: inside the final stretch, though the last scan is within
    assert not _figures(_estimates(truth, offsets)).success
    offsets[16] = 0.05
    offsets[14] = 0.5  # travelled 7.0 m: before the final stretch
    assert _figures(_estimates(truth, offsets)).success
    offsets[14] = 0.05
    offsets[-1] = 0.5  # out at the last scan
    figures = _figures(_estimates(truth, offsets))
    assert not figures.success and figures.localise_index == 5


def test_a_brief_visit_within_the_thresholds_is_not_localisation():
    truth, _, _ = _line()
    offsets = np.full(N, 2.0)
    offsets[3] = 0.05
    offsets[8:] = 0.05
    figures = _figures(_estimates(truth, offsets))
    assert figures.localise_index == 8 and figures.localise_distance_m == 4.0 and figures.localise_scans == 9
    assert figures.localised_fraction == 13 / 20
    assert figures.lost_events == 1  # within at scan 3, then 2 m out at scan 4: a loss, though not localised yet


def test_settle_m_sets_the_window_and_the_last_scans_settle_to_the_end():
    truth, _, _ = _line()
    offsets = np.full(N, 2.0)
    offsets[3:5] = 0.05  # within at 1.5 m and 2.0 m: settles for 0.5 m, not for 1.0 m
    offsets[10:] = 0.05
    assert _figures(_estimates(truth, offsets)).localise_index == 10
    assert _figures(_estimates(truth, offsets), settle_m=0.5).localise_index == 3
    only_last = np.full(N, 2.0)
    only_last[-1] = 0.05  # fewer than settle_m metres remain after the last scan: it settles to the end
    figures = _figures(_estimates(truth, only_last))
    assert figures.localise_index == N - 1 and figures.localised
    assert figures.ate_m is None and figures.rpe_m is None  # a single scan after localisation


def test_never_localised():
    truth, _, _ = _line()
    figures = _figures(_estimates(truth, np.full(N, 2.0)))
    assert not figures.localised and not figures.success
    assert figures.localise_index is None and figures.localise_distance_m is None
    assert figures.localise_scans is None and figures.localise_cpu_s is None
    assert figures.ate_m is None and figures.rpe_m is None
    assert figures.localised_fraction == 0.0 and figures.lost_events == 0
    assert figures.travelled_m == 9.5 and figures.scans == N


def test_a_rotation_error_alone_is_out_of_the_thresholds_and_wraps():
    truth, _, _ = _line()
    estimates = truth.copy()
    estimates[:, 2] = 2.0 * np.pi - 0.05  # wraps to -0.05 rad: within
    assert _figures(estimates).localised_fraction == 1.0
    estimates[:5, 2] = 0.2  # translation exact, rotation 0.2 rad > 0.1 rad
    figures = _figures(estimates)
    assert figures.localise_index == 5 and figures.localised_fraction == 15 / 20


def test_ate_and_rpe_equal_evo_and_the_hand_computation_on_a_turning_run():
    truth, travelled, cpu_s = _turning()
    rng = np.random.default_rng(7)
    n = truth.shape[0]
    estimates = truth + np.column_stack([rng.uniform(-0.1, 0.1, (n, 2)), rng.uniform(-0.05, 0.05, n)])
    estimates[:4, 0] += 3.0  # out for the first four scans: the figures start at scan 4
    figures = tracking_figures(truth, estimates, travelled, cpu_s, TRANSLATION_M, ROTATION_RAD)
    assert figures.localise_index == 4 and figures.success
    hand_ate, hand_rpe = _hand_ate_rpe(truth[4:], estimates[4:])
    evo_ate, evo_rpe = _evo_ate_rpe(truth[4:], estimates[4:])
    assert figures.ate_m == pytest.approx(hand_ate, abs=1e-9) and figures.ate_m == pytest.approx(evo_ate, abs=1e-9)
    assert figures.rpe_m == pytest.approx(hand_rpe, abs=1e-9) and figures.rpe_m == pytest.approx(evo_rpe, abs=1e-9)
    assert figures.rpe_m > 0.01  # the case is not degenerate


def test_rpe_ignores_a_map_frame_offset_and_sees_a_robot_frame_offset_when_turning():
    truth, travelled, cpu_s = _turning(step_rad=0.2)
    world = truth.copy()
    world[:, 0] += 0.1  # constant 0.1 m in the map's x: each relative motion is unchanged
    figures = tracking_figures(truth, world, travelled, cpu_s, TRANSLATION_M, ROTATION_RAD)
    assert figures.localise_index == 0
    assert figures.ate_m == pytest.approx(0.1, abs=1e-9) and figures.rpe_m == pytest.approx(0.0, abs=1e-9)
    assert _hand_ate_rpe(truth, world) == pytest.approx((0.1, 0.0), abs=1e-9)

    robot = truth.copy()  # 0.1 m forward in the robot's frame: the error of each step is d - R(step)^T d
    robot[:, 0] += 0.1 * np.cos(truth[:, 2])
    robot[:, 1] += 0.1 * np.sin(truth[:, 2])
    figures = tracking_figures(truth, robot, travelled, cpu_s, TRANSLATION_M, ROTATION_RAD)
    assert figures.ate_m == pytest.approx(0.1, abs=1e-9)
    assert figures.rpe_m == pytest.approx(2.0 * 0.1 * math.sin(0.2 / 2.0), abs=1e-9)
    assert figures.rpe_m == pytest.approx(_hand_ate_rpe(truth, robot)[1], abs=1e-9)
    assert figures.rpe_m == pytest.approx(_evo_ate_rpe(truth, robot)[1], abs=1e-9)


def test_nan_estimates_are_out_and_lost():
    truth, _, _ = _line()
    estimates = _estimates(truth, np.full(N, 0.05))
    estimates[:3] = np.nan  # no estimate yet: not within, and not a loss (never within before)
    figures = _figures(estimates)
    assert figures.localise_index == 3 and figures.localised_fraction == 17 / 20 and figures.lost_events == 0
    assert math.isfinite(figures.ate_m) and math.isfinite(figures.rpe_m)  # the NaN scans precede localisation

    estimates[10, 2] = np.nan  # a missing estimate after localisation: a loss, and ATE/RPE undefined
    figures = _figures(estimates)
    assert figures.lost_events == 1 and figures.localised_fraction == 16 / 20 and figures.success
    assert math.isnan(figures.ate_m) and math.isnan(figures.rpe_m)

    figures = _figures(np.full((N, 3), np.nan))
    assert not figures.localised and not figures.success and figures.localised_fraction == 0.0


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda t, e, d, c: (t[:, :2], e, d, c), "truth must have shape"),
        (lambda t, e, d, c: (t, e[:-1], d, c), "estimates must have"),
        (lambda t, e, d, c: (t, e, d[:-1], c), "travelled must have shape"),
        (lambda t, e, d, c: (t, e, d, c[1:]), "cpu_s must have shape"),
        (lambda t, e, d, c: (t[:0], e[:0], d[:0], c[:0]), "at least one scan"),
        (lambda t, e, d, c: (t, e, d[::-1], c), "non-decreasing"),
        (lambda t, e, d, c: (np.where(t == 0.0, np.nan, t), e, d, c), "truth must be finite"),
    ],
)
def test_bad_inputs_raise(change, message):
    truth, travelled, cpu_s = _line()
    arguments = change(truth, truth.copy(), travelled, cpu_s)
    with pytest.raises(ValueError, match=message):
        tracking_figures(*arguments, TRANSLATION_M, ROTATION_RAD)


def test_the_module_does_not_import_evo():
    import subprocess
    import sys

    code = "import sys, slambench.answers.trajectory; assert not any(m.startswith('evo') for m in sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True)
