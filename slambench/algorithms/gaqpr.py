"""GA on the quantum probability representation (Li and Zhuang 2002), as the paper's authors ran it.

QIGA (same table, same start) plus, once per generation with probability pc, an exchange between two
distinct random individuals i and j: their observed strings are swapped, each of the two is rotated
again against the stored best with its partner's bits but its own error, and the strings are swapped
back. There is no mutation. (The original paper's own operators, with a target per individual, could
not be confirmed from its text and are not offered.)
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from slambench.algorithms.base import register
from slambench.algorithms.qiga import QuantumInspiredGA, rotate
from slambench.algorithms.space import Tune


@register("gaqpr")
class QuantumProbabilityGA(QuantumInspiredGA):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(QuantumInspiredGA.Params):
        pc: Annotated[float, Tune()] = Field(
            0.7, ge=0.0, le=1.0, description="probability of the exchange in a generation"
        )

    last_exchange: tuple[int, int] | None = None  # the pair exchanged in the latest generation, if any

    def update_qubits(self, errors: np.ndarray) -> None:
        super().update_qubits(errors)
        self.last_exchange = None
        population = self.bits.shape[0]
        # pc = 0 draws nothing, so that the run is then exactly QIGA's.
        if population >= 2 and self.config.pc > 0 and self.rng.random() < self.config.pc:
            first, other = self.rng.integers(population), self.rng.integers(population - 1)
            pair = np.array([first, other + (other >= first)])  # two distinct, uniformly
            self.exchange(pair, errors)
            self.last_exchange = (int(pair[0]), int(pair[1]))

    def exchange(self, pair: np.ndarray, errors: np.ndarray) -> None:
        swapped = pair[::-1]
        # Done literally, as the authors do: swap, rotate, swap back (the strings end up unchanged).
        self.bits[pair] = self.bits[swapped]
        better = errors[pair] <= self.best_error
        self.a[pair], self.b[pair] = rotate(
            self.a[pair], self.b[pair], self.bits[pair], self.best_bits, better, self.table, self.rng
        )
        self.bits[pair] = self.bits[swapped]
