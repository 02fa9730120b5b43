"""mcl: a single-scan particle filter with AMCL's likelihood field model (slambench/algorithms/mcl.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slambench.algorithms.base import canonical_params, create, explicit_params
from slambench.algorithms.mcl import (
    beam_indices,
    cluster_estimate,
    in_occupied_cell,
    low_variance_indices,
    multinomial_indices,
    occupied_keys,
)
from slambench.geometry import transform_points
from slambench.maps import MapData
from slambench.search.problem import problem_from_map


def final(run, problem, seed, generations, population, **params):
    return run(create("mcl", params), problem, seed, generations, population)[-1]


def test_it_converges_on_the_local_problem(small_problem, run):
    problem = small_problem("local")
    report = final(run, problem, 1, 40, 30)
    assert report.best_so_far_error < 0.05  # 90 points: under 2.4 cm each, on average
    assert np.hypot(*(report.best_so_far_pose[:2] - problem.truth[:2])) < 0.03


def test_it_localises_globally_with_enough_particles(small_problem, run):
    problem = small_problem("global")
    report = final(run, problem, 2, 60, 300)
    assert np.hypot(*(report.best_so_far_pose[:2] - problem.truth[:2])) < 0.05
    assert abs(report.best_so_far_pose[2] - problem.truth[2]) < math.radians(1.0)


def test_the_same_seed_gives_the_same_particles(small_problem):
    def particles(seed: int) -> np.ndarray:
        algorithm = create("mcl")
        algorithm.setup(small_problem("global"), np.random.default_rng(seed), population=50)
        for _ in range(5):
            algorithm.step()
        return algorithm.particles

    np.testing.assert_array_equal(particles(3), particles(3))
    assert not np.array_equal(particles(3), particles(4))


@pytest.mark.parametrize("seed", range(5))
def test_low_variance_resampling_draws_each_particle_floor_or_ceil_of_m_w_times(seed):
    rng = np.random.default_rng(seed)
    weights = rng.random(17) ** 3
    expected = 17 * weights / weights.sum()
    for r in rng.random(50) / 17:
        counts = np.bincount(low_variance_indices(weights, r), minlength=17)
        assert counts.sum() == 17
        assert np.all((counts == np.floor(expected)) | (counts == np.ceil(expected)))


def test_low_variance_resampling_is_unbiased_over_its_draw():
    # Averaged over r uniform in [0, 1/M) (here: the midpoints of a fine partition), particle i is drawn
    # M w_i times: the resampler is unbiased. The partition's error is at most M / K.
    weights = np.array([0.05, 0.3, 0.0, 0.125, 0.4, 0.125])
    count, partition = len(weights), 6000
    draws = (np.arange(partition) + 0.5) / partition / count
    mean = np.mean([np.bincount(low_variance_indices(weights, r), minlength=count) for r in draws], axis=0)
    np.testing.assert_allclose(mean, count * weights, atol=count / partition)


def test_equal_weights_keep_every_particle_once():
    np.testing.assert_array_equal(low_variance_indices(np.ones(9), 0.05), np.arange(9))


def test_a_zero_weight_particle_is_never_drawn():
    weights = np.array([0.5, 0.0, 0.5])
    for r in np.linspace(0.0, 1.0 / 3.0, 20, endpoint=False):
        assert 1 not in low_variance_indices(weights, r)


def test_beams_are_subsampled_as_amcl_does():
    # amcl: step = (range_count - 1) / (max_beams - 1), integer division; every step-th beam from the first.
    np.testing.assert_array_equal(beam_indices(361, 60), np.arange(0, 361, 6))
    np.testing.assert_array_equal(beam_indices(90, 60), np.arange(90))  # step 1: all of them
    np.testing.assert_array_equal(beam_indices(5, 60), np.arange(5))


def test_the_likelihood_at_the_truth_is_amcls_hand_computed_value(small_problem):
    problem = small_problem("local")
    algorithm = create("mcl")
    algorithm.setup(problem, np.random.default_rng(0), population=4)
    beams = len(algorithm.beams)
    assert beams == len(problem.scan_points) < 119  # fewer than 2 x 60 - 1 points: amcl reads them all
    pz = 0.5 * 1.0 + 0.5 / 100.0  # every beam ends on the map: d = 0
    truth = problem.truth[None, :]
    assert algorithm.likelihoods(truth)[0] == pytest.approx(1.0 + beams * pz**3)
    far = truth + np.array([0.0, 0.0, 0.4])  # most beams far from the map: a smaller weight
    assert algorithm.likelihoods(far)[0] < algorithm.likelihoods(truth)[0]


def test_distances_beyond_the_cap_count_as_the_cap(small_problem):
    problem = small_problem("local")
    algorithm = create("mcl", {"likelihood_max_dist": 0.01, "combine": "product"})
    algorithm.setup(problem, np.random.default_rng(0), population=4)
    far_away = np.array([[40.0, 40.0, 0.0], [80.0, -60.0, 1.0]])  # every beam farther than the cap
    weights = algorithm.likelihoods(far_away)
    assert weights[0] == pytest.approx(weights[1])


def test_one_evaluation_per_particle_per_update(small_problem):
    problem = small_problem("global")
    algorithm = create("mcl")
    algorithm.setup(problem, np.random.default_rng(0), population=25)
    for update in range(1, 4):
        assert algorithm.step().evaluations == 25 * update == problem.evaluations


def test_map_distances_are_the_kd_trees_for_the_exact_objective(small_problem):
    problem = small_problem("local")
    points = np.random.default_rng(1).random((200, 2)) * [12.0, 9.0]
    expected, _ = problem.exact.tree.query(points)
    np.testing.assert_allclose(problem.map_distances(points), expected)


def test_map_distances_of_the_field_objective_agree_with_its_e(small_problem):
    small = small_problem("local")
    data = MapData(name="small-room", map_points=small.map_points, scan_points=small.scan_points, truth=small.truth)
    problem = problem_from_map(data, "local", objective="field")
    points = np.random.default_rng(2).random((200, 2)) * [12.0, 9.0]
    expected, _ = problem.exact.tree.query(points)
    np.testing.assert_allclose(problem.map_distances(points), expected, rtol=0.01, atol=1e-3)
    # E through the field equals the sum of squares of its distances at the scan's world points
    pose = problem.truth + 0.05
    world = transform_points(pose, problem.scan_points)[0]
    assert problem.objective(pose[None, :])[0] == pytest.approx(np.sum(problem.map_distances(world) ** 2), rel=1e-9)


def test_the_options_default_to_the_methods_own_choices():
    config = create("mcl").config
    assert (config.init, config.estimate, config.resample) == ("box", "particle", "low-variance")


def test_the_options_at_their_defaults_leave_the_run_identity_as_it_was():
    # The canonical parameters (run ids) of a grid that does not use the options are those stored before them.
    before = ["z_hit", "z_rand", "sigma_hit", "likelihood_max_dist", "max_range", "max_beams", "combine"]
    before += ["roughening", "min_sigma_m", "min_sigma_deg"]
    written_out = {"init": "box", "estimate": "particle", "resample": "low-variance"}
    assert list(canonical_params("mcl", {})) == before == list(canonical_params("mcl", written_out))
    assert explicit_params("mcl", written_out) == {}
    chosen = {"init": "free", "estimate": "cluster", "resample": "multinomial"}
    assert canonical_params("mcl", chosen) == {**canonical_params("mcl", {}), **chosen}
    assert explicit_params("mcl", chosen) == chosen


def test_init_free_starts_no_particle_in_an_occupied_cell(small_problem):
    problem = small_problem("global")
    free = create("mcl", {"init": "free"})
    free.setup(problem, np.random.default_rng(0), population=3000)
    assert free.cell == pytest.approx(0.1)  # the small room's point spacing
    cells = {tuple(cell) for cell in np.floor(problem.map_points / free.cell).astype(int)}
    assert not any(tuple(cell) in cells for cell in np.floor(free.particles[:, :2] / free.cell).astype(int))
    assert np.all(free.particles >= problem.lower) and np.all(free.particles <= problem.upper)
    box = create("mcl")
    box.setup(problem, np.random.default_rng(0), population=3000)
    assert in_occupied_cell(box.particles[:, :2], occupied_keys(problem.map_points, free.cell), free.cell).sum() > 20


def test_occupied_cells_are_the_squares_holding_a_point():
    keys = occupied_keys(np.array([[0.05, 0.05], [-0.05, 0.15], [1.01, -2.0]]), 0.1)
    inside = np.array([[0.09, 0.01], [-0.01, 0.11], [1.09, -1.95], [0.11, 0.05], [-0.05, 0.05], [-1e9, 0.0]])
    np.testing.assert_array_equal(in_occupied_cell(inside, keys, 0.1), [True, True, True, False, False, False])


def test_the_cluster_estimate_is_the_weighted_mean_of_the_heaviest_cluster():
    # Cluster A: three particles in two touching cells (total weight 0.6); B: one particle of weight 0.4, the
    # heaviest single particle, 5 m away. AMCL reports A's weighted mean, not B's particle.
    a = np.array([[1.1, 1.1, 0.10], [1.2, 1.3, 0.12], [1.6, 1.2, 0.20]])  # x cells 2, 2, 3: touching
    b = np.array([[6.0, 6.0, -1.0]])
    particles = np.vstack([a, b])
    weights = np.array([0.1, 0.2, 0.3, 0.4])
    w = weights[:3] / 0.6
    expected = [w @ a[:, 0], w @ a[:, 1], math.atan2(w @ np.sin(a[:, 2]), w @ np.cos(a[:, 2]))]
    np.testing.assert_allclose(cluster_estimate(particles, weights), expected)
    apart = particles.copy()
    apart[2, 0] = 2.1  # x cell 4: no longer touching cell 2, so A splits (0.3 and 0.3) and B (0.4) wins
    np.testing.assert_allclose(cluster_estimate(apart, weights), b[0])


def test_multinomial_resampling_is_numpys_multinomial_draw_and_not_low_variances():
    weights = np.array([0.05, 0.3, 0.0, 0.125, 0.4, 0.125])
    counts = np.bincount(multinomial_indices(weights, np.random.default_rng(5)), minlength=6)
    np.testing.assert_array_equal(counts, np.random.default_rng(5).multinomial(6, weights))
    low_variance = np.bincount(low_variance_indices(weights, np.random.default_rng(5).random() / 6), minlength=6)
    assert counts.sum() == low_variance.sum() == 6 and not np.array_equal(counts, low_variance)
    assert counts[2] == 0


def test_resample_multinomial_changes_the_run_and_still_converges(small_problem, run):
    problem = small_problem("local")
    default = run(create("mcl"), problem, 1, 40, 30)
    multinomial = run(create("mcl", {"resample": "multinomial"}), small_problem("local"), 1, 40, 30)
    assert not np.array_equal(default[-1].best_so_far_pose, multinomial[-1].best_so_far_pose)
    assert np.hypot(*(multinomial[-1].best_so_far_pose[:2] - problem.truth[:2])) < 0.05


def test_estimate_cluster_reports_the_cluster_mean_and_counts_its_e(small_problem):
    problem = small_problem("local")
    algorithm = create("mcl", {"estimate": "cluster"})
    algorithm.setup(problem, np.random.default_rng(1), population=30)
    assert not algorithm.stays_in_box
    reports = []
    for update in range(1, 41):
        reports.append(algorithm.step())
        assert reports[-1].evaluations == 31 * update == problem.evaluations  # the particles scored, E at the mean
        assert reports[-1].best_error == reports[-1].mean_error == algorithm.estimate_error
    best = np.array([r.best_so_far_error for r in reports])
    assert np.all(np.diff(best) <= 0)
    last = reports[-1]
    assert problem.objective(last.best_so_far_pose[None, :])[0] == pytest.approx(last.best_so_far_error)
    assert np.hypot(*(last.best_so_far_pose[:2] - problem.truth[:2])) < 0.05
    # not a particle: the mean of the resampled particles of its cluster
    assert not any(np.array_equal(last.best_so_far_pose, particle) for particle in algorithm.particles)


def test_the_first_cluster_estimate_is_the_answer_after_one_update(small_problem):
    problem = small_problem("global")
    algorithm = create("mcl", {"estimate": "cluster"})
    algorithm.setup(problem, np.random.default_rng(2), population=50)
    report = algorithm.step()
    np.testing.assert_array_equal(report.best_so_far_pose, algorithm.estimate)
    assert report.best_so_far_error == algorithm.estimate_error
