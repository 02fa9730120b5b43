"""The sequential method contract: a robot localising from a stream of scans and the odometry between them.

A sequential method is registered like every other (`@register`, a `Params` model, a `version`) and built the same
way: its constructor only validates and stores its parameters. A run of it is then

1. `reset(world, box, rng)`: the method starts afresh on a map it sees through `world` (a
   slambench.search.sequence.SequenceWorld: distances to the map, E of a scan at poses, single-scan problems on the
   map), knowing only that the robot starts somewhere in `box`: the engine passes the window's prior (a
   slambench.search.prior.Prior: lower, upper, its estimate the box's centre, its spread the half-widths; the
   tracking problem's local box around a start drawn away from the first scan's truth, the kidnapped problem's
   whole map), a caller may pass a (lower, upper) pair; `as_prior(box)` reads either. A method that starts from
   the estimate declares `takes_estimate` and is refused on a truth-centred prior. All its randomness comes from
   `rng`.
2. `update(scan, odometry_delta) -> pose`, once per scan in time order: `scan` is the scan's points (k, 2) in the
   robot frame, `odometry_delta` (3,) the robot's motion since the previous scan as its odometry measured it, in the
   frame of the previous odometry pose (dx, dy, dalpha; zeros for the first scan). It returns its estimate of the
   robot's pose at this scan (3,), in the map's frame. Every evaluation of E or of a scan point's distance it
   spends goes through `world`, which counts it (`world.evaluations`).
3. `close()` as for single-scan methods.

The engine (slambench.engine.sequence_run) stores each update as a generation row (the estimate, its error against
the truth, the cumulative evaluations and CPU seconds) and the run's tracking figures in the run row. A method never
sees the truth. `candidates()` may return the poses the method currently weighs (its particles, a global stage's
best poses), for the track figures; None when it has none to show.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from slambench.algorithms.base import Algorithm, StepReport
from slambench.search.prior import Prior

if TYPE_CHECKING:
    from slambench.search.sequence import SequenceWorld

Box = Prior | tuple[np.ndarray, np.ndarray]


def as_prior(box: Box) -> Prior:
    """The reset box as a Prior: the engine's as it is, a (lower, upper) pair as a box of unknown origin."""
    if isinstance(box, Prior):
        return box
    return Prior.of_box(box[0], box[1], "box")


class SequentialAlgorithm(Algorithm):
    """Base of the methods that localise from a stream (the module docstring is their contract)."""

    sequential: ClassVar[bool] = True
    population_method: ClassVar[bool] = False

    @abstractmethod
    def reset(self, world: SequenceWorld, box: Box, rng: np.random.Generator) -> None: ...

    @abstractmethod
    def update(self, scan: np.ndarray, odometry_delta: np.ndarray) -> np.ndarray: ...

    def candidates(self) -> np.ndarray | None:
        """The poses (c, 3) the method weighs now, for figures; None by default."""
        return None

    # A sequential method is not stepped over one frozen scan: the single-scan loop refuses it.
    def setup(self, problem, rng, population=30, budget=None) -> None:  # type: ignore[no-untyped-def]
        raise TypeError(f"{self.name!r} localises from a sequence: give it the problems tracking or kidnapped")

    def step(self) -> StepReport:
        raise TypeError(f"{self.name!r} localises from a sequence: give it the problems tracking or kidnapped")


def is_sequential(cls: type[Algorithm]) -> bool:
    """Whether the class registered under a name localises from sequences (SequentialAlgorithm's contract)."""
    return bool(getattr(cls, "sequential", False))
