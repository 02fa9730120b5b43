"""A trial's verdict on the training instances, as one number Optuna maximises: success first, then ERT.

The benchmark ranks by success rate, then by ERT to the success target (analysis.ranking). One number that orders
trials the same way: score = (successes + 1 / (1 + ERT / B)) / runs, with B the runs' budget (evaluations, or
CPU seconds of a time-first grid) and ERT pooled over every run of the trial (COCO's: all spent, over the hits), a
run counted as a hit by its final pose, as the successes are (analysis.targets.final_success_hits).
The ERT term lies in [0, 1), so one more success always outweighs any ERT, and among equal successes the lower
ERT scores higher; without a success the score is 0. Failed runs count as unsuccessful runs, as in the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pandas as pd

from slambench.analysis.load import run_succeeded
from slambench.analysis.targets import PoseTarget, ert_of, final_success_hits, hitting_times


@dataclass(frozen=True)
class Verdict:
    successes: int
    runs: int
    ert: float  # in evaluations, or in CPU seconds for a time-first grid (`in_seconds`)
    scale: float  # B: the runs' budget in ERT's unit
    in_seconds: bool

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs if self.runs else 0.0

    @property
    def score(self) -> float:
        if not self.runs:
            return 0.0
        tie = 0.0 if not math.isfinite(self.ert) else 1.0 / (1.0 + self.ert / self.scale)
        return (self.successes + tie) / self.runs

    def describe(self) -> str:
        unit = "s" if self.in_seconds else "evaluations"
        ert = f"{self.ert:.3g} {unit}" if math.isfinite(self.ert) else "inf"
        return f"{self.successes}/{self.runs} successes, ERT {ert}"


def verdict_of(runs: pd.DataFrame, success: PoseTarget, scale: float, in_seconds: bool) -> Verdict:
    """The verdict of `runs` (a loaded folder's runs, optional columns filled) against the success target."""
    if runs.empty:
        return Verdict(0, 0, math.inf, scale, in_seconds)
    hits = final_success_hits(hitting_times(runs, (success,)))
    ert, _, _ = ert_of(hits, "spent_s" if in_seconds else "spent")
    successes = int(run_succeeded(runs).sum())
    return Verdict(successes, len(runs), float(ert), scale, in_seconds)
