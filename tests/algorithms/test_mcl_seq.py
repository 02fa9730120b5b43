"""mcl-seq: AMCL's particle filter on the stream (slambench/algorithms/mcl_seq.py), in the synthetic room."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.sequences import room_sequence

from slambench.algorithms.base import create
from slambench.algorithms.mcl import touching_cells
from slambench.algorithms.mcl_seq import kld_count, kld_limit, sample_motion_model_odometry
from slambench.geometry import compose, wrap_angle

DEFAULT_ALPHAS = (0.2, 0.2, 0.2, 0.2)


def run_stream(room, box, seed: int, **params) -> tuple[np.ndarray, object, object]:  # noqa: ANN001
    world = room.world()
    algorithm = create("mcl-seq", params)
    algorithm.reset(world, box, np.random.default_rng(seed))
    estimates = np.array([algorithm.update(scan, delta) for scan, delta in zip(room.scans, room.deltas, strict=True)])
    return estimates, algorithm, world


def errors(estimates: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.hypot(*(estimates[:, :2] - truth[:, :2]).T), np.abs(wrap_angle(estimates[:, 2] - truth[:, 2]))


@pytest.mark.slow
def test_it_localises_a_kidnapped_robot_in_the_room_by_the_end_of_the_stream():
    # Measured (60 scans, defaults): final errors 0.14 m 2.4 deg, 0.09 m 1.1 deg, 3.3 m 178 deg (the room's
    # half-turn twin: the forward laser rarely sees the stub or the pillar on that loop), 0.16 m 4.6 deg,
    # 0.03 m 0.3 deg; over seeds 0-19, 18 of 20 end within 0.2 m and 5 degrees.
    localised = 0
    for seed in range(5):
        room = room_sequence(seed)
        estimates, _, _ = run_stream(room, room.world().global_box, seed + 100)
        translation, rotation = errors(estimates[-1:], room.truth[-1:])
        localised += bool(translation[0] < 0.2 and rotation[0] < math.radians(5.0))
    assert localised >= 4


def test_tracking_from_the_local_box_stays_within_30_cm_all_along():
    # Measured over seeds 0-19: the largest error along the whole stream is 0.11 to 0.27 m (Nav2's alphas of
    # 0.2 keep the set some 0.3 m wide, its estimate within a few decimetres).
    for seed in range(3):
        room = room_sequence(seed)
        box = room.tracking_box()
        estimates, _, _ = run_stream(room, box, seed + 100)
        translation, _ = errors(estimates, room.truth)
        assert translation.max() < 0.3


@pytest.mark.parametrize(
    "motion",
    [(0.3, 0.0, 0.0), (0.25, 0.1, 0.3), (-0.3, 0.05, -0.2), (0.0, 0.4, 1.2), (0.0, 0.0, 0.5), (-0.2, -0.2, 3.0)],
)
def test_without_noise_every_particle_moves_exactly_by_the_odometry(motion):
    particles = np.random.default_rng(0).uniform([-5.0, -5.0, -math.pi], [5.0, 5.0, math.pi], (50, 3))
    moved = sample_motion_model_odometry(particles, np.array(motion), (0.0, 0.0, 0.0, 0.0), np.random.default_rng(1))
    expected = compose(particles, np.broadcast_to(np.array(motion), particles.shape))
    np.testing.assert_allclose(moved[:, :2], expected[:, :2], atol=1e-12)
    np.testing.assert_allclose(wrap_angle(moved[:, 2] - expected[:, 2]), 0.0, atol=1e-12)


def test_a_translation_under_a_centimetre_is_taken_along_the_heading_as_amcl_does():
    # rot1 = 0 below 1 cm: the particle moves `trans` straight ahead and turns by the whole da.
    particle = np.array([[1.0, 2.0, 0.4]])
    moved = sample_motion_model_odometry(particle, np.array([0.0, 0.008, 0.1]), (0.0,) * 4, np.random.default_rng(0))
    np.testing.assert_allclose(moved[0], [1.0 + 0.008 * math.cos(0.4), 2.0 + 0.008 * math.sin(0.4), 0.5])


def test_the_noisy_motion_has_thruns_mean_and_spread():
    # A pure translation of 0.3 m: rot1 = rot2 = 0, trans = 0.3; Table 5.6's variances with Nav2's alphas:
    # rot1's and rot2's alpha2 trans^2, trans's alpha3 trans^2.
    count, trans, start = 20000, 0.3, np.array([1.0, 2.0, 0.3])
    particles = np.tile(start, (count, 1))
    moved = sample_motion_model_odometry(
        particles, np.array([trans, 0.0, 0.0]), DEFAULT_ALPHAS, np.random.default_rng(2)
    )
    ahead = start[:2] + trans * np.array([math.cos(start[2]), math.sin(start[2])])
    assert np.hypot(*(moved[:, :2].mean(axis=0) - ahead)) < 0.01
    step = moved[:, :2] - start[:2]
    forward = math.cos(start[2]) * step[:, 0] + math.sin(start[2]) * step[:, 1]  # in the start's frame
    sideways = -math.sin(start[2]) * step[:, 0] + math.cos(start[2]) * step[:, 1]
    bearing = np.arctan(sideways / forward)  # rot1_hat (|rot1_hat| < pi / 2: its sd is 0.13 rad)
    travelled = np.sign(forward) * np.hypot(forward, sideways)  # trans_hat, negative when it drew past zero
    turned = wrap_angle(moved[:, 2] - start[2])  # rot1_hat + rot2_hat
    variance = 0.2 * trans**2
    assert travelled.mean() == pytest.approx(trans, abs=0.005)
    assert travelled.var() == pytest.approx(variance, rel=0.05)
    assert bearing.var() == pytest.approx(variance, rel=0.05)
    assert turned.var() == pytest.approx(2.0 * variance, rel=0.05)


def test_backwards_motion_is_as_noisy_as_forwards_in_amcls_model_and_not_in_thruns():
    count = 20000
    particles = np.zeros((count, 3))
    backwards = np.array([-0.3, 0.0, 0.0])  # rot1 = pi, rot2 = -pi
    nav2 = sample_motion_model_odometry(particles, backwards, DEFAULT_ALPHAS, np.random.default_rng(3), "nav2")
    thrun = sample_motion_model_odometry(particles, backwards, DEFAULT_ALPHAS, np.random.default_rng(3), "thrun")
    assert np.hypot(*(nav2[:, :2].mean(axis=0) - [-0.3, 0.0])) < 0.01
    assert wrap_angle(nav2[:, 2]).var() == pytest.approx(2.0 * 0.2 * 0.09, rel=0.05)
    assert wrap_angle(thrun[:, 2]).std() > 1.0  # alpha1 pi^2 on each rotation: a heading all over the circle


def test_the_filter_waits_for_the_gate_and_then_applies_the_whole_motion():
    room = room_sequence(0, steps=2)
    world = room.world()
    algorithm = create("mcl-seq", {"max_particles": 400, "min_particles": 100})
    algorithm.reset(world, room.tracking_box(), np.random.default_rng(0))
    scan = room.scans[0]
    first = algorithm.update(scan, np.zeros(3))  # the first scan always updates the weights
    assert world.evaluations == 400
    held = algorithm.candidates()
    step = np.array([0.1, 0.0, 0.0])
    for travelled in (0.1, 0.2):  # 0.2 m composed: below update_min_d = 0.25
        estimate = algorithm.update(scan, step)
        assert world.evaluations == 400  # no particle scored
        np.testing.assert_array_equal(algorithm.candidates(), held)  # nothing moves while gated
        np.testing.assert_allclose(estimate, compose(first, [travelled, 0.0, 0.0]))
    algorithm.update(scan, step)  # 0.3 m: the gate opens
    assert world.evaluations == 400 + len(held)
    turn = np.array([0.0, 0.0, 0.15])
    scored = world.evaluations
    algorithm.update(scan, turn)  # 0.15 rad: below update_min_a = 0.2
    assert world.evaluations == scored
    algorithm.update(scan, turn)  # 0.3 rad
    assert world.evaluations > scored


def test_the_whole_composed_motion_is_applied_when_the_gate_opens():
    room = room_sequence(0, steps=2)
    world = room.world()
    algorithm = create("mcl-seq", {"alpha1": 0.0, "alpha2": 0.0, "alpha3": 0.0, "alpha4": 0.0})
    algorithm.reset(world, world.global_box, np.random.default_rng(1))
    algorithm.update(room.scans[0], np.zeros(3))
    before = algorithm.candidates()
    steps = [np.array([0.1, 0.02, 0.05]), np.array([0.12, -0.01, 0.04]), np.array([0.1, 0.0, -0.03])]
    motion = compose(compose(steps[0], steps[1]), steps[2])
    drawn = []
    algorithm.resample = lambda: drawn.append(algorithm.particles.copy())  # the particles as moved, before resampling
    for step in steps:
        algorithm.update(room.scans[0], step)
    assert len(drawn) == 1  # only the third step opened the gate
    np.testing.assert_allclose(drawn[0], compose(before, np.broadcast_to(motion, before.shape)), atol=1e-12)


def test_kld_limit_is_foxs_bound_with_amcls_clipping():
    k, err, z = 100, 0.05, 0.99
    x = 1.0 - 2.0 / (9.0 * (k - 1)) + math.sqrt(2.0 / (9.0 * (k - 1))) * z
    expected = math.ceil((k - 1) / (2.0 * err) * x**3)
    assert 500 < expected < 2000
    np.testing.assert_array_equal(kld_limit(np.array([1, 2, k, 10**5]), err, z, 500, 2000), [2000, 500, expected, 2000])


def test_the_kld_count_shrinks_as_the_particles_concentrate():
    draws = np.random.default_rng(4).normal(0.0, 1.0, (2000, 3))
    counts = []
    for spread in (1.0, 0.5, 0.42, 0.38, 0.1):  # metres; the angle's spread a quarter of it, in radians
        poses = np.array([6.0, 4.0, 0.3]) + draws * [spread, spread, spread / 4.0]
        counts.append(kld_count(poses, 0.05, 0.99, 500, 2000))
    assert counts[0] == 2000 and counts[-1] == 501  # AMCL stops at the first count above the limit
    assert all(a >= b for a, b in zip(counts[:-1], counts[1:], strict=True))
    assert any(501 < count < 2000 for count in counts)


def test_the_filters_particle_counts_stay_within_min_and_max_and_shrink_as_it_localises():
    # With Nav2's alphas (0.2) the localised set stays some 0.4 m and 20 degrees wide, over some 180 bins: 2000
    # particles to the end. With quieter odometry (0.05) it concentrates, and KLD brings the count down to its least.
    room = room_sequence(4)
    quiet = {f"alpha{index}": 0.05 for index in range(1, 5)}
    estimates, algorithm, _ = run_stream(room, room.world().global_box, 104, **quiet)
    counts = algorithm.resampled_counts
    assert all(500 <= count <= 2000 for count in counts)
    assert counts[0] == 2000  # spread over the room
    translation, _ = errors(estimates, room.truth)
    assert translation[-1] < 0.2 and counts[-1] < 600  # localised: fewer bins, fewer particles


def test_one_evaluation_per_particle_scored():
    room = room_sequence(2, steps=15)
    _, algorithm, world = run_stream(room, room.world().global_box, 0)
    counts = algorithm.resampled_counts  # one resampling per filter update; the first set is max_particles
    assert world.evaluations == 2000 + sum(counts[:-1])
    assert len(counts) == algorithm.filter_updates < len(room.scans)  # some scans were gated


def test_the_same_seed_gives_the_same_estimates_and_another_seed_others():
    room = room_sequence(3, steps=12)
    box = room.world().global_box
    first, _, first_world = run_stream(room, box, 7)
    second, _, second_world = run_stream(room, box, 7)
    other, _, _ = run_stream(room, box, 8)
    np.testing.assert_array_equal(first, second)
    assert first_world.evaluations == second_world.evaluations
    assert not np.array_equal(first, other)


def test_an_empty_scan_leaves_the_weights_as_they_were():
    room = room_sequence(0, steps=2)
    world = room.world()
    algorithm = create("mcl-seq", {"max_particles": 200, "min_particles": 50})
    algorithm.reset(world, world.global_box, np.random.default_rng(0))
    estimate = algorithm.update(np.zeros((0, 2)), np.zeros(3))
    assert np.all(np.isfinite(estimate)) and world.evaluations == 200


def test_init_auto_starts_on_free_cells_for_the_whole_map_and_in_the_box_for_tracking():
    room = room_sequence(0, steps=2)
    world = room.world()
    algorithm = create("mcl-seq")
    algorithm.reset(world, world.global_box, np.random.default_rng(0))
    cell = algorithm.cell
    occupied = {tuple(key) for key in np.floor(room.map_points / cell).astype(int)}
    keys = np.floor(algorithm.candidates()[:, :2] / cell).astype(int)
    assert not any(tuple(key) in occupied for key in keys)
    box = room.tracking_box()
    algorithm.reset(world, box, np.random.default_rng(0))
    particles = algorithm.candidates()
    assert len(particles) == 2000
    assert np.all(particles[:, :2] >= box[0][:2]) and np.all(particles[:, :2] <= box[1][:2])


def test_the_clusters_neighbour_lookup_finds_the_pairs_the_pairwise_test_finds():
    # mcl.py's touching_cells (used by cluster_estimate, fast enough for 2000 spread particles per update) against
    # the pairwise test it replaced: every key within 1 of the other's.
    cells = np.unique(np.random.default_rng(5).integers(-6, 6, (400, 3)), axis=0)
    rows, columns = touching_cells(cells)
    expected = np.argwhere(np.all(np.abs(cells[:, None, :] - cells[None, :, :]) <= 1, axis=2))
    assert sorted(zip(rows.tolist(), columns.tolist(), strict=True)) == sorted(map(tuple, expected.tolist()))
