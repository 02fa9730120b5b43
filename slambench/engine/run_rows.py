"""The rows of one run: the run row (schema.RUN_SCHEMA) around a measured outcome, its generation rows, and the row
of a failed run. Shared by the single-scan run (engine.one_run) and the sequential one (engine.sequence_run)."""

from __future__ import annotations

import platform
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Any, NamedTuple

import numpy as np
import pyarrow as pa

from slambench import __version__
from slambench.engine.cpu_time import SearchClock
from slambench.engine.grid import RunSpec
from slambench.engine.identity import canonical_json
from slambench.engine.machine import this_machine
from slambench.geometry import pose_errors
from slambench.store import encoding
from slambench.store.hitting import no_target_columns, target_columns
from slambench.store.schema import SEQUENCE_COLUMNS, TARGET_COLUMNS
from slambench.store.targets import PoseTarget


@dataclass(frozen=True)
class RunResult:
    """A run row (schema.RUN_SCHEMA) and its generations (a table of schema.GENERATION_SCHEMA, empty if it failed)."""

    run: dict[str, Any]
    generations: pa.Table

    @property
    def run_id(self) -> str:
        return self.run["run_id"]

    @property
    def ok(self) -> bool:
        return self.run["status"] == "ok"


class Generation(NamedTuple):
    """One generation's row, but for the run's cell columns (its fields are GENERATION_SCHEMA's names)."""

    generation: int
    evaluations: int | None  # None for a method that does not count them (Algorithm.counts_evaluations)
    best_error: float
    best_so_far_error: float
    mean_error: float
    translation_error_m: float
    rotation_error_rad: float
    elapsed_s: float
    cpu_s: float
    best_x: float
    best_y: float
    best_alpha: float


class RunTimedOut(BaseException):  # not an Exception: an algorithm's `except Exception` must not swallow it
    """The run's search went past its timeout_s."""

    def __init__(self, timeout_s: float) -> None:
        super().__init__(f"timed out after {timeout_s:g} s")


def run_generations(spec: RunSpec, rows: list[Generation]) -> pa.Table:
    """The generations table of one run: its rows under the run's cell columns (public for bench/store.py)."""
    columns = dict(zip(Generation._fields, zip(*rows, strict=True), strict=True)) if rows else None
    return encoding.generations_table(_cell_columns(spec), columns or dict.fromkeys(Generation._fields, ()))


def failed_result(
    spec: RunSpec,
    message: str,
    elapsed_s: float,
    clock: SearchClock,
    stop: str = "failed",
    rows: list[Generation] | None = None,
    optimum_error: float | None = None,
) -> RunResult:
    """A failed row; its times are what the run spent before it failed (0 for what never ran).

    `rows`, the generations the run reported before it was stopped (a timed-out run's), are kept: its generations
    table and its first hits of the targets come from them, so a target it reached before the timeout counts as
    reached by then (the anytime tables); its final `success` stays False (it gave no answer)."""
    rows = rows or []
    target = PoseTarget(spec.success.translation_m, spec.success.rotation_deg)
    outcome = {
        "status": "failed",
        "message": message,
        "stop": stop,
        "generations_run": len(rows),
        "success": False,
        "evaluations": (rows[-1].evaluations or 0) if rows else 0,
        "elapsed_s": elapsed_s,
        "cpu_s": clock.search_s,
        "setup_s": clock.setup_s,
        **(target_columns(rows, target, optimum_error) if rows else no_target_columns(target)),
    }
    return RunResult(run=run_row(spec, outcome), generations=run_generations(spec, rows))


def _cell_columns(spec: RunSpec) -> dict[str, Any]:
    return {
        "run_id": spec.run_id,
        "map": spec.map_label,
        "instance": spec.instance,
        "problem": spec.problem,
        "kernel": spec.kernel_label,
        "algorithm": spec.label,
        "seed": spec.seed,
    }


_NUMERIC_OUTCOME = ("best_error", "exact_best_error", "truth_error", "x", "y", "alpha")
_NUMERIC_OUTCOME += ("translation_error_m", "rotation_error_rad")
# Filled where known (the instance's degeneracy, its certified optimum); null otherwise.
_INSTANCE_OUTCOME = ("degeneracy", "optimum_error", "optimum_gap", "optimum_x", "optimum_y", "optimum_alpha")
_INSTANCE_OUTCOME += ("optimum_translation_m", "optimum_rotation_rad", "outcome", "truth_offset_m", "truth_offset_rad")
_INSTANCE_OUTCOME += ("prior_source", "prior_x", "prior_y", "prior_alpha", "prior_offset_m", "prior_offset_rad")
# The standard targets' columns (store.hitting): null but where the run met a target.
_TARGET_OUTCOME = TARGET_COLUMNS
_VERSIONS = {
    "slambench_version": __version__,
    "python_version": platform.python_version(),
    "numpy_version": np.__version__,
}


def run_row(spec: RunSpec, outcome: dict[str, Any]) -> dict[str, Any]:
    """The run row of one run: its cell, identity, settings and versions around the measured `outcome`."""
    return {
        **_cell_columns(spec),
        "name": spec.grid_name,
        "algorithm_name": spec.algorithm,
        "algorithm_version": spec.algorithm_version,
        "params": canonical_json(spec.params),
        "objective": spec.objective,
        "population": spec.population,
        "generations": spec.generations,
        "budget": spec.budget,
        "time_budget_s": spec.time_budget_s,
        **dict.fromkeys(_NUMERIC_OUTCOME + _INSTANCE_OUTCOME + _TARGET_OUTCOME + SEQUENCE_COLUMNS),
        **outcome,
        **_VERSIONS,
        **this_machine().columns(),
        "created_at": datetime.now(UTC),
    }


def prior_columns(prior: Any, truth: np.ndarray) -> dict[str, Any]:
    """The run row's prior columns: where the box comes from, its estimate, and the truth against it (search.prior)."""
    estimate = np.asarray(prior.estimate, dtype=float)
    translation, rotation = pose_errors(estimate, np.asarray(truth, dtype=float))
    return {
        "prior_source": prior.source,
        "prior_x": float(estimate[0]),
        "prior_y": float(estimate[1]),
        "prior_alpha": float(estimate[2]),
        "prior_offset_m": float(translation),
        "prior_offset_rad": float(rotation),
    }
