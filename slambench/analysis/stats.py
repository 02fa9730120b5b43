"""Statistics for comparing algorithms over seeds: bootstrap bands, Mann-Whitney U with Holm, Vargha-Delaney A12.

Errors are "lower is better" throughout. Each function takes plain arrays and returns plain numbers or arrays, so
the table and the figures are built from the same few, separately tested, pieces.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.stats import CensoredData, binomtest, bootstrap, fisher_exact, logrank, mannwhitneyu, norm, rankdata

BOOTSTRAP_SEED = 20_240_601  # fixed, so the same results folder always gives the same bands (and figures)
BOOTSTRAP_RESAMPLES = 2000
# Groups of more runs than this get the delta-method interval of the ERT's ratio instead of the bootstrap: the
# two agree to within 1% there (tests/analysis), and resampling 2000 x 100,000 runs costs 3.6 s a group.
ERT_BOOTSTRAP_RUNS = 20_000


def bootstrap_mean_band(
    values: np.ndarray,
    *,
    level: float = 0.95,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean over runs and its percentile-bootstrap confidence band, at every point of a curve.

    `values` has shape (n_runs, n_points): one row per run (seed), one column per point of the x grid. The runs
    are resampled with replacement, the same resample for every column, so a band is the band of a mean *curve*.
    All resamples are drawn at once as a (resamples, n_runs) matrix of counts, and the resampled means are one
    matrix product. A column holding a NaN (a run without a value there) gives NaN mean and band.
    Returns (mean, low, high), each of shape (n_points,).
    """
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[0] == 0:
        raise ValueError(f"values must have shape (n_runs >= 1, n_points), not {values.shape}")
    n_runs = values.shape[0]
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, n_runs, size=(resamples, n_runs))
    # counts[b, r] = how often run r appears in resample b (a vectorised bincount per row).
    flat = (picks + n_runs * np.arange(resamples)[:, None]).ravel()
    counts = np.bincount(flat, minlength=resamples * n_runs).reshape(resamples, n_runs)
    with np.errstate(invalid="ignore"):
        resampled_means = counts @ values / n_runs  # (resamples, n_points)
    tail = (1.0 - level) / 2.0
    low, high = np.quantile(resampled_means, [tail, 1.0 - tail], axis=0)
    return values.mean(axis=0), low, high


def holm(p_values: np.ndarray) -> np.ndarray:
    """Holm-Bonferroni adjusted p-values (step-down), in the input order.

    With the m p-values sorted ascending, p_(1) <= ... <= p_(m), the adjusted value of the i-th is
    max over j <= i of min(1, (m - j + 1) p_(j)). NaN entries (comparisons that could not be made) are passed
    through and do not count in m.
    """
    p_values = np.asarray(p_values, dtype=float)
    adjusted = np.full_like(p_values, np.nan)
    present = np.flatnonzero(~np.isnan(p_values))
    if present.size == 0:
        return adjusted
    order = present[np.argsort(p_values[present], kind="stable")]
    m = order.size
    scaled = np.minimum(1.0, (m - np.arange(m)) * p_values[order])
    adjusted[order] = np.maximum.accumulate(scaled)
    return adjusted


def vargha_delaney_a12(best: np.ndarray, other: np.ndarray) -> float:
    """A12 = P(X < Y) + 0.5 P(X = Y), X a value drawn from `best`, Y one from `other` (lower is better).

    0.5: no difference; 1.0: every value of `best` is lower than every value of `other`; below 0.5 `other`
    tends to be lower. Computed from the rank sum of `other` in the pooled sample (mid-ranks for ties), which
    equals the pairwise count without forming the n x m matrix. NaN if either sample is empty.
    """
    best = np.asarray(best, dtype=float)
    other = np.asarray(other, dtype=float)
    n, m = best.size, other.size
    if n == 0 or m == 0:
        return float("nan")
    ranks = rankdata(np.concatenate([best, other]))
    rank_sum_other = ranks[n:].sum()
    # (rank sum of Y - m(m+1)/2) counts the pairs with X < Y, plus one half per tie.
    return float((rank_sum_other - m * (m + 1) / 2.0) / (n * m))


def mann_whitney_p(best: np.ndarray, other: np.ndarray) -> float:
    """Two-sided Mann-Whitney U p-value (exact for small samples without ties, else asymptotic). NaN if empty."""
    best = np.asarray(best, dtype=float)
    other = np.asarray(other, dtype=float)
    if best.size == 0 or other.size == 0:
        return float("nan")
    return float(mannwhitneyu(best, other, alternative="two-sided", method="auto").pvalue)


def a12_magnitude(a12: float) -> str:
    """Vargha and Delaney's (2000) labels for |A12 - 0.5|: negligible, small (>= 0.06), medium (.14), large (.21)."""
    if np.isnan(a12):
        return ""
    distance = round(abs(a12 - 0.5), 12)  # so that A12 = 0.71 is 0.21 away, not 0.2099999...
    if distance >= 0.21:
        return "large"
    if distance >= 0.14:
        return "medium"
    if distance >= 0.06:
        return "small"
    return "negligible"


# ------------------------------------------------------------------------------------ success and hitting times


def wilson_interval(successes: int, trials: int, *, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a success proportion (scipy's binomtest); (NaN, NaN) without trials."""
    if trials == 0:
        return float("nan"), float("nan")
    interval = binomtest(int(successes), int(trials)).proportion_ci(confidence_level=level, method="wilson")
    return float(interval.low), float(interval.high)


def fisher_p(successes_a: int, trials_a: int, successes_b: int, trials_b: int) -> float:
    """Two-sided Fisher exact test of two success proportions; NaN when either side has no trials."""
    if trials_a == 0 or trials_b == 0:
        return float("nan")
    table = [[successes_a, trials_a - successes_a], [successes_b, trials_b - successes_b]]
    return float(fisher_exact(table, alternative="two-sided").pvalue)


def logrank_p(times_a: np.ndarray, hit_a: np.ndarray, times_b: np.ndarray, hit_b: np.ndarray) -> float:
    """Two-sided log-rank test of two samples of hitting times, right-censored where a run never hit.

    `times` are the evaluations at the hit, or the censoring time where the run never hit (the report passes
    the budget: a run that ended without a hit has not hit within it). NaN when a side is empty or no run of
    either side hit (no event: nothing to compare). 1 when the statistic is 0/0, which happens only where every
    event time leaves no variance (all runs still at risk hit at once, or only one side is at risk): there the
    observed events equal the expected ones, so the samples do not differ.
    NaN too when a side's times are unknown (NaN: a method that counts no evaluations,
    Algorithm.counts_evaluations).
    """
    hit_a, hit_b = np.asarray(hit_a, dtype=bool), np.asarray(hit_b, dtype=bool)
    if hit_a.size == 0 or hit_b.size == 0 or not (hit_a.any() or hit_b.any()):
        return float("nan")
    times_a, times_b = np.asarray(times_a, dtype=float), np.asarray(times_b, dtype=float)
    if np.isnan(times_a).any() or np.isnan(times_b).any():
        return float("nan")
    a = CensoredData(uncensored=times_a[hit_a], right=times_a[~hit_a])
    b = CensoredData(uncensored=times_b[hit_b], right=times_b[~hit_b])
    with np.errstate(divide="ignore", invalid="ignore"):
        p_value = float(logrank(a, b, alternative="two-sided").pvalue)
    return 1.0 if np.isnan(p_value) else p_value


def expected_running_time(spent: np.ndarray, hit: np.ndarray) -> float:
    """ERT with simulated restarts (COCO): the evaluations of all runs, each counted up to its hit or its end,
    divided by the number of hits; inf without a hit, NaN without runs."""
    spent, hit = np.asarray(spent, dtype=float), np.asarray(hit, dtype=bool)
    if spent.size == 0:
        return float("nan")
    hits = int(hit.sum())
    return float(spent.sum() / hits) if hits else float("inf")


def ert_interval(
    spent: np.ndarray,
    hit: np.ndarray,
    *,
    level: float = 0.95,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """A 95% interval of the ERT over runs: (NaN, NaN) with fewer than two runs.

    With at least one hit, the percentile bootstrap over runs (scipy.stats.bootstrap, runs resampled as pairs
    of (spent, hit)); a resample without a hit has an infinite ERT, so the upper end is inf when such resamples
    exceed the upper tail (the percentile method, not BCa, allows that).

    Without a hit the bootstrap has nothing to resample, yet the data allow a hit probability up to the Wilson
    upper bound p_u of 0 hits in n runs. The ERT of a hit probability p is (1 - p) / p times the spend of an
    unsuccessful run plus the spend of a successful one (>= 0), so the interval is [mean(spent) (1 - p_u) /
    p_u, inf]: finite below, as the success interval is above 0.
    """
    spent, hit = np.asarray(spent, dtype=float), np.asarray(hit, dtype=float)
    if spent.size < 2:
        return float("nan"), float("nan")
    if not hit.any():
        upper = wilson_interval(0, spent.size, level=level)[1]
        return float(spent.mean() * (1.0 - upper) / upper), float("inf")
    if np.all(spent == spent[0]) and np.all(hit == hit[0]):
        value = expected_running_time(spent, hit.astype(bool))
        return value, value  # every resample is the sample itself

    if spent.size > ERT_BOOTSTRAP_RUNS:
        return ert_delta_interval(spent, hit, level=level)

    def ratio(spent_sample: np.ndarray, hit_sample: np.ndarray, axis: int = -1) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            hits = hit_sample.sum(axis=axis)
            return np.where(hits > 0, spent_sample.sum(axis=axis) / np.maximum(hits, 1), np.inf)

    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # the standard error of resamples that include inf
        result = bootstrap(
            (spent, hit), ratio, paired=True, vectorized=True, n_resamples=resamples, confidence_level=level,
            method="percentile", rng=np.random.default_rng(seed),
        )  # fmt: skip
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def ert_delta_interval(spent: np.ndarray, hit: np.ndarray, *, level: float = 0.95) -> tuple[float, float]:
    """The ERT's interval by the delta method: ERT = mean(spent) / mean(hit), a ratio of means, is asymptotically
    normal with variance var(spent - ERT hit) / (n mean(hit)^2) (the ratio estimator's linearisation), the limit
    the bootstrap converges to; for groups of many runs (ERT_BOOTSTRAP_RUNS), where it costs nothing."""
    spent, hit = np.asarray(spent, dtype=float), np.asarray(hit, dtype=float)
    value = spent.mean() / hit.mean()
    half = norm.ppf(0.5 + level / 2.0) * np.std(spent - value * hit, ddof=1) / (np.sqrt(spent.size) * hit.mean())
    return float(value - half), float(value + half)
