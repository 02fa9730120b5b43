"""Random search draws its poses uniformly in the box, a population per step."""

from __future__ import annotations

import numpy as np
from scipy import stats

from slambench.algorithms.base import create


def test_poses_are_uniform_in_the_box(small_problem):
    problem = small_problem("global")
    seen = []
    original = problem.error

    def recording(poses):
        seen.append(poses.copy())
        return original(poses)

    problem.error = recording
    search = create("random")
    search.setup(problem, np.random.default_rng(0), population=30)
    for _ in range(40):
        search.step()
    poses = np.concatenate(seen)
    assert poses.shape == (1200, 3) and all(batch.shape == (30, 3) for batch in seen)
    assert np.all(poses >= problem.lower) and np.all(poses <= problem.upper)
    relative = (poses - problem.lower) / (problem.upper - problem.lower)
    for axis in range(3):  # each coordinate uniform on its side of the box (Kolmogorov-Smirnov, fixed seed)
        assert stats.kstest(relative[:, axis], "uniform").pvalue > 0.01
    assert abs(np.corrcoef(relative.T)[np.triu_indices(3, 1)]).max() < 0.1  # and independent of one another


def test_the_best_so_far_is_the_best_pose_drawn(small_problem, run):
    problem = small_problem("global")
    reports = run(create("random"), problem, 5, 20)
    assert reports[-1].best_so_far_error == min(r.best_error for r in reports)
