"""Quantum-inspired GA (Han and Kim 2000, "Genetic quantum algorithm"), as the paper's authors ran it.

Each individual is 30 qubits (a, b), a^2 + b^2 = 1, all starting at (1/sqrt 2, 1/sqrt 2). Every
generation each qubit is observed afresh (bit 1 with probability b^2), the population is evaluated,
the stored best is replaced only by a strictly better one, and every qubit is rotated by an angle
looked up from (observed bit, stored best's bit, individual at least as good as the best, sign case).

`table: han2000` is the authors' table (made for the knapsack problem: it reinforces 1-bits even in
worse individuals, which biases decoded values upward; kept on purpose). `table: qea2002` is the
later QEA table of Han and Kim 2002 with its two non-zero angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Annotated, Literal

import numpy as np

from slambench.algorithms.base import AlgorithmParams, StepReport, register
from slambench.algorithms.binary import CHROMOSOME_BITS, BinaryCodedAlgorithm
from slambench.algorithms.space import Tune
from slambench.search.problem import Problem

RANDOM_SIGN = 2  # marks a table cell whose sign is drawn as +-1 with equal probability


@dataclass(frozen=True)
class RotationTable:
    """Rotation angles by row 4 * observed bit + 2 * best's bit + (individual at least as good as best).

    angles: (8,) in radians; signs: (8, 4) of -1, 0, +1 or RANDOM_SIGN per sign case. The rotation
    looks up cos and sin of the signed angle directly, by cell 4 * row + case.
    """

    angles: np.ndarray
    signs: np.ndarray

    @staticmethod
    def from_rows(rows: list[tuple[float, tuple[int, int, int, int]]]) -> RotationTable:
        return RotationTable(np.pi * np.array([angle for angle, _ in rows]), np.array([s for _, s in rows]))

    @cached_property
    def cells(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(cos, sin, random) per cell: the sin of a RANDOM_SIGN cell is that of +angle, to be signed."""
        random = self.signs == RANDOM_SIGN
        signed = np.where(random, 1, self.signs) * self.angles[:, None]
        return np.cos(signed).ravel(), np.sin(signed).ravel(), random.ravel()


R = RANDOM_SIGN
TABLES = {
    # rows (x, best, better): (0,0,no) (0,0,yes) (0,1,no) (0,1,yes) (1,0,no) (1,0,yes) (1,1,no) (1,1,yes)
    "han2000": RotationTable.from_rows(
        [
            (0.0, (0, 0, 0, 0)),
            (0.0, (0, 0, 0, 0)),
            (0.0, (0, 0, 0, 0)),
            (0.05, (-1, +1, R, 0)),
            (0.01, (-1, +1, R, 0)),
            (0.025, (+1, -1, 0, R)),
            (0.005, (+1, -1, 0, R)),
            (0.025, (+1, -1, 0, R)),
        ]
    ),
    # Only a worse individual moves, towards the best's bit: (0,1,no) towards 1, (1,0,no) towards 0.
    "qea2002": RotationTable.from_rows(
        [
            (0.0, (0, 0, 0, 0)),
            (0.0, (0, 0, 0, 0)),
            (0.01, (+1, -1, 0, R)),
            (0.0, (0, 0, 0, 0)),
            (0.01, (-1, +1, R, 0)),
            (0.0, (0, 0, 0, 0)),
            (0.0, (0, 0, 0, 0)),
            (0.0, (0, 0, 0, 0)),
        ]
    ),
}
del R


def observe(b: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Bits of one observation: each is 1 with probability b^2, independently."""
    return rng.random(b.shape) < np.square(b)


def rotate(
    a: np.ndarray,
    b: np.ndarray,
    observed: np.ndarray,
    best_bits: np.ndarray,
    better: np.ndarray,
    table: RotationTable,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Qubits (a, b) of shape (n, L) rotated by the table's angle for each bit.

    observed: (n, L) bits; best_bits: (L,) the stored best; better: (n,) E(individual) <= E(best).
    """
    product = a * b
    # Sign case: a*b > 0 -> 0, a*b < 0 -> 1, a = 0 -> 2, b = 0 -> 3 (a qubit is never (0, 0)).
    case = np.where(product != 0, product < 0, 2 + (a != 0))
    cell = 16 * observed + (8 * best_bits + 4 * better[:, None]) + case  # 4 * row + case
    cos_table, sin_table, random_table = table.cells
    cos, sin = cos_table[cell], sin_table[cell]
    random = random_table[cell]
    if random.any():
        sin[random] *= 2 * rng.integers(0, 2, size=int(random.sum())) - 1
    return cos * a - sin * b, sin * a + cos * b


@register("qiga")
class QuantumInspiredGA(BinaryCodedAlgorithm):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        table: Annotated[Literal["han2000", "qea2002"], Tune()] = "han2000"

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.start_search(problem, rng)
        self.table = TABLES[self.config.table]
        self.a = np.full((population, CHROMOSOME_BITS), np.sqrt(0.5))
        self.b = self.a.copy()
        self.bits = np.zeros((population, CHROMOSOME_BITS), dtype=bool)
        self.best_bits = np.zeros(CHROMOSOME_BITS, dtype=bool)

    def step(self) -> StepReport:
        self.bits = observe(self.b, self.rng)
        errors, report, new_best = self.evaluate(self.bits)
        if new_best is not None:
            self.best_bits = self.bits[new_best].copy()
        self.update_qubits(errors)
        return report

    def update_qubits(self, errors: np.ndarray) -> None:
        better = errors <= self.best_error
        self.a, self.b = rotate(self.a, self.b, self.bits, self.best_bits, better, self.table, self.rng)
