"""hybrid: its global stage is the standalone method bit for bit; ICP then never makes it worse."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.algorithms.hybrid import distinct_starts
from slambench.engine.loop import iterate
from slambench.errors import SlambenchError

BUDGET = 1500


def run_budget(algorithm, problem, seed, budget):
    rng = np.random.default_rng(seed)
    return list(iterate(algorithm, problem, rng, population=30, generations=math.ceil(budget / 30), budget=budget))


def near_truth(pose) -> bool:
    return bool(np.hypot(*(pose[:2] - [4.0, 3.0])) <= 0.2 and abs(pose[2] - 0.5) <= math.radians(2.0))


def test_defaults():
    config = create("hybrid").config
    assert (config.global_method, config.switch, config.local, config.global_params) == ("pso", 2 / 3, "icp", {})


@pytest.mark.parametrize(
    "params", [{}, {"global": "sga", "switch": 0.5}, {"global": "de", "global_params": {"strategy": "rand1bin"}}]
)
def test_the_global_stage_is_bit_identical_to_the_method_alone(params, small_problem, trace):
    hybrid = create("hybrid", params)
    reports = run_budget(hybrid, small_problem("global"), 5, BUDGET)
    alone = run_budget(
        create(hybrid.config.global_method, hybrid.config.global_params),
        small_problem("global"),
        5,
        round(hybrid.config.switch * BUDGET),
    )
    np.testing.assert_array_equal(trace(reports[: len(alone)]), trace(alone))
    assert len(reports) > len(alone)  # and the local stage followed


def test_icp_starts_from_the_global_best_then_from_distinct_next_best_poses(small_problem):
    hybrid = create("hybrid", {"local_params": {"tolerance": 1e-2}})
    reports = run_budget(hybrid, small_problem("global"), 1, BUDGET)
    global_best = reports[round(2 / 3 * BUDGET) // 30 - 1].best_so_far_pose
    starts = np.array(hybrid.restarts.starts)
    np.testing.assert_array_equal(starts[0], global_best)
    assert len(starts) > 1
    gaps = np.hypot(*(starts[:, None, :2] - starts[None, :, :2]).T)
    turns = np.abs(np.angle(np.exp(1j * (starts[:, None, 2] - starts[None, :, 2]))))
    distinct = (gaps > 0.5) | (turns > 0.1)
    assert distinct[~np.eye(len(starts), dtype=bool)].all()


def test_distinct_starts_go_by_error_and_skip_near_poses():
    poses = np.array([[0, 0, 0], [0.1, 0, 0], [5, 5, 0], [0, 0, 1.0], [9, 9, 0]], dtype=float)
    errors = np.array([1.0, 0.5, 3.0, 2.0, 0.1])
    starts = list(distinct_starts(poses[1], poses, errors, 0.5, 0.1))
    np.testing.assert_array_equal(np.array(starts), poses[[1, 4, 3, 2]])


def test_it_stops_and_says_so_when_the_distinct_starts_run_out(small_problem):
    problem = small_problem("local")  # a box narrower than the distinct radius: one start only
    hybrid = create("hybrid", {"distinct_m": 1.0, "distinct_rad": 1.0})
    reports = run_budget(hybrid, problem, 0, BUDGET)
    assert hybrid.finished and len(hybrid.restarts.starts) == 1
    assert reports[-1].evaluations == problem.evaluations < BUDGET


def test_it_succeeds_at_least_as_often_as_its_global_stage(small_problem):
    hybrid_successes = global_successes = 0
    for seed in range(8):
        hybrid_pose = run_budget(create("hybrid"), small_problem("global"), seed, BUDGET)[-1].best_so_far_pose
        alone_pose = run_budget(create("pso"), small_problem("global"), seed, 1000)[-1].best_so_far_pose
        hybrid_successes += near_truth(hybrid_pose)
        global_successes += near_truth(alone_pose)
    assert hybrid_successes >= global_successes and hybrid_successes > 0


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"global": "icp"}, "not a registered population method"),
        ({"global": "hybrid"}, "not a registered population method"),
        ({"global": "psoo"}, "psoo"),
        ({"global_params": {"vmaxx": 1.0}}, "vmaxx"),
        ({"local_params": {"variant": "exotic"}}, "variant"),
        ({"switch": 1.0}, "switch"),
    ],
)
def test_bad_stage_parameters_are_refused(params, message):
    with pytest.raises(SlambenchError, match=message):
        create("hybrid", params)
