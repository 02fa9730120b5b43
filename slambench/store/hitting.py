"""First hitting times and the pose at fixed budgets, from generation rows: the one computation of both.

A generation meets a target by its best-so-far pose or E (store.targets); a run's hit is its first generation
that does; at a fixed budget b its pose is that of its last generation within b evaluations. `first_hits` and
`last_within` find these rows over many runs at once (each run's rows contiguous, in generation order), and
`runs_target_columns` turns them into the run rows' target columns (store.targets names them). The worker stores
them for each finished run (`target_columns`, one run's rows); store.legacy computes them, with the same
function, for runs stored without them. The report reads one row per run.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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
    evaluations = [np.nan if row.evaluations is None else row.evaluations for row in rows]
    measures = {
        "generation": np.array([row.generation for row in rows], dtype=float),
        "evaluations": np.array(evaluations, dtype=float),
        "cpu_s": np.array([row.cpu_s for row in rows], dtype=float),
        "translation_error_m": np.array([row.translation_error_m for row in rows], dtype=float),
        "rotation_error_rad": np.array([row.rotation_error_rad for row in rows], dtype=float),
        "best_so_far_error": np.array([row.best_so_far_error for row in rows], dtype=float),
        "optimum_error": np.full(len(rows), np.nan if optimum_error is None else float(optimum_error)),
    }
    return {name: values[0] for name, values in runs_target_columns(np.zeros(1, np.int64), measures, success).items()}


def runs_target_columns(
    starts: np.ndarray, measures: Mapping[str, np.ndarray], success: PoseTarget, budgets: Sequence[int] = FIXED_BUDGETS
) -> dict[str, list[Any]]:
    """The target columns of many ok runs at once: column -> one value per run (None: no hit, no pose within).

    `measures` are the runs' generation rows as float arrays (NaN where unknown), each run's rows contiguous from
    its start and in generation order: generation, evaluations, cpu_s, translation_error_m, rotation_error_rad,
    best_so_far_error and the run's optimum_error (E*) on each of its rows. `budgets` the fixed budgets."""
    met_by = (
        measures["translation_error_m"],
        measures["rotation_error_rad"],
        measures["best_so_far_error"],
        measures["optimum_error"],
    )
    targets: list[tuple[str, Target]] = [(target.column_key, target) for target in POSE_TARGETS]
    targets += [(SUCCESS_KEY, success)] + [(target.column_key, target) for target in ERROR_TARGETS]
    columns = {name: [value] * len(starts) for name, value in no_target_columns(success).items()}
    for key, target in targets:
        names = hit_columns(key)
        first = first_hits(starts, target.met(*met_by))
        columns[names.generation] = _at(first, measures["generation"], int)
        columns[names.evaluations] = _at(first, measures["evaluations"], _count)
        columns[names.cpu_s] = _at(first, measures["cpu_s"], float)
    translation, rotation = measures["translation_error_m"], measures["rotation_error_rad"]
    for budget in budgets:
        names = budget_columns(budget)
        last = last_within(starts, measures["evaluations"], budget)  # a method that counts none is never within one
        met = success.met(translation, rotation, 0, 0)
        columns[names.success] = _at(last, met, bool)
        columns[names.translation_error_m] = _at(last, translation, float)
    return columns


def _at(indices: np.ndarray, values: np.ndarray, kind: Any) -> list[Any]:
    """kind(values[i]) for each index i, None for -1 (no such row)."""
    return [None if index < 0 else kind(values[index]) for index in indices]


def _count(value: float) -> int | None:
    """An evaluation count as stored: an integer, None for a method that counts none."""
    return None if np.isnan(value) else int(value)


def no_target_columns(success: PoseTarget) -> dict[str, Any]:
    """The target columns of a failed run: the thresholds, and no hit."""
    return dict(zip(SUCCESS_THRESHOLD_COLUMNS, (success.translation_m, success.rotation_deg), strict=True))
