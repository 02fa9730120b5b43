"""Coverage of the report's 95% ERT interval (slambench.analysis.stats.ert_interval) on simulated runs.

Run: PYTHONPATH=. .venv/bin/python bench/ert_coverage.py [--samples 400] [--budget 3900]

A run hits with probability p, at a time uniform in [1, budget], and otherwise spends the whole budget, so the
true ERT is ((1 - p) budget + p (1 + budget) / 2) / p. For each (runs, p) it draws `samples` samples of that many
runs and prints the fraction of samples whose interval holds the true ERT, how often a sample had no hit (where
the interval is [mean spend (1 - p_u) / p_u, inf] from the Wilson upper bound p_u, not the bootstrap), and the
coverage of the naive interval, [inf, inf] without a hit (the same samples, those counted as misses).
"""

from __future__ import annotations

import argparse

import numpy as np

from slambench.analysis.stats import ert_interval

CASES = ((8, 0.1), (15, 0.1), (30, 0.05), (10, 0.3), (30, 0.3), (10, 0.6))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=400)
    parser.add_argument("--budget", type=float, default=3900.0)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    budget = args.budget
    print(f"{args.samples} samples per case, budget {budget:g}; coverage of the 95% ERT interval")
    for runs, p in CASES:
        true_ert = ((1 - p) * budget + p * (1 + budget) / 2) / p
        covered = no_hit = covered_naive = 0
        for _ in range(args.samples):
            hit = rng.random(runs) < p
            spent = np.where(hit, rng.uniform(1.0, budget, runs), budget)
            low, high = ert_interval(spent, hit, resamples=1000, seed=int(rng.integers(2**31)))
            covered += low <= true_ert <= high
            no_hit += not hit.any()
            covered_naive += hit.any() and low <= true_ert <= high
        print(
            f"  {runs:3d} runs, p = {p:.2f}: coverage {covered / args.samples:.3f} "
            f"(naive: {covered_naive / args.samples:.3f}; {no_hit / args.samples:.0%} of the samples without a hit)"
        )


if __name__ == "__main__":
    main()
