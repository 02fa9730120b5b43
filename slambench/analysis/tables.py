"""Every table of the benchmark report of one results folder, computed once (the ranking, pairwise tests, hitting
times, ERTs, fixed budgets, the final-E table, per-instance outcomes); report/ renders them, plots reuse them.

Per (map, problem) cell: the ranking (success rate, then ERT to the success target; analysis.ranking), the
pairwise tests over all pairs, the ERT to every target and the values at fixed budgets (analysis.targets), then
the paper's measure, the final E table of analysis.final_error.summary_table, and for suites a table per instance.
Where a certified optimum is known, the ceiling of each (map, problem, kernel) and each method's success within
reach (analysis.ceiling). A folder under several kernels has (map, problem, kernel) cells (analysis.kernel_cells).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd

from slambench.analysis.anytime import anytime_profile, fixed_time_table, stop_counts
from slambench.analysis.ceiling import CEILING_CELL, ceiling, success_within_reach
from slambench.analysis.final_error import summary_table
from slambench.analysis.kernel_cells import kernel_columns, kernel_labels, split_by_kernel
from slambench.analysis.load import GROUP, Results, load_results
from slambench.analysis.machines import machine_table, per_reference_seconds
from slambench.analysis.ranking import instance_table, pairwise_tests, ranking_table
from slambench.analysis.targets import (
    FIXED_BUDGETS,
    SECONDS_COLUMNS,
    PoseTarget,
    Target,
    all_targets,
    carries_target_columns,
    ert_table,
    fixed_budget_table,
    hitting_times,
    success_target,
)
from slambench.errors import ResultsError
from slambench.store.folder import ResultsFolder


@dataclass(frozen=True)
class Report:
    """Every table of the report of one results folder."""

    results: Results
    success: PoseTarget
    targets: tuple[Target, ...]
    errors: pd.DataFrame  # analysis.summary_table: the paper's measure (final E)
    ranking: pd.DataFrame  # ranking.ranking_table
    pairwise: pd.DataFrame  # ranking.pairwise_tests
    hits: pd.DataFrame  # targets.hitting_times
    erts: pd.DataFrame  # targets.ert_table
    budgets: pd.DataFrame  # targets.fixed_budget_table
    instances: pd.DataFrame  # ranking.instance_table
    ceiling: pd.DataFrame  # ceiling.ceiling, per (map, problem, kernel): empty where no certified optimum is known
    within_reach: pd.DataFrame  # ceiling.success_within_reach, per (map, problem, kernel, algorithm)
    # labelled problem -> (problem, kernel) when the folder holds several kernels (analysis.kernel_cells: the
    # cells are then (map, problem, kernel)); empty under one kernel
    kernel_labels: dict[str, tuple[str, str]]
    machines: pd.DataFrame  # machines.machine_table: per (map, problem) and machine, runs and calibration, flags
    fixed_times: pd.DataFrame  # anytime.fixed_time_table: success within fixed CPU times, censored runs told apart
    anytime: pd.DataFrame  # anytime.anytime_profile: success and E targets reached by t, on a log grid of t
    stops: pd.DataFrame  # anytime.stop_counts: per (map, problem, algorithm), the runs ended by each stop
    per_reference_second: bool = False  # CPU seconds are in units of each run's machine calibration

    @property
    def summary(self) -> pd.DataFrame:
        """summary.csv: the ranking's columns (over all runs, failed ones included; ert_s, the ERT in CPU seconds,
        next to ert), then the final-E statistics (over the ok runs; rank by E renamed error_rank)."""
        # The final-E table's own "success" text is of its ok runs only; the ranking's counts are of all runs.
        errors = self.errors.rename(columns={"rank": "error_rank"}).drop(columns="success")
        extra = [c for c in errors.columns if c not in self.ranking.columns or c in GROUP]
        table = self.ranking.merge(errors[extra], on=GROUP, how="left")
        first = [*GROUP, "rank", "success_rate", "ert", "ert_s"]
        return kernel_columns(table[first + [c for c in table.columns if c not in first]], self.kernel_labels)

    @property
    def ceiling_summary(self) -> pd.DataFrame:
        """ceiling.csv: one row per (map, problem, kernel, algorithm) with runs under a certified optimum: the cell's
        ceiling (instances, reachable, ceiling, ceiling_low, ceiling_high), then the algorithm's success (+ low,
        high), success within reach (within_reach, + within_low, within_high) and its outcome counts."""
        cells = self.ceiling.rename(columns={"low": "ceiling_low", "high": "ceiling_high"})
        table = cells.merge(self.within_reach, on=CEILING_CELL, how="inner")
        return table.rename(columns={"low": "success_low", "high": "success_high"})

    def suites(self) -> set[str]:
        """The maps with more than one instance."""
        counts = self.results.runs.groupby("map")["instance"].nunique()
        return set(counts[counts > 1].index)


def build_report(folder: Path, *, per_reference_second: bool = False) -> Report:
    """Every table of the folder's report, read from one row per run. ResultsError (one line) where the store
    cannot give the runs' target columns (analysis.load_results' success: an ok run without generation rows while
    others have them). A folder whose ok runs have no generation rows to compute them from has no hitting times.
    per_reference_second: every CPU-seconds figure in units of the run's machine calibration (analysis.machines)."""
    success = folder_success(folder)
    results = load_results(Path(folder), generations=False, success=success)
    machines = machine_table(results.runs)
    if per_reference_second:
        results = replace(results, runs=per_reference_seconds(results.runs, source=folder))
    thresholds = {"translation_m": success.translation_m, "rotation_deg": success.rotation_deg}
    ceilings, within_reach = ceiling(results.runs, **thresholds), success_within_reach(results.runs, **thresholds)
    labels = kernel_labels(results.runs)
    results = split_by_kernel(results)
    targets = all_targets(success)
    if len(results.ok_runs) and carries_target_columns(results.runs, success):
        hits = hitting_times(results.runs, targets)
        erts = ert_table(hits, targets)
        budgets = fixed_budget_table(results.runs, success, FIXED_BUDGETS)
        success_hits = hits[hits["target"] == success.name]
    else:  # no ok run, or none with generation rows: no hitting times
        hits = pd.DataFrame(columns=[*GROUP, "instance", "seed", "run_id", "target", "kind", "failed", "success",
                                     "hit", "spent", "logrank_evaluations", "spent_s"])  # fmt: skip
        erts = pd.DataFrame(columns=[*GROUP, "target", "runs", "hits", "ert", "ert_low", "ert_high", *SECONDS_COLUMNS])
        budgets = pd.DataFrame(columns=[*GROUP, "budget", "evaluations", "runs", "successes", "success_rate"])
        success_hits = None
    runs = results.runs
    success_erts = erts[erts["target"] == success.name]
    ranking = ranking_table(runs, success_erts, success_hits)
    pairwise = pairwise_tests(ranking, hits[hits["target"] == success.name])
    return Report(
        results=results, success=success, targets=targets, errors=summary_table(results.runs), ranking=ranking,
        pairwise=pairwise, hits=hits, erts=erts, budgets=budgets, instances=instance_table(results.runs),
        ceiling=ceilings, within_reach=within_reach, kernel_labels=labels, machines=machines,
        fixed_times=fixed_time_table(runs), anytime=anytime_profile(runs), stops=stop_counts(runs),
        per_reference_second=per_reference_second,
    )  # fmt: skip


def folder_success(folder: Path) -> PoseTarget:
    """The success target of a folder's grid (the defaults where its grid cannot be read)."""
    return success_target(_grid(Path(folder)))


def _grid(folder: Path) -> dict | None:
    try:
        return ResultsFolder(folder).read_grid()
    except ResultsError:
        return None  # the thresholds fall back to the defaults; the runs' `success` column is the truth
