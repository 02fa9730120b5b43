"""mcl: AMCL's global localisation on one scan (slambench/algorithms/mcl.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.algorithms.mcl import beam_indices, low_variance_indices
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
