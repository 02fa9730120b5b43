"""bnb's local refinement (IRLS ICP on the exact E, compiled): it finds a pose that matches exactly, never raises
E, stays in its box and its budget, under every kernel; and the one-pose E is the KD-tree's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.objective_maps import room_map

import slambench
from slambench.algorithms.bnb_bounds import ExactEnergy
from slambench.search import bound_grids
from slambench.search.kernels import parse_kernel
from slambench.search.objective import ExactObjective

KERNELS = ["squared", {"name": "truncated", "c": 0.3}, {"name": "huber", "delta": 0.1}, {"name": "cauchy", "c": 0.2},
           "likelihood"]  # fmt: skip


@pytest.fixture(scope="module")
def real():
    return slambench.load_problem("real", "global", objective="exact")


def energy_under(problem, kernel) -> ExactEnergy:
    kernel = parse_kernel(kernel).resolved(30.0)
    exact = ExactObjective(problem.map_points, problem.scan_points, kernel)
    problem = dataclasses.replace(problem, objective=exact, exact=exact, kernel=kernel)
    return ExactEnergy(problem, bound_grids.grids_for(problem.map_points, 0.05)[0]), exact


def test_a_scan_of_map_points_is_matched_exactly():
    # every seventh point of the room seen from `truth`: E is 0 there, and ICP from a centimetre and 0.1 degree off
    # (within half the 5 cm sampling: farther, it pairs points with the next sample) gets there
    room = room_map()
    truth = np.array([3.7, 2.9, 0.4])
    c, s = np.cos(truth[2]), np.sin(truth[2])
    scan = (room[::7] - truth[:2]) @ np.array([[c, -s], [s, c]])
    exact = ExactObjective(room, scan)
    problem = dataclasses.replace(
        slambench.load_problem("artificial", "global", objective="exact"),
        map_points=room, scan_points=scan, objective=exact, exact=exact, lower=truth - 1, upper=truth + 1,
    )  # fmt: skip
    energy = ExactEnergy(problem, bound_grids.grids_for(room, 0.05)[0])
    assert energy.at(truth) == pytest.approx(0.0, abs=1e-20)
    pose, value, spent = energy.refine(
        truth + [0.01, -0.008, np.radians(0.1)], problem.lower, problem.upper, 400, 1e-12
    )
    assert value < 1e-20 and spent <= 400
    np.testing.assert_allclose(pose, truth, atol=1e-9)


@pytest.mark.parametrize("kernel", KERNELS, ids=str)
def test_the_refinement_never_raises_e_and_stays_in_its_box_and_budget(real, kernel):
    energy, exact = energy_under(real, kernel)
    rng = np.random.default_rng(5)
    for _ in range(25):
        start = real.truth + rng.normal(0, [0.3, 0.3, 0.1])
        lower, upper = start - [0.2, 0.2, 0.05], start + [0.2, 0.2, 0.05]  # a box the minimum may lie outside of
        limit = int(rng.integers(2, 60))
        pose, value, spent = energy.refine(start, lower, upper, limit, 1e-9)
        assert 1 <= spent <= limit
        assert np.all(pose >= lower) and np.all(pose <= upper)
        assert value <= float(exact(start[None, :])[0]) * (1 + 1e-12)
        assert value == pytest.approx(float(exact(pose[None, :])[0]), rel=1e-9)


def test_one_pose_e_is_the_kd_trees(real):
    energy, exact = energy_under(real, "squared")
    rng = np.random.default_rng(2)
    poses = np.concatenate(
        [real.truth + rng.normal(0, [0.1, 0.1, 0.05], (50, 3)), real.lower - 2 + rng.random((50, 3)) * 20]
    )
    np.testing.assert_allclose([energy.at(p) for p in poses], exact(poses), rtol=1e-9)


@pytest.mark.parametrize("kernel", KERNELS[:3], ids=str)
def test_the_least_energies_are_the_first_of_every_poses_e_sorted(real, kernel):
    # what the final lattice's refinement starts from: the same poses and E as sorting every pose's E (stable:
    # ties go to the earlier pose, so the repeated poses test them)
    energy, _ = energy_under(real, kernel)
    rng = np.random.default_rng(9)
    poses = real.truth + rng.uniform(-1, 1, (300, 3)) * [0.05, 0.05, np.radians(0.5)]
    poses = np.concatenate([poses, poses[::7]])
    every = energy(poses)
    for count in (1, 3, 10):
        chosen, values = energy.least(poses, count)
        expected = np.argsort(every, kind="stable")[:count]
        assert chosen.tolist() == expected.tolist()
        np.testing.assert_allclose(values, every[expected], rtol=1e-12)
    chosen, values = energy.least(poses[:2], 3)  # fewer poses than asked for
    assert sorted(chosen.tolist()) == [0, 1] and len(values) == 2
