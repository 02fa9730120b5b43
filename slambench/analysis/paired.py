"""Comparisons at the instance level: two methods' success on the same instances, seeds nested within them.

Seeds of one instance are not independent trials (on the benchmark's local cells their intra-class correlation
is 0.76 to 0.90): a test that pools runs counts one hard instance fifteen times. Here the unit is the instance:
- `instance_rates`: each (instance, method)'s success rate over its seeds;
- `paired_difference`: the mean over instances of (a's rate - b's rate), a sign-flip permutation test of it
  (scipy.stats.permutation_test, paired samples: exact over all 2^n flips up to 2^16 of them, else 20,000 random
  ones, seeded) and its percentile bootstrap interval over instances (scipy.stats.bootstrap, seeded);
- `rank_probabilities`: for several methods on the same instances, the bootstrap probability (over instances)
  that each has the highest mean rate, ties shared.
A family of such comparisons is Holm-corrected by the caller (analysis.stats.holm), over the family it states.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import bootstrap, permutation_test

from slambench.analysis.load import run_succeeded

PAIRED_SEED = 20_261_225
EXACT_FLIPS = 16  # up to 2^16 sign patterns are enumerated
RANDOM_FLIPS = 20_000
RESAMPLES = 10_000


@dataclass(frozen=True)
class PairedDifference:
    instances: int
    difference: float  # mean over instances of a's success rate minus b's
    low: float  # the 95% percentile bootstrap interval of it, over instances
    high: float
    p: float  # two-sided sign-flip permutation test of the mean difference


def instance_rates(runs: pd.DataFrame, label: str) -> pd.Series:
    """One method's success rate per instance ((map, instance) -> rate over its seeds); a failed run fails."""
    own = runs[runs["algorithm"] == label]
    success = run_succeeded(own)
    return success.groupby([own["map"], own["instance"]]).mean().astype(float)


def paired_difference(a: pd.Series, b: pd.Series) -> PairedDifference:
    """a - b over the instances both have (instance_rates of two methods on the same instances)."""
    common = a.index.intersection(b.index)
    deltas = (a.loc[common] - b.loc[common]).to_numpy(dtype=float)
    n = len(deltas)
    if n == 0:
        return PairedDifference(0, math.nan, math.nan, math.nan, math.nan)
    mean = float(deltas.mean())
    if np.allclose(deltas, deltas[0]):  # no variation: every resample and flip gives the same mean
        p = 1.0 if deltas[0] == 0 else (0.5 ** (n - 1) if n <= EXACT_FLIPS else 0.0)
        return PairedDifference(n, mean, mean, mean, min(1.0, p))
    rng = np.random.default_rng(PAIRED_SEED)
    resamples = math.inf if n <= EXACT_FLIPS else RANDOM_FLIPS
    test = permutation_test(
        (deltas,),
        np.mean,
        permutation_type="samples",
        n_resamples=resamples,
        alternative="two-sided",
        random_state=rng,
    )
    interval = bootstrap((deltas,), np.mean, n_resamples=RESAMPLES, method="percentile", random_state=rng)
    low, high = interval.confidence_interval
    return PairedDifference(n, mean, float(low), float(high), float(test.pvalue))


def rank_probabilities(rates: pd.DataFrame, resamples: int = RESAMPLES) -> pd.Series:
    """rates: instances x methods (instance_rates side by side, the same instances). The bootstrap probability,
    over instances, that each method has the highest mean success rate (a tie shares the first place)."""
    values = rates.dropna().to_numpy(dtype=float)
    if not len(values):
        return pd.Series(math.nan, index=rates.columns)
    rng = np.random.default_rng(PAIRED_SEED)
    picks = rng.integers(0, len(values), size=(resamples, len(values)))
    means = values[picks].mean(axis=1)  # (resamples, methods)
    best = means == means.max(axis=1, keepdims=True)
    shares = (best / best.sum(axis=1, keepdims=True)).mean(axis=0)
    return pd.Series(shares, index=rates.columns)
