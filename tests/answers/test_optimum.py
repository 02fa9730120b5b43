"""certified_optimum: E* of a problem, cached by content; classify_outcome: solved, optimum-elsewhere, not-converged."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import slambench
from slambench.answers import optimum as optimum_module
from slambench.answers.optimum import Optimum, certified_optimum
from slambench.answers.outcomes import classify_outcome
from slambench.search.objective import ExactObjective


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SLAMBENCH_CACHE", str(tmp_path))
    return tmp_path


@pytest.fixture(scope="module")
def local_problem():
    """The embedded real map's local problem with a third of its scan (a quick solve)."""
    problem = slambench.load_problem("real", "local", objective="exact")
    scan = problem.scan_points[::3]
    exact = ExactObjective(problem.map_points, scan)
    truth_error = float(exact(problem.truth[None, :])[0])
    return dataclasses.replace(problem, scan_points=scan, objective=exact, exact=exact, truth_error=truth_error)


def test_the_optimum_is_certified_and_at_most_e_at_the_truth(fresh_cache, local_problem):
    result = certified_optimum(local_problem)
    assert result.certified and 0.0 <= result.gap <= 0.01
    assert result.error == pytest.approx(float(local_problem.exact_error(result.pose)[0]), rel=1e-12)
    assert result.error <= result.truth_error == pytest.approx(local_problem.truth_error)
    assert np.all(result.pose >= local_problem.lower) and np.all(result.pose <= local_problem.upper)
    assert result.evaluations > 0 and result.seconds > 0


def test_a_second_call_reads_the_file_and_a_changed_scan_is_a_new_entry(fresh_cache, local_problem, monkeypatch):
    first = certified_optimum(local_problem)
    assert len(list(fresh_cache.glob("optimum-*.npz"))) == 1

    def no_solving(*args, **kwargs):
        raise AssertionError("solved again instead of reading the cache")

    monkeypatch.setattr(optimum_module, "_solve", no_solving)
    second = certified_optimum(local_problem.fresh())
    for field in dataclasses.fields(Optimum):
        np.testing.assert_array_equal(getattr(second, field.name), getattr(first, field.name))
    monkeypatch.undo()
    monkeypatch.setenv("SLAMBENCH_CACHE", str(fresh_cache))

    scan = local_problem.scan_points[1:]
    exact = ExactObjective(local_problem.map_points, scan)
    changed = dataclasses.replace(local_problem, scan_points=scan, objective=exact, exact=exact, evaluations=0)
    third = certified_optimum(changed)
    assert len(list(fresh_cache.glob("optimum-*.npz"))) == 2
    assert third.error != first.error
    wider = certified_optimum(local_problem, gap=0.05)  # other settings: another entry too
    assert len(list(fresh_cache.glob("optimum-*.npz"))) == 3 and wider.gap <= 0.05


def test_an_unreadable_cache_file_is_solved_again(fresh_cache, local_problem):
    first = certified_optimum(local_problem)
    (stored,) = fresh_cache.glob("optimum-*.npz")
    stored.write_bytes(b"garbage")
    again = certified_optimum(local_problem)
    assert again.error == first.error and np.array_equal(again.pose, first.pose)


OPTIMUM = Optimum(
    error=10.0,
    pose=np.array([1.0, 2.0, 0.3]),
    gap=0.005,
    certified=True,
    evaluations=1000,
    seconds=1.0,
    truth_error=12.0,
)
THRESHOLDS = (0.2, math.radians(2.0))


@pytest.mark.parametrize(
    ("translation", "rotation", "error", "expected"),
    [
        (0.1, math.radians(1.0), 50.0, "solved"),  # at the truth, whatever its E
        (0.2, math.radians(2.0), 11.0, "solved"),  # the thresholds are inclusive, as for `success`
        (3.0, math.radians(1.0), 10.0, "optimum-elsewhere"),  # far from the truth, at E*
        (0.1, math.radians(40.0), 10.1, "optimum-elsewhere"),  # wrong rotation, within 1% of E*
        (3.0, 0.0, 10.11, "not-converged"),  # just beyond 1% of E*
        (3.0, 0.0, 9.0, "optimum-elsewhere"),  # below E* (another box, a looser gap): still the minimum
        (0.21, math.radians(1.0), 50.0, "not-converged"),
        (3.0, 0.0, math.nan, "not-converged"),
    ],
)
def test_classify_outcome(translation, rotation, error, expected):
    assert classify_outcome(translation, rotation, error, OPTIMUM, *THRESHOLDS) == expected
