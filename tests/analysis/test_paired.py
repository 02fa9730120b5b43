"""Comparisons at the instance level (analysis.paired) against exhaustive references."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from scipy.stats import fisher_exact

from slambench.analysis.paired import instance_rates, paired_difference, rank_probabilities


def rates(values: list[float]) -> pd.Series:
    return pd.Series(values, index=pd.MultiIndex.from_tuples([("m", f"i{k}") for k in range(len(values))]))


def test_the_sign_flip_p_is_the_share_of_all_flips_at_least_as_extreme():
    deltas = np.array([0.4, 0.2, -0.1, 0.6, 0.3])
    observed = abs(deltas.mean())
    flips = [abs((deltas * np.array(signs)).mean()) for signs in itertools.product((1, -1), repeat=len(deltas))]
    exhaustive = np.mean([value >= observed - 1e-12 for value in flips])
    result = paired_difference(rates(list(deltas)), rates([0.0] * 5))
    assert result.instances == 5 and result.difference == pytest.approx(deltas.mean())
    assert result.p == pytest.approx(exhaustive)
    assert result.low <= result.difference <= result.high


def test_seeds_of_one_instance_are_one_unit_not_fifteen():
    """Tuned succeeds on every seed of one of three instances where the default never does, equal elsewhere:
    pooled over runs Fisher calls it significant (15 of 45 against 0 of 45); over instances it is one of three."""
    runs = pd.DataFrame(
        [
            {"map": "m", "instance": f"i{i}", "algorithm": algorithm, "seed": seed, "status": "ok",
             "success": algorithm == "tuned" and i == 0}
            for i in range(3) for seed in range(15) for algorithm in ("default", "tuned")
        ]
    )  # fmt: skip
    assert fisher_exact([[15, 30], [0, 45]]).pvalue < 1e-4
    result = paired_difference(instance_rates(runs, "tuned"), instance_rates(runs, "default"))
    assert result.instances == 3 and result.difference == pytest.approx(1 / 3)
    assert result.p == 1.0  # every flip of (1, 0, 0) has |mean| 1/3


def test_a_constant_difference_has_the_exact_smallest_p():
    result = paired_difference(rates([1.0] * 6), rates([0.0] * 6))
    assert result.p == pytest.approx(2 / 2**6) and result.low == result.high == 1.0


def test_no_common_instance_is_no_comparison():
    assert math.isnan(paired_difference(rates([1.0]), pd.Series([0.0], index=[("x", "y")])).p)


def test_first_place_probabilities():
    clear = pd.DataFrame({"a": [1.0, 1.0, 0.9, 1.0], "b": [0.0, 0.1, 0.0, 0.2]})
    assert rank_probabilities(clear).to_dict() == {"a": 1.0, "b": 0.0}
    tied = pd.DataFrame({"a": [0.5, 0.2, 0.9], "b": [0.5, 0.2, 0.9], "c": [0.5, 0.2, 0.9]})
    assert rank_probabilities(tied).to_list() == pytest.approx([1 / 3] * 3)
    shares = rank_probabilities(pd.DataFrame({"a": [1.0, 0.0, 1.0, 0.0], "b": [0.0, 1.0, 0.0, 1.0]}))
    assert shares.sum() == pytest.approx(1.0) and 0.2 < shares["a"] < 0.8
