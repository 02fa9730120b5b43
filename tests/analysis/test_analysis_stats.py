"""The statistics against values worked out by hand, and the bootstrap against a naive resampling loop."""

from __future__ import annotations

import numpy as np
import pytest

from slambench.analysis.stats import (
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    a12_magnitude,
    bootstrap_mean_band,
    holm,
    mann_whitney_p,
    vargha_delaney_a12,
)


def test_holm_matches_hand_computation():
    # Sorted: 0.005*4 = 0.02, 0.01*3 = 0.03, 0.03*2 = 0.06, 0.04*1 = 0.04 -> raised to 0.06 (monotone step-down).
    np.testing.assert_allclose(holm(np.array([0.01, 0.04, 0.03, 0.005])), [0.03, 0.06, 0.06, 0.02])


def test_holm_caps_at_one_and_skips_nan():
    # m counts only the two real p-values: 0.02*2 = 0.04, 0.5*1 = 0.5.
    np.testing.assert_allclose(holm(np.array([np.nan, 0.02, 0.5])), [np.nan, 0.04, 0.5])
    np.testing.assert_allclose(holm(np.array([0.6, 0.7])), [1.0, 1.0])
    assert np.isnan(holm(np.array([np.nan]))).all()


def test_a12_matches_hand_count():
    # X = [1, 2, 3], Y = [2, 4]: of 6 pairs, X < Y in 4, a tie in 1 (2, 2): (4 + 0.5) / 6.
    assert vargha_delaney_a12(np.array([1.0, 2.0, 3.0]), np.array([2.0, 4.0])) == pytest.approx(0.75)
    assert vargha_delaney_a12(np.array([1.0, 1.0]), np.array([1.0, 1.0])) == pytest.approx(0.5)
    assert vargha_delaney_a12(np.array([0.1, 0.2]), np.array([3.0, 4.0, 5.0])) == pytest.approx(1.0)
    assert vargha_delaney_a12(np.array([5.0, 6.0]), np.array([1.0, 2.0])) == pytest.approx(0.0)
    assert np.isnan(vargha_delaney_a12(np.array([]), np.array([1.0])))


def test_a12_equals_pairwise_definition_on_random_ties():
    rng = np.random.default_rng(3)
    best, other = rng.integers(0, 5, 17).astype(float), rng.integers(0, 5, 11).astype(float)
    pairwise = (best[:, None] < other[None, :]).mean() + 0.5 * (best[:, None] == other[None, :]).mean()
    assert vargha_delaney_a12(best, other) == pytest.approx(pairwise)


def test_mann_whitney_exact_p_by_hand():
    # Complete separation of 3 vs 3: one of C(6, 3) = 20 orderings per side, two-sided p = 2/20.
    assert mann_whitney_p(np.array([1.0, 2.0, 3.0]), np.array([4.0, 5.0, 6.0])) == pytest.approx(0.1)
    assert np.isnan(mann_whitney_p(np.array([]), np.array([1.0])))


def test_a12_magnitude_thresholds():
    assert [a12_magnitude(a) for a in (0.5, 0.55, 0.56, 0.64, 0.71, 0.29, 1.0)] == [
        "negligible", "negligible", "small", "medium", "large", "large", "large",
    ]  # fmt: skip
    assert a12_magnitude(float("nan")) == ""


def test_bootstrap_band_contains_mean_and_is_reproducible():
    values = np.random.default_rng(1).normal(10.0, 2.0, size=(10, 50))
    mean, low, high = bootstrap_mean_band(values)
    np.testing.assert_allclose(mean, values.mean(axis=0))
    assert np.all(low <= mean) and np.all(mean <= high) and np.all(low < high)
    again = bootstrap_mean_band(values)
    for first, second in zip((mean, low, high), again, strict=True):
        np.testing.assert_array_equal(first, second)
    other_seed = bootstrap_mean_band(values, seed=BOOTSTRAP_SEED + 1)
    assert not np.array_equal(low, other_seed[1])


def test_bootstrap_equals_naive_resampling_with_the_same_draws():
    values = np.random.default_rng(2).exponential(5.0, size=(7, 12))
    _, low, high = bootstrap_mean_band(values, resamples=500, seed=11)
    picks = np.random.default_rng(11).integers(0, 7, size=(500, 7))
    naive = np.stack([values[row].mean(axis=0) for row in picks])
    np.testing.assert_allclose(low, np.quantile(naive, 0.025, axis=0))
    np.testing.assert_allclose(high, np.quantile(naive, 0.975, axis=0))


def test_bootstrap_band_width_is_about_the_normal_interval():
    # 40 runs from N(0, 1): the 95% interval of the mean is about +-1.96 / sqrt(40) wide on each side.
    values = np.random.default_rng(5).normal(0.0, 1.0, size=(40, 200))
    _, low, high = bootstrap_mean_band(values, resamples=BOOTSTRAP_RESAMPLES)
    expected = 2 * 1.96 * values.std(axis=0, ddof=1) / np.sqrt(40)
    np.testing.assert_allclose((high - low).mean(), expected.mean(), rtol=0.1)


def test_bootstrap_single_run_and_missing_values():
    values = np.array([[1.0, 2.0, np.nan]])
    mean, low, high = bootstrap_mean_band(values)
    np.testing.assert_array_equal(low[:2], [1.0, 2.0])
    np.testing.assert_array_equal(high[:2], [1.0, 2.0])
    assert np.isnan(mean[2]) and np.isnan(low[2]) and np.isnan(high[2])
    with pytest.raises(ValueError):
        bootstrap_mean_band(np.empty((0, 3)))
