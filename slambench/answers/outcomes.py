"""What a run achieved, given the certified optimum E* of its problem: the run row's optimum_* and outcome columns.

`classify_outcome` names it:
- "solved": the run's pose is within the success thresholds of the ground truth;
- "optimum-elsewhere": not solved, but the run's exact E is at most E* x (1 + OUTCOME_TOLERANCE) (1%):
  the run reached the global minimum of E, which lies away from the truth, so the objective is
  ambiguous there, not the optimizer weak;
- "not-converged": neither.
"""

from __future__ import annotations

import math

import numpy as np

from slambench.answers.optimum import Optimum, optimum_errors
from slambench.store.schema import OUTCOMES

OUTCOME_TOLERANCE = 0.01  # a run within 1% of E* reached the global minimum
SOLVED, OPTIMUM_ELSEWHERE, NOT_CONVERGED = OUTCOMES


def outcome_columns(
    optimum: Optimum,
    truth: np.ndarray,
    run_translation_m: float,
    run_rotation_rad: float,
    run_exact_error: float,
    translation_threshold_m: float,
    rotation_threshold_rad: float,
) -> dict[str, float | str]:
    """The run row's optimum_* columns (E*, its certificate, its pose and that pose's errors) and `outcome`."""
    translation, rotation = optimum_errors(optimum, truth)
    return {
        "optimum_error": optimum.error,
        "optimum_gap": optimum.gap,
        "optimum_x": float(optimum.pose[0]),
        "optimum_y": float(optimum.pose[1]),
        "optimum_alpha": float(optimum.pose[2]),
        "optimum_translation_m": translation,
        "optimum_rotation_rad": rotation,
        "outcome": classify_outcome(
            run_translation_m,
            run_rotation_rad,
            run_exact_error,
            optimum,
            translation_threshold_m,
            rotation_threshold_rad,
        ),
    }


def classify_outcome(
    run_translation_m: float,
    run_rotation_rad: float,
    run_exact_error: float,
    optimum: Optimum,
    translation_threshold_m: float,
    rotation_threshold_rad: float,
) -> str:
    """ "solved", "optimum-elsewhere" or "not-converged" (see the module docstring)."""
    if run_translation_m <= translation_threshold_m and run_rotation_rad <= rotation_threshold_rad:
        return SOLVED
    if math.isfinite(run_exact_error) and run_exact_error <= optimum.error * (1.0 + OUTCOME_TOLERANCE):
        return OPTIMUM_ELSEWHERE
    return NOT_CONVERGED
