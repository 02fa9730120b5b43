"""The best-so-far of a run and the report of each generation, for the methods that see plain (poses, errors)."""

from __future__ import annotations

import numpy as np

from slambench.algorithms.base import StepReport


class BestSoFar:
    """Keeps the best pose evaluated so far (replaced only by a strictly better one) and the evaluation count."""

    def __init__(self) -> None:
        self.error = np.inf
        self.pose = np.full(3, np.nan)
        self.evaluations = 0

    def report(self, poses: np.ndarray, errors: np.ndarray, evaluations: int | None = None) -> StepReport:
        """Take one generation's poses (n, 3) and errors (n,) into account and report it.

        `evaluations` is what the generation cost when that is not one per pose (ICP: two per iteration).
        """
        self.evaluations += errors.size if evaluations is None else evaluations
        best = int(np.argmin(errors))
        if errors[best] < self.error:
            self.error, self.pose = float(errors[best]), np.array(poses[best], dtype=float)
        return StepReport(
            best_error=float(errors[best]),
            mean_error=float(np.mean(errors)),
            best_so_far_error=self.error,
            best_so_far_pose=self.pose.copy(),
            evaluations=self.evaluations,
        )
