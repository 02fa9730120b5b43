"""Prior: what the robot believes before it looks, the one thing a method may read of where the answer is.

A problem's prior is its search box seen as a belief: an `estimate` (the box's centre) and a `spread` (the box's
half-widths), and where it comes from (`source`, maps.priors): `drawn` (the rule's start, the truth uniform in
the box), `start` / `box` (a user's own), `truth` (the paper's boxes, centred on the truth), `global` (the
map's extent) or `relative` (a box a method built around its own estimate: a tracker's prediction).

Methods that take an initial estimate (a filter's initial Gaussian, a matcher's window, a tracker's first box)
read `estimate` and `spread` here and declare `takes_estimate` (algorithms.base); they never read the truth, and
they are refused on a prior whose source is `truth` (`refuse_truth_centred`): there the estimate *is* the truth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from slambench.errors import SlambenchError

PRIOR_SOURCES = ("drawn", "start", "box", "truth", "global", "relative")


@dataclass(frozen=True)
class Prior:
    """The box (lower, upper) as a belief: its centre `estimate` (3,), its half-widths `spread` (3,), its `source`."""

    lower: np.ndarray
    upper: np.ndarray
    source: str

    @staticmethod
    def of_box(lower: np.ndarray, upper: np.ndarray, source: str) -> Prior:
        if source not in PRIOR_SOURCES:
            raise ValueError(f"unknown prior source {source!r}; known: {', '.join(PRIOR_SOURCES)}")
        return Prior(np.asarray(lower, dtype=float).copy(), np.asarray(upper, dtype=float).copy(), source)

    @property
    def estimate(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @property
    def spread(self) -> np.ndarray:
        return 0.5 * (self.upper - self.lower)

    @property
    def centred_on_truth(self) -> bool:
        return self.source == "truth"

    # A Prior unpacks and indexes as the (lower, upper) pair the sequential contract passed before it existed, so a
    # method written against that contract (`lower, upper = box`, `box[0]`) reads it unchanged.
    def __iter__(self):
        return iter((self.lower, self.upper))

    def __getitem__(self, index: int) -> np.ndarray:
        return (self.lower, self.upper)[index]

    def __len__(self) -> int:
        return 2


def refuse_truth_centred(prior: Prior, method: str, where: str) -> None:
    """Raise for a method that takes an initial estimate on a box centred on the truth (its estimate is the truth)."""
    if prior.centred_on_truth:
        raise SlambenchError(
            f"{method} takes an initial estimate, and the local box of {where} is centred on the truth (prior: truth, "
            "the paper's boxes): its estimate would be the answer; give the map the drawn prior (maps.priors)"
        )
