"""The certified optimum against stored answers: E* of Killian's first benchmark instances, as an earlier bnb
(version 1, the per-point bound only) certified them, equals today's within the gap, both ways.

Both are certified within the gap of E's global minimum in the box, so neither may be more than the gap below the
other; the stored poses are where version 1 found it (a faster bound must not move the answer key)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import slambench
from slambench.algorithms.bnb import BranchAndBound
from slambench.answers.optimum import CERTIFY_BATCH
from slambench.maps.suites import instances

STORED = json.loads((Path(__file__).parent / "stored_optima.json").read_text())
GAP = 0.01  # the certificate's default gap, that of the stored answers


@pytest.fixture(scope="module")
def suite():
    return {instance.id: instance.entry for instance in instances(STORED["suite"])}


@pytest.mark.parametrize("stored", STORED["optima"], ids=lambda s: f"{s['instance']}-{s['problem']}")
def test_todays_certified_optimum_equals_the_stored_one_within_the_gap(stored, suite):
    assert stored["certified"]
    problem = slambench.load_problem(suite[stored["instance"]], stored["problem"], objective="field")
    solver = BranchAndBound(batch=CERTIFY_BATCH)
    solver.setup(problem, np.random.default_rng(0), population=CERTIFY_BATCH, budget=50_000_000)
    while not solver.finished:
        solver.step()
    assert solver.certified
    assert solver.best_error >= (1 - GAP) * stored["error"]
    assert stored["error"] >= (1 - GAP) * solver.best_error
    # the stored pose's E under today's objective is the stored E*: the instance itself is unchanged
    assert float(problem.exact_error(np.array(stored["pose"]))[0]) == pytest.approx(stored["error"], rel=1e-9)
