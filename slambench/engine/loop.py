"""The generation loop: set an algorithm up and step it until its budget, its generations or its own stop.

One loop for the runner and the algorithm tests, so that what is tested is what runs.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from slambench.algorithms.base import Algorithm, StepReport
from slambench.engine.cpu_time import SearchClock
from slambench.search.problem import Problem


@dataclass
class RunEnd:
    """Why `iterate` returned (one of store.schema.STOPS); None while the run goes on or if a step raised."""

    reason: str | None = None


def iterate(
    algorithm: Algorithm,
    problem: Problem,
    rng: np.random.Generator,
    *,
    population: int,
    generations: int | None,
    budget: int | None = None,
    time_budget_s: float | None = None,
    clock: SearchClock | None = None,
    end: RunEnd | None = None,
) -> Iterator[StepReport]:
    """Yield each step's report.

    Without a budget: `generations` steps, fewer when the algorithm finishes. With one: steps until the
    cumulative evaluations reach it (a method spending fewer than a population per step, like ICP, takes
    more steps than `generations`), or the algorithm finishes; a step that spends nothing ends the run,
    so the loop always ends. With `time_budget_s` as well (or alone, `generations` and `budget` None): also
    stops after the first step at which the CPU seconds of the search (`clock.search_s`, setup not counted)
    reach it; the run overruns it by at most that step (see Algorithm.long_steps). The algorithm is set up
    with the evaluation budget, or generations x population, or None under a time budget alone. `clock`
    (a fresh one if None) accumulates the CPU seconds of setup() and of the steps, for the caller to read;
    `end` (if given) is told why the run ended. The algorithm is closed when the run ends, early or not.
    """
    clock = clock if clock is not None else SearchClock()
    end = end if end is not None else RunEnd()
    budget_for_setup = generations * population if budget is None and generations is not None else budget
    with clock.setup(algorithm):
        algorithm.setup(problem, rng, population=population, budget=budget_for_setup)
    steps = 0
    spent = 0
    try:
        while True:
            with clock.step(algorithm):
                report = algorithm.step()
            steps += 1
            yield report
            # The grid's rule first: a run whose end coincides with its limit was cut by it (censored), whatever the
            # method says of itself (de plans its iterations from the budget; csm and bnb stop when the next step
            # would overrun it: `budget_spent`); only an end short of every limit is the method's own.
            if time_budget_s is not None and clock.search_s >= time_budget_s:
                end.reason = "time"
                return
            if budget is None:
                if generations is not None and steps >= generations:
                    end.reason = "generations"
                    return
            elif report.evaluations >= budget or (algorithm.finished and algorithm.budget_spent):
                end.reason = "budget"
                return
            if algorithm.finished:
                end.reason = "finished"
                return
            if budget is not None and report.evaluations <= spent:
                end.reason = "stalled"
                return
            spent = report.evaluations
    finally:
        # However the run ends (its own stop, an exception, a consumer that stops iterating), the
        # algorithm lets go of what it holds (a helper thread, for methods driven from one).
        algorithm.close()
