"""No registered method reads the truth, and none owes its local success to a box centred on it.

1. The truth replaced by NaN: every single-scan method gives the same run (its trace to the bit), on the local and
   the global problem; the cheat that reads `problem.truth` (support.prior_doubles' truth-reader) does not, so the
   comparison can fail.
2. The shift: on six Killian instances, each method's local successes with the box centred on a start drawn by
   rule (maps.priors) are within two of its successes with the box centred on the truth; the cheat that answers
   the box's centre falls from 6 to chance (0.14 instances expected), so the criterion can fail.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import replace

import numpy as np
import pytest
from support.prior_doubles import PriorCentre, TruthReader

import slambench
from slambench.algorithms.base import Algorithm, create, registered
from slambench.algorithms.sequential import is_sequential
from slambench.engine.loop import iterate
from slambench.errors import SlambenchError
from slambench.maps.suites import instances
from slambench.search.problem import Problem

SINGLE_SCAN = [name for name, cls in registered().items() if not is_sequential(cls)]
STEPS = 6
SHIFT_BUDGET = 1500


def make(name: str) -> Algorithm:
    try:
        return create(name, {})
    except SlambenchError as error:
        if "optional extra" in str(error):
            pytest.skip(f"{name}: {error}")
        raise


def trace(algorithm: Algorithm, problem: Problem) -> np.ndarray:
    """A run's reports as rows (best, mean, best so far, pose, evaluations), for equality to the bit."""
    reports = iterate(algorithm, problem, np.random.default_rng(11), population=30, generations=STEPS)
    return np.array(
        [[r.best_error, r.mean_error, r.best_so_far_error, *r.best_so_far_pose, r.evaluations] for r in reports]
    )


def without_truth(problem: Problem) -> Problem:
    return replace(problem, truth=np.full(3, np.nan), truth_error=float("nan"))


@pytest.mark.parametrize("kind", ["local", "global"])
@pytest.mark.parametrize("name", SINGLE_SCAN)
def test_a_method_gives_the_same_run_without_the_truth(name: str, kind: str, small_problem) -> None:
    problem = small_problem(kind)
    assert problem.prior.source == ("drawn" if kind == "local" else "global")
    with_truth = trace(make(name), problem)
    blind = trace(make(name), without_truth(small_problem(kind)))
    assert np.array_equal(with_truth, blind, equal_nan=True)


def test_the_truth_reader_is_caught(small_problem) -> None:
    """The control: a method that reads the truth cannot pass the comparison (its run fails, or differs)."""
    honest = trace(TruthReader(), small_problem("local"))
    try:
        blind = trace(TruthReader(), without_truth(small_problem("local")))
    except ValueError:  # E at a NaN pose is refused by the objective
        return
    assert not np.array_equal(honest, blind, equal_nan=True)


def succeeded(pose: np.ndarray, truth: np.ndarray) -> bool:
    rotation = abs(math.remainder(float(pose[2] - truth[2]), math.tau))
    return math.hypot(*(pose[:2] - truth[:2])) <= 0.2 and rotation <= math.radians(2.0)


@pytest.fixture(scope="module")
def killian_boxes() -> list[tuple[Problem, Problem]]:
    """Six Killian instances, each as (box centred on the truth: a user's start there, box drawn by rule)."""
    pairs = []
    for instance in instances({"name": "real", "queries": 6}):
        drawn = slambench.load_problem(instance.entry, "local")
        centred = {**instance.entry, "start": [float(v) for v in drawn.truth]}
        pairs.append((slambench.load_problem(centred, "local"), drawn))
    return pairs


def successes(factory, problems: list[Problem]) -> int:  # noqa: ANN001 (a class or a function)
    count = 0
    for problem in problems:
        rng = np.random.default_rng(3)
        try:
            reports = list(
                iterate(factory(), problem.fresh(), rng, population=30, generations=None, budget=SHIFT_BUDGET)
            )
        except SlambenchError:  # a failed answer (open3d's transform off the plane): unsuccessful, as in the runs
            continue
        count += succeeded(np.asarray(reports[-1].best_so_far_pose), problem.truth)
    return count


def shift_holds(centred: int, drawn: int) -> bool:
    return drawn >= centred - 2


@pytest.mark.slow
@pytest.mark.parametrize("name", SINGLE_SCAN)
def test_local_success_does_not_fall_because_the_box_is_not_centred_on_the_truth(name: str, killian_boxes) -> None:
    make(name)
    centred = successes(lambda: create(name, {}), [pair[0] for pair in killian_boxes])
    drawn = successes(lambda: create(name, {}), [pair[1] for pair in killian_boxes])
    assert shift_holds(centred, drawn), f"{name}: {centred}/6 centred on the truth, {drawn}/6 drawn"


@pytest.mark.slow
def test_the_box_centre_answer_falls_to_chance(killian_boxes) -> None:
    centred = successes(PriorCentre, [pair[0] for pair in killian_boxes])
    drawn = successes(PriorCentre, [pair[1] for pair in killian_boxes])
    assert centred == 6 and drawn <= 1 and not shift_holds(centred, drawn)


SEQUENTIAL = [name for name, cls in registered().items() if is_sequential(cls)]


@pytest.fixture(scope="module")
def short_room():
    from support.sequences import room_sequence

    return room_sequence(seed=1, steps=6)


@pytest.mark.parametrize("name", SEQUENTIAL)
def test_a_sequential_method_is_reset_with_the_drawn_prior_and_no_truth(name: str, short_room) -> None:
    """The contract hands a sequential method no truth (reset: world, prior, rng; update: scan, odometry); the
    single-scan problems its world hands out know none either (NaN). From the drawn prior each method runs."""
    algorithm = make(name)
    world = short_room.world()
    prior = short_room.tracking_box()
    assert prior.source == "drawn" and not np.allclose(prior.estimate, short_room.truth[0])
    lower, upper = prior  # it reads as the (lower, upper) pair of the contract before priors, for older methods
    assert np.array_equal(lower, prior[0]) and np.array_equal(upper, prior.upper) and len(prior) == 2
    algorithm.reset(world, prior, np.random.default_rng(2))
    estimates = [algorithm.update(scan, delta) for scan, delta in zip(short_room.scans, short_room.deltas, strict=True)]
    assert np.all(np.isfinite(estimates))
    assert np.all(np.isnan(world.scan_problem(short_room.scans[0], prior).truth))


def test_a_tracker_composed_of_a_truth_reader_is_caught(short_room, doubles) -> None:
    """The control of the test above: relocalise-track whose global stage reads `problem.truth` gets NaN."""
    importlib.import_module("support.engine_doubles")  # registers truth-reader (the doubles fixture removes it)
    algorithm = create("relocalise-track", {"global": "truth-reader", "global_budget": 10})
    algorithm.reset(short_room.world(), short_room.tracking_box(), np.random.default_rng(2))
    try:
        pose = algorithm.update(short_room.scans[0], short_room.deltas[0])
    except ValueError:  # an objective that refuses a NaN pose
        return
    assert not np.all(np.isfinite(pose))


def test_a_sequential_method_that_takes_an_estimate_refuses_a_truth_centred_prior(short_room) -> None:
    from slambench.search.prior import Prior

    for name in SEQUENTIAL:
        cls = registered()[name]
        if not cls.takes_estimate:
            continue
        algorithm = make(name)
        truth = short_room.truth[0]
        prior = Prior.of_box(truth - 0.3, truth + 0.3, "truth")
        with pytest.raises(SlambenchError, match="centred on the truth"):
            algorithm.reset(short_room.world(), prior, np.random.default_rng(0))
