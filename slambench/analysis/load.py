"""Loading a results folder: every stored run (ok and failed) and the generation rows of the ok runs.

The folder is read through store.folder.ResultsFolder, which gives every table in the current schema (folders of
earlier versions included) and only the generation rows of runs whose row exists (a run without one was
interrupted). Failed runs (status "failed", NaN numbers) are kept: the report counts them as unsuccessful runs and
keeps them out of every average (analysis.tables).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from slambench.errors import ResultsError, SlambenchError
from slambench.store.folder import ResultsFolder
from slambench.store.schema import GENERATIONS_DIR, RUNS_DIR
from slambench.store.targets import PoseTarget

CELL = ["map", "problem"]
GROUP = ["map", "problem", "algorithm"]
RUN_COLUMNS = (
    "run_id", "map", "problem", "algorithm", "seed", "objective", "status", "best_error", "truth_error",
    "translation_error_m", "rotation_error_rad", "success", "evaluations", "elapsed_s",
)  # fmt: skip
GENERATION_COLUMNS = (
    "run_id", "map", "problem", "algorithm", "seed", "generation", "evaluations", "best_error",
    "best_so_far_error", "translation_error_m", "elapsed_s",
)  # fmt: skip

# --metric and --x names -> stored columns.
METRICS = {"best": "best_error", "best-so-far": "best_so_far_error", "translation-error": "translation_error_m"}
X_AXES = {"generation": "generation", "evaluations": "evaluations", "seconds": "elapsed_s"}
# Columns that may be null (unknown), as floats or text; a table without one (built by hand) gets it as nulls.
OPTIONAL_RUN_COLUMNS = (
    "instance", "kernel", "budget", "degeneracy", "optimum_error", "optimum_gap", "optimum_x", "optimum_y",
    "optimum_alpha", "optimum_translation_m", "optimum_rotation_rad", "outcome", "time_budget_s", "cpu_s", "setup_s",
    "truth_offset_m", "truth_offset_rad", "machine_cpu", "machine_cores", "machine_calibration_s",
)  # fmt: skip
OPTIONAL_GENERATION_COLUMNS = ("cpu_s",)
_TEXT_COLUMNS = ("instance", "kernel", "outcome", "machine_cpu")


@dataclass(frozen=True)
class Results:
    """A loaded results folder: every stored run (ok and failed) and the generation rows of the ok runs."""

    folder: Path
    runs: pd.DataFrame
    generations: pd.DataFrame

    @property
    def ok_runs(self) -> pd.DataFrame:
        return self.runs[self.runs["status"] == "ok"]


def load_results(
    folder: Path, *, generations: bool = True, require_generations: bool = True, success: PoseTarget | None = None
) -> Results:
    """Load a results folder; ResultsError (one line naming the folder) if it is missing, empty or foreign.

    require_generations=False: a folder without generation rows of ok runs loads with an empty generations table
    rather than failing; unreadable files still fail. success: the ok runs carry the target columns judged by
    these thresholds (ResultsFolder.read_runs computes those of runs stored without them)."""
    folder = Path(folder)
    if not folder.exists():
        raise ResultsError("no such results folder", source=folder)
    if not folder.is_dir():
        raise ResultsError("not a results folder (it is a file)", source=folder)
    results = ResultsFolder(folder)
    if not results.holds_runs_folder():
        raise ResultsError(f"not a slambench results folder (it has no {RUNS_DIR}/ folder)", source=folder)
    runs = _read_table(results, RUNS_DIR, RUN_COLUMNS, success)
    if runs is None:
        raise ResultsError(f"no runs stored yet (the {RUNS_DIR}/ folder is empty)", source=folder)
    table = pd.DataFrame(columns=list(GENERATION_COLUMNS))
    if generations:
        stored = _read_table(results, GENERATIONS_DIR, GENERATION_COLUMNS)
        ok_ids = runs.loc[runs["status"] == "ok", "run_id"]
        if ok_ids.empty and require_generations:
            raise ResultsError(f"no ok runs to draw (all {len(runs)} stored runs failed)", source=folder)
        if (stored is None or not stored["run_id"].isin(ok_ids).any()) and require_generations:
            raise ResultsError(f"no generation rows of finished runs in {GENERATIONS_DIR}/", source=folder)
        if stored is not None:
            table = stored[stored["run_id"].isin(ok_ids)].reset_index(drop=True)
    runs = with_optional_columns(runs)
    for column in OPTIONAL_GENERATION_COLUMNS:
        table[column] = table[column].astype(float) if column in table.columns else np.nan
    # The run's instance is the truth for its generation rows.
    table = table.assign(instance=table["run_id"].map(runs.set_index("run_id")["instance"]))
    return Results(folder=folder, runs=runs, generations=table)


def run_succeeded(runs: pd.DataFrame) -> pd.Series:
    """Per run, whether it succeeded: an ok run whose final pose met the success target; a failed run (a timeout
    included) is an unsuccessful one, as every table of the report counts it."""
    return (runs["status"] == "ok") & runs["success"].fillna(False).astype(bool)


def with_optional_columns(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs table with every OPTIONAL_RUN_COLUMNS column present (nulls where unknown, NaN in a number), and
    `instance` and `kernel` as text (ResultsFolder.read_runs(current_meaning=True) filled them)."""
    runs = runs.copy()
    for column in OPTIONAL_RUN_COLUMNS:
        if column not in runs.columns:
            runs[column] = None if column in _TEXT_COLUMNS else np.nan
        elif column not in _TEXT_COLUMNS:
            runs[column] = runs[column].astype(float)
    runs["instance"] = runs["instance"].astype(str)
    runs["kernel"] = runs["kernel"].astype(str)
    return runs


def _read_table(
    results: ResultsFolder, subfolder: str, required: tuple[str, ...], success: PoseTarget | None = None
) -> pd.DataFrame | None:
    """One of the folder's tables, read from its segments (and per-run files) in one pass; None when empty.

    A file that is not readable run rows fails the load (one line naming it); generation rows of runs without a
    row are left out here (as are those of failed runs, by the caller)."""
    folder = results.path
    if subfolder == RUNS_DIR:
        problems = results.unreadable_files()
        for path, problem in problems.items():
            if problem.startswith("not a slambench run row"):
                raise ResultsError(
                    f"not a slambench results folder ({subfolder}/ lacks columns {', '.join(required[:2])}: "
                    f"{path.name})",
                    source=folder,
                )
            raise ResultsError(problem.replace(" (", f" {path.name} (", 1), source=folder / subfolder)
        table = results.read_runs(current_meaning=True, success=success)
    else:
        table = results.read_generations()
    if not table.num_rows:
        return None
    return table.to_pandas()


def check_option(value: str, options: dict[str, str] | tuple[str, ...], key: str) -> str:
    """The option's value (or, for a dict of choices, what it maps to); SlambenchError naming the key if unknown."""
    if value not in options:
        raise SlambenchError(f"unknown value {value!r}; choose one of {', '.join(options)}", key=key)
    return options[value] if isinstance(options, dict) else value
