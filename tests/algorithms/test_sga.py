"""SGA's defining properties: no elitism, shifted roulette, one-point cut range, per-bit mutation."""

from __future__ import annotations

import dataclasses

import numpy as np

from slambench.algorithms.base import create
from slambench.algorithms.binary import decode
from slambench.algorithms.sga import mating_pairs, mutate, one_point_crossover, roulette_select
from slambench.search.objective import Objective


class ConstantObjective(Objective):
    """E = 1 everywhere: every roulette weight is 0, so selection keeps the population as it is."""

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        return np.ones(poses.shape[0])


def test_defaults_are_the_authors():
    assert create("sga").config.pc == 0.9 and create("sga").config.pm == 0.001


def test_no_elitism_a_generation_can_lose_its_best_individual(small_problem):
    lost = []
    for seed in range(20):
        problem = small_problem("global")
        sga = create("sga")
        sga.setup(problem, np.random.default_rng(seed))
        errors = problem.objective(decode(sga.bits, problem.lower, problem.upper))
        best_string = sga.bits[np.argmin(errors)].copy()
        report = sga.step()
        assert report.best_error == errors.min()
        next_errors = problem.objective(decode(sga.bits, problem.lower, problem.upper))
        lost.append(not (sga.bits == best_string).all(axis=1).any() and next_errors.min() > errors.min())
    # The best string is neither copied back nor kept: with 30 spins and crossover it is lost regularly.
    assert sum(lost) >= 2


def test_the_worst_individual_is_never_selected():
    rng = np.random.default_rng(1)
    errors = rng.uniform(10, 20, size=30)
    errors[[4, 29]] = 25.0  # two tied worst individuals, both of weight 0, one in the last slot
    chosen = np.concatenate([roulette_select(errors, rng) for _ in range(2000)])
    assert not np.isin(chosen, [4, 29]).any()
    # The others are chosen in proportion to E_max - E_i (5 standard deviations of each count).
    weights = (errors.max() - errors) / (errors.max() - errors).sum()
    counts = np.bincount(chosen, minlength=30)
    expected = weights * chosen.size
    assert np.all(np.abs(counts - expected) <= 5 * np.sqrt(expected + 1))


def test_equal_errors_keep_the_population():
    np.testing.assert_array_equal(roulette_select(np.full(30, 3.5), np.random.default_rng(0)), np.arange(30))


def test_the_cut_point_ranges_over_0_to_length_minus_2():
    rng = np.random.default_rng(2)
    length = 30
    parents = np.zeros((30, length), dtype=bool)
    parents[1::2] = True  # pairs (zeros, ones) when paired in order
    pairs = np.arange(30).reshape(-1, 2)
    cuts = []
    for _ in range(300):
        children = one_point_crossover(parents, pairs, rng)
        first, second = children[pairs[:, 0]], children[pairs[:, 1]]
        # first = zeros[:c] + ones[c:], second = ones[:c] + zeros[c:]
        c = (~first).sum(axis=1)
        np.testing.assert_array_equal(first, np.arange(length) >= c[:, None])
        np.testing.assert_array_equal(second, ~first)
        cuts.append(c)
    assert set(np.concatenate(cuts).tolist()) == set(range(length - 1))  # c = 0 (whole swap) .. L-2


def test_the_mating_pool_is_paired_without_repeats():
    rng = np.random.default_rng(3)
    assert mating_pairs(30, rng, 0.0).size == 0
    np.testing.assert_array_equal(np.sort(mating_pairs(30, rng, 1.0).ravel()), np.arange(30))
    sizes = []
    for _ in range(2000):
        pairs = mating_pairs(30, rng, 0.9)
        assert np.unique(pairs).size == pairs.size
        sizes.append(pairs.size)
    # Pool of Binomial(30, 0.9) members, rounded up to even by one non-member: mean 27 + P(odd) = 27.5.
    assert abs(np.mean(sizes) - 27.5) < 0.15


def test_mutation_flips_each_bit_with_the_given_probability():
    bits = np.zeros((10000, 100), dtype=bool)
    flipped = mutate(bits, np.random.default_rng(4), 0.001).sum()
    assert abs(flipped - 1000) < 5 * np.sqrt(1000)


def test_the_observed_per_bit_mutation_rate_of_a_run_is_0_001(small_problem):
    # Constant error (selection keeps everyone) and pc = 0 (no crossover): only mutation changes bits.
    problem = dataclasses.replace(
        small_problem("global"), objective=ConstantObjective(np.zeros((1, 2)), np.zeros((1, 2)))
    )
    sga = create("sga", {"pc": 0.0})
    sga.setup(problem, np.random.default_rng(5), population=1000)
    flips = 0
    for _ in range(30):
        before = sga.bits.copy()
        sga.step()
        flips += int((sga.bits != before).sum())
    trials = 30 * 1000 * 30
    assert abs(flips / trials - 0.001) < 5 * np.sqrt(0.001 / trials)


def test_the_pool_is_paired_at_random():
    # Everyone joins (pc = 1): the partner of individual 0 is uniform over the other 29.
    rng = np.random.default_rng(6)
    partners = []
    for _ in range(3000):
        pairs = mating_pairs(30, rng, 1.0)
        row = np.flatnonzero((pairs == 0).any(axis=1))[0]
        partners.append(pairs[row][pairs[row] != 0][0])
    counts = np.bincount(partners, minlength=30)[1:]
    expected = 3000 / 29
    assert np.all(np.abs(counts - expected) <= 5 * np.sqrt(expected))


def test_an_odd_pool_gets_one_non_member_chosen_at_random():
    # pc = 0.5: the pool is odd half of the time and then grows by one; every individual, whatever its
    # index, ends up paired with probability (15 + 1/2) / 30.
    rng = np.random.default_rng(7)
    draws = 4000
    paired = np.zeros(30)
    for _ in range(draws):
        paired[mating_pairs(30, rng, 0.5).ravel()] += 1
    probability = 15.5 / 30
    assert np.all(np.abs(paired / draws - probability) <= 5 * np.sqrt(probability * (1 - probability) / draws))
