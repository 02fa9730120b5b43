"""A finished run's first hitting times of the standard targets and its values at the fixed budgets, from its
generation rows, as run-row columns (store.targets names them and says what they mean).

Computed in the worker at the end of the run, so that the report reads one row per run instead of the
generations. The rules are analysis.targets' (which falls back to the same computation on the generations of
folders stored without these columns): a generation meets a target by its best-so-far pose or E; the hit is the
first generation that does; at a fixed budget b the pose is that of the last generation within b evaluations.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from slambench.store.targets import (
    ERROR_TARGETS,
    FIXED_BUDGETS,
    POSE_TARGETS,
    SUCCESS_KEY,
    SUCCESS_THRESHOLD_COLUMNS,
    PoseTarget,
    Target,
    budget_columns,
    hit_columns,
)


def target_columns(rows: Sequence[Any], success: PoseTarget, optimum_error: float | None) -> dict[str, Any]:
    """The columns of an ok run whose generation rows (engine.one_run.Generation, in order) are `rows`, judged
    against the grid's `success` thresholds and the run's E* (None where unknown: no E target is met)."""
    translation = np.array([row.translation_error_m for row in rows], dtype=float)
    rotation = np.array([row.rotation_error_rad for row in rows], dtype=float)
    error = np.array([row.best_so_far_error for row in rows], dtype=float)
    optimum = np.full(len(rows), np.nan if optimum_error is None else float(optimum_error))
    measures = (translation, rotation, error, optimum)
    targets: list[tuple[str, Target]] = [(target.column_key, target) for target in POSE_TARGETS]
    targets += [(SUCCESS_KEY, success)] + [(target.column_key, target) for target in ERROR_TARGETS]
    columns = no_target_columns(success)
    for key, target in targets:
        names = hit_columns(key)
        met = np.flatnonzero(target.met(*measures))
        first = rows[met[0]] if met.size else None
        columns[names.generation] = None if first is None else int(first.generation)
        columns[names.evaluations] = None if first is None else first.evaluations
        columns[names.cpu_s] = None if first is None else float(first.cpu_s)
    for budget in FIXED_BUDGETS:
        names = budget_columns(budget)
        # evaluations are cumulative (non-decreasing): the last generation within the budget; None (a method
        # that counts none) is never within one
        within = [row for row in rows if row.evaluations is not None and row.evaluations <= budget]
        last = within[-1] if within else None
        met = None if last is None else bool(success.met(last.translation_error_m, last.rotation_error_rad, 0, 0))
        columns[names.success] = met
        columns[names.translation_error_m] = None if last is None else float(last.translation_error_m)
    return columns


def no_target_columns(success: PoseTarget) -> dict[str, Any]:
    """The target columns of a failed run: the thresholds, and no hit."""
    return dict(zip(SUCCESS_THRESHOLD_COLUMNS, (success.translation_m, success.rotation_deg), strict=True))
