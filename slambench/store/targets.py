"""The standard targets of the fixed-target and fixed-budget analysis, and the run-row columns that store each
run's first hitting time of each (pure data: the engine fills the columns, analysis.targets reads them).

A pose target is met by a generation whose best-so-far pose is within a translation and a rotation threshold of
the ground truth; an E target by a best-so-far E <= E* (1 + eps), for runs whose instance has a known certified
optimum E*. Per target a run row carries, null where the run never met it:
    hit_generation_<target>    the 1-based generation of the first hit (the hit itself: evaluations may be null)
    hit_evaluations_<target>   its cumulative evaluations (null for a method that counts none)
    hit_cpu_s_<target>         its cumulative CPU seconds of the search (a timing column: machine-dependent)
for <target> one of 100cm_10deg, 50cm_5deg, 20cm_2deg, 5cm_1deg (POSE_TARGETS), `success` (the grid's success
thresholds, recorded in success_translation_m and success_rotation_deg) and e_100pct, e_10pct, e_1pct
(ERROR_TARGETS, eps 1, 0.1 and 0.01). At each of FIXED_BUDGETS: success_at_<b>_evaluations and
translation_error_m_at_<b>_evaluations, of the best-so-far pose of the last generation within b evaluations
(null: no generation within b). At the run's end these are the row's own success and translation_error_m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoseTarget:
    translation_m: float
    rotation_deg: float

    @property
    def name(self) -> str:
        return f"{self.translation_m:g} m, {self.rotation_deg:g} deg"

    @property
    def column_key(self) -> str:
        return f"{round(self.translation_m * 100):d}cm_{self.rotation_deg:g}deg".replace(".", "p")

    def met(self, translation_m: np.ndarray, rotation_rad: np.ndarray, error: np.ndarray, optimum: np.ndarray):
        # <=, as the runner judges `success`; NaN errors (no pose) never meet a target.
        return (translation_m <= self.translation_m) & (rotation_rad <= np.radians(self.rotation_deg))


@dataclass(frozen=True)
class ErrorTarget:
    eps: float

    @property
    def name(self) -> str:
        return f"E <= E* (1 + {self.eps:g})"

    @property
    def column_key(self) -> str:
        return f"e_{self.eps * 100:g}pct".replace(".", "p")

    def met(self, translation_m: np.ndarray, rotation_rad: np.ndarray, error: np.ndarray, optimum: np.ndarray):
        return error <= optimum * (1.0 + self.eps)  # NaN optimum (unknown E*): never, and such rows are dropped


Target = PoseTarget | ErrorTarget

POSE_TARGETS = (PoseTarget(1.0, 10.0), PoseTarget(0.5, 5.0), PoseTarget(0.2, 2.0), PoseTarget(0.05, 1.0))
ERROR_TARGETS = (ErrorTarget(1.0), ErrorTarget(0.1), ErrorTarget(0.01))
FIXED_BUDGETS = (100, 1000)  # and each cell's full budget
DEFAULT_SUCCESS = PoseTarget(0.2, 2.0)

SUCCESS_KEY = "success"  # the <target> of the grid's success thresholds
SUCCESS_THRESHOLD_COLUMNS = ("success_translation_m", "success_rotation_deg")  # what `success` columns judge by


@dataclass(frozen=True)
class HitColumns:
    """The run-row columns of one target's first hit."""

    generation: str
    evaluations: str
    cpu_s: str


def hit_columns(key: str) -> HitColumns:
    """The columns of the target whose column key (PoseTarget.column_key, ErrorTarget.column_key or SUCCESS_KEY)
    is `key`."""
    return HitColumns(f"hit_generation_{key}", f"hit_evaluations_{key}", f"hit_cpu_s_{key}")


@dataclass(frozen=True)
class BudgetColumns:
    """The run-row columns of the best-so-far pose at one fixed budget."""

    success: str
    translation_error_m: str


def budget_columns(budget: int) -> BudgetColumns:
    return BudgetColumns(f"success_at_{budget}_evaluations", f"translation_error_m_at_{budget}_evaluations")


STORED_TARGET_KEYS = (*(t.column_key for t in POSE_TARGETS), SUCCESS_KEY, *(t.column_key for t in ERROR_TARGETS))
HIT_CPU_COLUMNS = tuple(hit_columns(key).cpu_s for key in STORED_TARGET_KEYS)
