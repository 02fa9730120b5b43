"""GAQPR's defining properties: QIGA plus an exchange in about 70% of generations that keeps the strings."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np

from slambench.algorithms.base import create
from slambench.algorithms.binary import decode
from slambench.algorithms.qiga import rotate
from slambench.search.objective import Objective


class RecordingObjective(Objective):
    """The wrapped objective, remembering the poses of its latest call."""

    def __init__(self, inner: Objective) -> None:
        super().__init__(inner.map_points, inner.scan_points)
        self.inner = inner
        self.latest = np.empty((0, 3))

    def __call__(self, poses: np.ndarray) -> np.ndarray:
        self.latest = poses.copy()
        return self.inner(poses)


def test_defaults_are_the_authors():
    config = create("gaqpr").config
    assert (config.pc, config.table) == (0.7, "han2000")


def test_the_exchange_happens_in_about_70_percent_of_generations(small_problem):
    gaqpr = create("gaqpr")
    gaqpr.setup(small_problem("global"), np.random.default_rng(0), population=4)
    pairs = []
    for _ in range(2000):
        gaqpr.step()
        pairs.append(gaqpr.last_exchange)
    exchanged = [pair for pair in pairs if pair is not None]
    assert exchanged and all(i != j and 0 <= i < 4 and 0 <= j < 4 for i, j in exchanged)
    # 5 standard deviations of a Bernoulli(0.7) mean over 2000 generations: 5 * sqrt(0.21 / 2000) = 0.051.
    assert abs(len(exchanged) / len(pairs) - 0.7) < 0.051
    # The pair is uniform over the 12 ordered pairs of distinct individuals (5 standard deviations of each count).
    counts = np.zeros((4, 4))
    np.add.at(counts, tuple(np.array(exchanged).T), 1)
    expected = len(exchanged) / 12
    assert np.all(np.abs(counts[~np.eye(4, dtype=bool)] - expected) <= 5 * np.sqrt(expected))


def test_the_exchange_leaves_the_observed_strings_unchanged(small_problem):
    problem = small_problem("global")
    recorder = RecordingObjective(problem.objective)
    problem = dataclasses.replace(problem, objective=recorder)
    gaqpr = create("gaqpr", {"pc": 1.0})
    gaqpr.setup(problem, np.random.default_rng(1))
    for _ in range(30):
        gaqpr.step()
        assert gaqpr.last_exchange is not None
        # The strings after the generation are still those the problem evaluated, row for row.
        np.testing.assert_array_equal(decode(gaqpr.bits, problem.lower, problem.upper), recorder.latest)


def test_the_exchange_rotates_each_partner_with_the_others_bits_and_its_own_error(small_problem, run):
    gaqpr = create("gaqpr")
    run(gaqpr, small_problem("global"), 2, 5)
    rng = np.random.default_rng(3)
    gaqpr.bits = rng.random(gaqpr.bits.shape) < 0.5
    errors = rng.uniform(0.0, 2 * gaqpr.best_error, size=gaqpr.bits.shape[0])
    pair = np.array([3, 11])
    errors[pair] = 0.5 * gaqpr.best_error, 2.0 * gaqpr.best_error  # one better than the best, one worse
    before = gaqpr.a.copy(), gaqpr.b.copy(), gaqpr.bits.copy()
    stream = copy.deepcopy(gaqpr.rng)
    gaqpr.exchange(pair, errors)
    better = errors[pair] <= gaqpr.best_error
    a, b = rotate(before[0][pair], before[1][pair], before[2][pair[::-1]], gaqpr.best_bits, better, gaqpr.table, stream)
    np.testing.assert_array_equal(gaqpr.a[pair], a)
    np.testing.assert_array_equal(gaqpr.b[pair], b)
    others = np.setdiff1d(np.arange(gaqpr.bits.shape[0]), pair)
    np.testing.assert_array_equal(gaqpr.a[others], before[0][others])
    np.testing.assert_array_equal(gaqpr.bits, before[2])


def test_without_the_exchange_it_is_qiga(small_problem, run, trace):
    gaqpr = trace(run(create("gaqpr", {"pc": 0.0}), small_problem("global"), 4, 40))
    qiga = trace(run(create("qiga"), small_problem("global"), 4, 40))
    np.testing.assert_array_equal(gaqpr, qiga)
