"""The 30-bit chromosome shared by SGA, QIGA and GAQPR, as in the authors' code.

Three 10-bit fields in the order x | y | alpha, plain binary (not Gray), most significant bit first;
field value v decodes to low + v * (high - low) / (2^10 - 1), so both ends of the box are reachable.
"""

from __future__ import annotations

import numpy as np

from slambench.algorithms.base import Algorithm, StepReport
from slambench.search.problem import Problem

FIELD_BITS = 10
CHROMOSOME_BITS = 3 * FIELD_BITS
FIELD_MAX = 2**FIELD_BITS - 1

# Place values, most significant bit first, as a (30, 3) block matrix: one float matrix product decodes
# a whole population (integers up to 1023 are exact in float64).
_PLACE_VALUES = np.kron(np.eye(3), 2.0 ** np.arange(FIELD_BITS - 1, -1, -1)[:, None])


def field_values(bits: np.ndarray) -> np.ndarray:
    """The integer of each field: bits (n, 30) of 0/1 -> (n, 3) integer values (as floats) in 0..1023."""
    return np.asarray(bits) @ _PLACE_VALUES


def decode(bits: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Poses (n, 3) of chromosomes (n, 30) in the box [lower, upper]."""
    return lower + field_values(bits) * ((upper - lower) / FIELD_MAX)


def random_bits(rng: np.random.Generator, population: int) -> np.ndarray:
    """A population of uniformly random chromosomes, (population, 30) booleans."""
    return rng.random((population, CHROMOSOME_BITS)) < 0.5


class BinaryCodedAlgorithm(Algorithm):
    """A method that searches over 30-bit chromosomes (SGA, QIGA, GAQPR): its poses always lie in the box.

    `evaluate(bits)` decodes and evaluates a population and keeps the best-so-far, replaced only by a
    strictly better individual, as in the authors' code.
    """

    stays_in_box = True

    def start_search(self, problem: Problem, rng: np.random.Generator) -> None:
        self.problem = problem
        self.rng = rng
        self.best_error = np.inf
        self.best_pose = np.full(3, np.nan)
        self.evaluations = 0

    def evaluate(self, bits: np.ndarray) -> tuple[np.ndarray, StepReport, int | None]:
        """(errors, this generation's report, index of the individual that became the best-so-far or None)."""
        poses = decode(bits, self.problem.lower, self.problem.upper)
        errors = self.problem.error(poses)
        self.evaluations += errors.size
        best = int(np.argmin(errors))
        improved = bool(errors[best] < self.best_error)
        if improved:
            self.best_error, self.best_pose = float(errors[best]), poses[best].copy()
        report = StepReport(
            best_error=float(errors[best]),
            mean_error=float(errors.mean()),
            best_so_far_error=self.best_error,
            best_so_far_pose=self.best_pose.copy(),
            evaluations=self.evaluations,
        )
        return errors, report, best if improved else None
