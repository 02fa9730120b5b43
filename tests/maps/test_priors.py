"""The prior rule (slambench/maps/priors.py): local boxes centred on a start drawn away from the truth.

What it must give: the truth inside its box and uniform within it, a draw fixed by the instance (the same box on
every machine, in every suite that picks it), a chance of a box-centre answer at the success thresholds of
pi 0.2^2 / 0.6^2 x 4 / 60 = 2.3%; `start:`, `local_box:` and `prior: truth` keep their meanings.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

import slambench
from slambench.errors import InputError
from slambench.maps.priors import LOCAL_HALF_WIDTH, drawn_start, is_drawn, prior_identity
from slambench.maps.suites import instances

# A pose far from any map, as a suite's truths are: many of them, spread over a building's extent.
TRUTHS = np.random.default_rng(20261225).uniform([-60, -60, -np.pi], [60, 60, np.pi], size=(20000, 3))
CHANCE = math.pi * 0.2**2 / (2 * 0.3) ** 2 * (4.0 / 60.0)  # the centre within 0.2 m and 2 degrees of the truth


def offsets(truths: np.ndarray, seed: int = 0) -> np.ndarray:
    """(n, 3) the truth's offset from its start, in units of the box's half-widths (within [-1, 1] when inside)."""
    return np.array([truth - drawn_start(truth, seed) for truth in truths]) / LOCAL_HALF_WIDTH


def test_the_rule_is_pinned() -> None:
    """The same truth gives the same start on every machine and in every version of the rule (prior-1)."""
    start = drawn_start(np.array([1.0, 2.0, 0.5]))
    assert start == pytest.approx([0.76878677, 1.82662778, 0.80569834], abs=1e-8)
    assert np.array_equal(drawn_start(np.array([1.0, 2.0, 0.5])), start)


def test_the_truth_is_inside_its_box_and_uniform_within_it() -> None:
    scaled = offsets(TRUTHS)
    assert np.all(np.abs(scaled) < 1.0)
    for axis in range(3):
        assert stats.kstest(scaled[:, axis], stats.uniform(loc=-1.0, scale=2.0).cdf).pvalue > 0.01
    # The axes are drawn independently: no correlation between them to speak of.
    correlations = np.corrcoef(scaled.T)[np.triu_indices(3, 1)]
    assert np.all(np.abs(correlations) < 0.03)


def test_a_box_centre_answer_succeeds_at_chance() -> None:
    """The share of boxes whose centre is within 0.2 m and 2 degrees of the truth: the chance level the README
    states, 2.3% (1 in 43), within three binomial standard errors."""
    scaled = offsets(TRUTHS) * LOCAL_HALF_WIDTH
    hits = (np.hypot(scaled[:, 0], scaled[:, 1]) <= 0.2) & (np.abs(scaled[:, 2]) <= math.radians(2.0))
    error = 3.0 * math.sqrt(CHANCE * (1 - CHANCE) / len(hits))
    assert abs(hits.mean() - CHANCE) < error


def test_the_prior_seed_draws_other_boxes() -> None:
    truth = np.array([3.0, -4.0, 1.0])
    assert not np.allclose(drawn_start(truth, 0), drawn_start(truth, 1))


def test_every_local_box_is_centred_on_the_drawn_start() -> None:
    problem = slambench.load_problem("artificial", "local")
    start = drawn_start(problem.truth)
    assert problem.prior.source == "drawn"
    assert problem.prior.estimate == pytest.approx(start)
    assert problem.lower == pytest.approx(start - LOCAL_HALF_WIDTH)
    assert problem.upper == pytest.approx(start + LOCAL_HALF_WIDTH)
    assert np.all(problem.lower < problem.truth) and np.all(problem.truth < problem.upper)
    glob = slambench.load_problem("artificial", "global")
    assert glob.prior.source == "global"  # the global box is the map's, whatever the prior


def test_the_paper_s_boxes_and_a_user_s_own_keep_their_meaning() -> None:
    truth_centred = slambench.load_problem({"name": "artificial", "prior": "truth"}, "local")
    assert truth_centred.prior.source == "truth"
    assert truth_centred.prior.estimate == pytest.approx(truth_centred.truth)
    start = [18.0, -1.0, 2.0]
    given = slambench.load_problem({"name": "artificial", "start": start}, "local")
    assert given.prior.source == "start" and given.prior.estimate == pytest.approx(start)
    box = {"x": [17.0, 19.0], "y": [-2.0, 0.0], "alpha": [1.5, 2.5]}
    boxed = slambench.load_problem({"name": "artificial", "local_box": box}, "local")
    assert boxed.prior.source == "box"
    assert boxed.lower == pytest.approx([17.0, -2.0, 1.5]) and boxed.upper == pytest.approx([19.0, 0.0, 2.5])


def test_an_instance_has_one_box_in_every_suite_that_picks_it() -> None:
    """A larger suite extends a smaller one, boxes included; a `query_skip` split is the same instances' boxes."""
    small = {inst.id: inst.entry for inst in instances({"name": "artificial", "queries": 3})}
    large = {inst.id: inst.entry for inst in instances({"name": "artificial", "queries": 6})}
    split = {inst.id: inst.entry for inst in instances({"name": "artificial", "queries": 3, "query_skip": 3})}
    assert set(small) < set(large) and set(split) == set(large) - set(small)
    for identifier, entry in {**small, **split}.items():
        mine = slambench.load_problem(entry, "local")
        theirs = slambench.load_problem(large[identifier], "local")
        assert np.array_equal(mine.lower, theirs.lower) and np.array_equal(mine.upper, theirs.upper)
        assert np.all(mine.lower < mine.truth) and np.all(mine.truth < mine.upper)


@pytest.mark.parametrize(
    ("entry", "key", "words"),
    [
        ({"name": "artificial", "prior": "centre"}, "maps.artificial.prior", "'prior' must be one of drawn, truth"),
        ({"name": "artificial", "prior_seed": -1}, "maps.artificial.prior_seed", "non-negative integer"),
        ({"name": "artificial", "prior_seed": True}, "maps.artificial.prior_seed", "non-negative integer"),
    ],
)
def test_a_bad_prior_is_refused_with_its_key(entry: dict, key: str, words: str) -> None:
    with pytest.raises(InputError) as caught:
        slambench.load_problem(entry, "local")
    assert caught.value.key == key and words in caught.value.message


def test_the_local_run_ids_name_the_rule() -> None:
    assert prior_identity({"name": "real"}) == {"rule": "prior-1", "seed": 0}
    assert prior_identity({"name": "real", "prior_seed": 4}) == {"rule": "prior-1", "seed": 4}
    assert prior_identity({"name": "real", "prior": "truth"}) is None  # the ids of the runs made before the rule
    assert prior_identity({"name": "real", "start": [0, 0, 0]}) is None  # the entry's own, hashed with it
    assert not is_drawn({"name": "x", "local_box": {}})
