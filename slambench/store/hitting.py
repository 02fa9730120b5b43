"""First hitting times and the pose at fixed budgets, from generation rows: the one computation of both.

A generation meets a target by its best-so-far pose or E (store.targets); a run's hit is its first generation
that does; at a fixed budget b its pose is that of its last generation within b evaluations. `first_hits` and
`last_within` compute these over the rows of many runs at once (each run's rows contiguous, in generation order);
`target_columns` turns one finished run's rows into its run row's target columns (store.targets names them),
which the worker stores so that the report reads one row per run. The analysis of generation rows stored without
those columns calls the same two functions.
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


def run_starts(run_ids: np.ndarray) -> np.ndarray:
    """The first row of each run in rows grouped by run (each run's rows contiguous)."""
    if not len(run_ids):
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.concatenate([[True], run_ids[1:] != run_ids[:-1]]))


def first_hits(starts: np.ndarray, met: np.ndarray) -> np.ndarray:
    """Per run (rows starts[i] up to starts[i + 1]), the index of its first row where `met`, or -1."""
    ends = np.append(starts[1:], len(met)).astype(np.int64)
    rows = np.flatnonzero(met)
    position = np.searchsorted(rows, starts)
    found = rows[np.minimum(position, max(len(rows) - 1, 0))] if len(rows) else np.full(len(starts), -1)
    return np.where((position < len(rows)) & (found < ends), found, -1)


def last_within(starts: np.ndarray, evaluations: np.ndarray, budget: float) -> np.ndarray:
    """Per run, the index of its last row within `budget` cumulative evaluations, or -1 (NaN: never within)."""
    ends = np.append(starts[1:], len(evaluations)).astype(np.int64)
    with np.errstate(invalid="ignore"):
        rows = np.flatnonzero(np.asarray(evaluations, dtype=float) <= budget)
    position = np.searchsorted(rows, ends) - 1
    found = rows[np.maximum(position, 0)] if len(rows) else np.full(len(starts), -1)
    return np.where((position >= 0) & (found >= starts), found, -1)


def target_columns(rows: Sequence[Any], success: PoseTarget, optimum_error: float | None) -> dict[str, Any]:
    """The columns of an ok run whose generation rows (engine.one_run.Generation, in order) are `rows`, judged
    against the grid's `success` thresholds and the run's E* (None where unknown: no E target is met)."""
    translation = np.array([row.translation_error_m for row in rows], dtype=float)
    rotation = np.array([row.rotation_error_rad for row in rows], dtype=float)
    error = np.array([row.best_so_far_error for row in rows], dtype=float)
    evaluations = np.array([np.nan if row.evaluations is None else row.evaluations for row in rows], dtype=float)
    optimum = np.full(len(rows), np.nan if optimum_error is None else float(optimum_error))
    measures = (translation, rotation, error, optimum)
    starts = np.zeros(1, dtype=np.int64)
    targets: list[tuple[str, Target]] = [(target.column_key, target) for target in POSE_TARGETS]
    targets += [(SUCCESS_KEY, success)] + [(target.column_key, target) for target in ERROR_TARGETS]
    columns = no_target_columns(success)
    for key, target in targets:
        names = hit_columns(key)
        (index,) = first_hits(starts, target.met(*measures))
        first = rows[index] if index >= 0 else None
        columns[names.generation] = None if first is None else int(first.generation)
        columns[names.evaluations] = None if first is None else first.evaluations
        columns[names.cpu_s] = None if first is None else float(first.cpu_s)
    for budget in FIXED_BUDGETS:
        names = budget_columns(budget)
        (index,) = last_within(starts, evaluations, budget)  # a method that counts none is never within one
        last = rows[index] if index >= 0 else None
        met = None if last is None else bool(success.met(last.translation_error_m, last.rotation_error_rad, 0, 0))
        columns[names.success] = met
        columns[names.translation_error_m] = None if last is None else float(last.translation_error_m)
    return columns


def no_target_columns(success: PoseTarget) -> dict[str, Any]:
    """The target columns of a failed run: the thresholds, and no hit."""
    return dict(zip(SUCCESS_THRESHOLD_COLUMNS, (success.translation_m, success.rotation_deg), strict=True))
