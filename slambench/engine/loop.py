"""The generation loop: set an algorithm up and step it until its budget, its generations or its own stop.

One loop for the runner and the algorithm tests, so that what is tested is what runs.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from slambench.algorithms.base import Algorithm, StepReport
from slambench.search.problem import Problem


def iterate(
    algorithm: Algorithm,
    problem: Problem,
    rng: np.random.Generator,
    *,
    population: int,
    generations: int,
    budget: int | None = None,
) -> Iterator[StepReport]:
    """Yield each step's report.

    Without a budget: `generations` steps, fewer when the algorithm finishes. With one: steps until the
    cumulative evaluations reach it (a method spending fewer than a population per step, like ICP, takes
    more steps than `generations`), or the algorithm finishes; a step that spends nothing ends the run,
    so the loop always ends. The algorithm is closed when the run ends, early or not.
    """
    algorithm.setup(
        problem, rng, population=population, budget=budget if budget is not None else generations * population
    )
    steps = 0
    spent = 0
    try:
        while True:
            report = algorithm.step()
            steps += 1
            yield report
            if algorithm.finished:
                return
            if budget is None:
                if steps >= generations:
                    return
            elif report.evaluations >= budget or report.evaluations <= spent:
                return
            spent = report.evaluations
    finally:
        # However the run ends (its own stop, an exception, a consumer that stops iterating), the
        # algorithm lets go of what it holds (a helper thread, for methods driven from one).
        algorithm.close()
