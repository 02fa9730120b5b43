"""Goldberg's simple genetic algorithm on the 30-bit coding, as the paper's authors ran it.

Each generation: evaluate, record, then roulette selection on shifted fitness, one-point crossover
in random pairs, per-bit mutation. No elitism: the best individual can be lost (the best-so-far is
only recorded, never reinserted).
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from slambench.algorithms.base import AlgorithmParams, StepReport, register
from slambench.algorithms.binary import BinaryCodedAlgorithm, random_bits
from slambench.algorithms.space import Tune
from slambench.search.problem import Problem


def roulette_select(errors: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Indices of len(errors) spins of a wheel weighted by E_max - E_i (the worst gets weight 0).

    When every weight is 0 (all errors equal) the population is kept as it is.
    """
    cumulative = np.cumsum(errors.max() - errors)
    if not cumulative[-1] > 0:
        return np.arange(errors.size)
    # Spins in [0, cumulative[-1]) and side="right": a spin lands in slot i only where
    # cumulative[i - 1] <= spin < cumulative[i], never in a zero-width slot (the worst individuals).
    return np.searchsorted(cumulative, rng.random(errors.size) * cumulative[-1], side="right")


def mating_pairs(population: int, rng: np.random.Generator, crossover_rate: float) -> np.ndarray:
    """(k, 2) indices of the pairs that cross over.

    Each individual joins the pool with probability `crossover_rate`; an odd pool gets one random
    non-member (or, if everyone is in, loses one at random); the pool is then paired at random.
    """
    membership, order = rng.random((2, population))
    in_pool = membership < crossover_rate
    if in_pool.sum() % 2:
        # The extra (or dropped) individual is the first of the random order among the candidates;
        # the pairing below stays uniform because members' keys are independent of who they are.
        candidates = np.flatnonzero(~in_pool) if not in_pool.all() else np.arange(population)
        chosen = candidates[np.argmin(order[candidates])]
        in_pool[chosen] = not in_pool[chosen]
    pool = np.flatnonzero(in_pool)
    return pool[np.argsort(order[pool])].reshape(-1, 2)


def one_point_crossover(bits: np.ndarray, pairs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Children p1[:c] + p2[c:] and p2[:c] + p1[c:] in place of each pair, cut c uniform in {0..L-2}.

    c = 0 swaps the two strings whole, as in the authors' code.
    """
    length = bits.shape[1]
    cuts = rng.integers(0, length - 1, size=pairs.shape[0])
    first, second = bits[pairs[:, 0]], bits[pairs[:, 1]]
    head = np.arange(length) < cuts[:, None]
    children = bits.copy()
    children[pairs[:, 0]] = np.where(head, first, second)
    children[pairs[:, 1]] = np.where(head, second, first)
    return children


def mutate(bits: np.ndarray, rng: np.random.Generator, mutation_rate: float) -> np.ndarray:
    """Every bit flipped independently with probability `mutation_rate`."""
    return bits ^ (rng.random(bits.shape) < mutation_rate)


@register("sga")
class SimpleGA(BinaryCodedAlgorithm):
    version = "1"  # bump when a run with the same parameters and seed could change

    class Params(AlgorithmParams):
        pc: Annotated[float, Tune()] = Field(0.9, ge=0.0, le=1.0, description="crossover probability per individual")
        pm: Annotated[float, Tune(1e-4, 0.05, log=True)] = Field(
            0.001, ge=0.0, le=1.0, description="mutation probability per bit"
        )

    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None:
        self.start_search(problem, rng)
        self.bits = random_bits(rng, population)

    def step(self) -> StepReport:
        errors, report, _ = self.evaluate(self.bits)
        self.bits = self.next_generation(errors)
        return report

    def next_generation(self, errors: np.ndarray) -> np.ndarray:
        parents = self.bits[roulette_select(errors, self.rng)]
        pairs = mating_pairs(parents.shape[0], self.rng, self.config.pc)
        children = one_point_crossover(parents, pairs, self.rng)
        return mutate(children, self.rng, self.config.pm)
