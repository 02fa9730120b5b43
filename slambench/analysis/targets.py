"""Fixed-target and fixed-budget analysis: targets, hitting times, ERT, and values at fixed budgets.

A target is a pose target (the best-so-far pose within a translation and a rotation threshold of the ground
truth) or an E target (best-so-far E <= E* (1 + eps), only for runs whose instance has a known certified
optimum E*). A run's hitting time for a target is the cumulative evaluation count of the first generation whose
best-so-far meets it, or none: read from the run rows' target columns (store.targets), which the store gives for
every ok run. ERT follows COCO: the evaluations of all runs of a group, each counted up to its hit or its end,
divided by the number of hits (inf without one), pooled over the instances and seeds of a (map, problem,
algorithm). A failed run (a timeout included) is one of those runs: an unsuccessful one, never a hit, which spent
the cell's full budget unless it says otherwise. The same, on the CPU seconds of the search (`cpu_s`) in place of
evaluations, is `ert_s`: one ERT function taking either spent column; runs without CPU seconds (stored before they
were recorded) have NaN there, and so NaN `ert_s`.

E targets compare the stored best-so-far E, which is under the run's `objective`, with E*, which is the exact
(KD-tree) E. For objective "exact" the comparison is exact; for "field" (the default) the distance field
approximates the exact E within its grid resolution, so a run near E* may meet or miss the tightest target
(eps = 0.01) by that approximation. The report says which objective the runs used.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from slambench.analysis.stats import ert_interval, expected_running_time
from slambench.store.targets import (
    DEFAULT_SUCCESS,
    ERROR_TARGETS,
    FIXED_BUDGETS,
    POSE_TARGETS,
    SUCCESS_KEY,
    SUCCESS_THRESHOLD_COLUMNS,
    ErrorTarget,
    PoseTarget,
    Target,
    budget_columns,
    hit_columns,
)

__all__ = ["DEFAULT_SUCCESS", "ERROR_TARGETS", "FIXED_BUDGETS", "POSE_TARGETS", "ErrorTarget", "PoseTarget", "Target"]

GROUP = ["map", "problem", "algorithm"]
SECONDS_COLUMNS = ("ert_s", "ert_s_low", "ert_s_high", "hit_median_s")  # ert_table's columns in CPU seconds


def success_target(grid: dict | None) -> PoseTarget:
    """The grid's `success:` thresholds as a pose target (the headline target), else the default 0.2 m, 2 deg."""
    try:
        success = (grid or {})["success"]
        return PoseTarget(float(success["translation_m"]), float(success["rotation_deg"]))
    except (TypeError, KeyError, ValueError):
        return DEFAULT_SUCCESS


def all_targets(success: PoseTarget) -> tuple[Target, ...]:
    """The pose targets (with the success target among them, once) and the E targets."""
    poses = tuple(sorted({*POSE_TARGETS, success}, key=lambda t: (-t.translation_m, -t.rotation_deg)))
    return (*poses, *ERROR_TARGETS)


def hitting_times(runs: pd.DataFrame, targets: tuple[Target, ...]) -> pd.DataFrame:
    """One row per (stored run, target): map, problem, algorithm, instance, seed, run_id, target (its name), kind
    ("pose" or "E"), failed, success (the run's final success), hit, hitting_evaluations (NaN without a hit),
    end_evaluations (the run's last cumulative count), spent (evaluations up to the hit or the end: ERT's) and
    logrank_evaluations (the hitting time, or where a run without a hit is censored: the cell's full budget, or
    the run's end if it ran past it; a run that stopped early has not hit within the budget, and never will).
    E targets only for runs whose instance has a known E*. The same in CPU seconds of the search:
    hitting_cpu_s, end_cpu_s and spent_s (NaN where the runs have no cpu_s; a failed run's spend is the cpu_s it
    stored).

    A failed run (status failed, a timeout included) is an unsuccessful run: never a hit, its spend the
    evaluations it reports, or the cell's full budget where it reports none (a failed row stores 0: what it
    spent before failing is not kept).

    `runs` are every stored run with the optional columns filled (analysis.with_optional_columns), each ok one
    with its target columns judged by the targets' success target (carries_target_columns).
    """
    keys = ["run_id", "map", "problem", "algorithm", "instance", "seed"]
    ok = runs[runs["status"] == "ok"]
    per_run = _RowHits(ok)
    end, end_s = per_run.end, per_run.end_s
    budget = full_budgets(runs)
    base = ok[keys].set_index("run_id").loc[end.index].reset_index()
    base_budget = _cell_values(base, budget)
    base = base.assign(failed=False, success=base["run_id"].map(ok.set_index("run_id")["success"]).astype(bool))
    known_optimum = base["run_id"].map(ok.set_index("run_id")["optimum_error"]).notna().to_numpy()
    failed = runs.loc[runs["status"] != "ok", keys].reset_index(drop=True)
    failed_budget = _cell_values(failed, budget)
    reported = runs.loc[runs["status"] != "ok", "evaluations"].to_numpy(dtype=float)
    failed_spent = np.where(reported > 0, reported, failed_budget)
    failed_s = runs.loc[runs["status"] != "ok", "cpu_s"].to_numpy(dtype=float) if "cpu_s" in runs else np.nan
    failed = failed.assign(
        failed=True, success=False, hit=False, hitting_evaluations=np.nan, end_evaluations=failed_spent,
        spent=failed_spent, logrank_evaluations=np.fmax(failed_budget, failed_spent), hitting_cpu_s=np.nan,
        end_cpu_s=failed_s, spent_s=failed_s,
    )  # fmt: skip
    instance_optimum = runs.groupby(["map", "instance", "problem"])["optimum_error"].max()
    failed_known = failed.set_index(["map", "instance", "problem"]).index.map(instance_optimum).notna()
    frames = []
    for target in targets:
        # A hit is a generation that met the target; its evaluations are NaN for a method that counts none
        # (Algorithm.counts_evaluations), so that its ERT in evaluations is unknown, not infinite.
        hit, hitting, hitting_s = per_run.first_hits(target, base["run_id"])
        spent = np.where(hit, hitting, end.to_numpy())
        frame = base.assign(
            hit=hit,
            hitting_evaluations=hitting,
            end_evaluations=end.to_numpy(),
            spent=spent,
            logrank_evaluations=np.where(hit, hitting, np.fmax(base_budget, spent)),
            hitting_cpu_s=hitting_s,
            end_cpu_s=end_s,
            spent_s=np.where(hit, hitting_s, end_s),
        )
        pose = isinstance(target, PoseTarget)
        both = pd.concat([frame if pose else frame[known_optimum], failed if pose else failed[failed_known]])
        frames.append(both.assign(target=target.name, kind="pose" if pose else "E"))
    order = [*keys, "target", "kind", "failed", "success", "hit", "hitting_evaluations", "end_evaluations", "spent",
             "logrank_evaluations", "hitting_cpu_s", "end_cpu_s", "spent_s"]  # fmt: skip
    return pd.concat(frames, ignore_index=True)[order]


class _RowHits:
    """The ok runs' first hits, read from their run rows' target columns (store.targets)."""

    def __init__(self, ok: pd.DataFrame) -> None:
        self._ok = ok.set_index("run_id").sort_index(kind="stable")
        self.end = self._ok["evaluations"].astype(float)
        self.end_s = self._ok["cpu_s"].astype(float).to_numpy()

    def first_hits(self, target: Target, run_ids: pd.Series) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per run of run_ids: hit, hitting evaluations and hitting CPU seconds (NaN without a hit)."""
        columns = hit_columns(_stored_key(target))
        rows = self._ok.loc[run_ids.to_numpy()]
        hit = rows[columns.generation].notna().to_numpy()
        return hit, rows[columns.evaluations].to_numpy(dtype=float), rows[columns.cpu_s].to_numpy(dtype=float)


def _stored_key(target: Target) -> str:
    """The column key of a standard target; any other pose target is the grid's success target (the caller
    checked with carries_target_columns that the rows were judged by it)."""
    if target in POSE_TARGETS or target in ERROR_TARGETS:
        return target.column_key
    if isinstance(target, PoseTarget):
        return SUCCESS_KEY
    raise ValueError(f"no stored columns for target {target.name}")


def carries_target_columns(runs: pd.DataFrame, success: PoseTarget) -> bool:
    """Whether every ok run of `runs` carries the target columns (store.targets) judged by `success`: the store
    gives them (analysis.load_results' success) unless no ok run has generation rows to compute them from."""
    if not set(SUCCESS_THRESHOLD_COLUMNS) <= set(runs.columns):
        return False
    ok = runs[runs["status"] == "ok"]
    translation, rotation = (ok[column].astype(float) for column in SUCCESS_THRESHOLD_COLUMNS)
    return bool((translation == success.translation_m).all() and (rotation == success.rotation_deg).all())


def _cell_values(rows: pd.DataFrame, per_cell: pd.Series) -> np.ndarray:
    """per_cell's value (indexed by (map, problem)) at each row's cell; NaN for a cell it lacks."""
    return per_cell.reindex(pd.MultiIndex.from_frame(rows[["map", "problem"]])).to_numpy(dtype=float)


def final_success_hits(hits: pd.DataFrame) -> pd.DataFrame:
    """hitting_times rows judged by the run's final pose, as the success rate is: a run that reached the target and
    left it is not a hit, and its spend is all it ran (end_evaluations, end_cpu_s); a successful run spent up to its
    first hit (all it ran where it stored none). An ERT over these rows and the success rate count the same runs as
    successful."""
    success, reached = hits["success"].astype(bool), hits["hit"].astype(bool) & hits["success"].astype(bool)
    judged = hits.assign(hit=success, spent=hits["spent"].where(reached, hits["end_evaluations"]))
    if "spent_s" in hits and "end_cpu_s" in hits:
        judged["spent_s"] = hits["spent_s"].where(reached, hits["end_cpu_s"])
    return judged


def ert_of(group: pd.DataFrame, spent: str = "spent") -> tuple[float, float, float]:
    """ERT of a group of hitting_times rows on its `spent` column ("spent": evaluations, "spent_s": CPU
    seconds), and its 95% interval (stats.ert_interval): (ert, low, high)."""
    values, hit = group[spent].to_numpy(dtype=float), group["hit"].to_numpy(dtype=bool)
    return expected_running_time(values, hit), *ert_interval(values, hit)


def ert_table(hits: pd.DataFrame, targets: tuple[Target, ...]) -> pd.DataFrame:
    """Per (map, problem, algorithm, target): runs, hits, ert and its 95% interval (ert_low, ert_high;
    stats.ert_interval); ert_s, its interval (ert_s_low, ert_s_high) and hit_median_s, the median CPU seconds of
    the runs that hit (NaN where the runs have no cpu_s). Targets in the given order within each group."""
    rows = []
    order = {target.name: index for index, target in enumerate(targets)}
    if "spent_s" not in hits.columns:
        hits = hits.assign(spent_s=np.nan, hitting_cpu_s=np.nan)
    for (map_name, problem, algorithm, target), group in hits.groupby([*GROUP, "target"], sort=True):
        hit = group["hit"].to_numpy(dtype=bool)
        ert, low, high = ert_of(group, "spent")
        in_seconds = group["spent_s"].notna().all()
        ert_s, low_s, high_s = ert_of(group, "spent_s") if in_seconds else (np.nan, np.nan, np.nan)
        rows.append(
            {
                "map": map_name, "problem": problem, "algorithm": algorithm, "target": target,
                "target_order": order.get(target, len(order)), "runs": len(group), "hits": int(hit.sum()),
                "ert": ert, "ert_low": low, "ert_high": high, "ert_s": ert_s, "ert_s_low": low_s,
                "ert_s_high": high_s, "hit_median_s": group.loc[hit, "hitting_cpu_s"].astype(float).median(),
            }
        )  # fmt: skip
    columns = [*GROUP, "target", "target_order", "runs", "hits", "ert", "ert_low", "ert_high", *SECONDS_COLUMNS]
    table = pd.DataFrame(rows, columns=columns)
    return table.sort_values([*GROUP, "target_order"], kind="stable").drop(columns="target_order")


def full_budgets(runs: pd.DataFrame) -> pd.Series:
    """Each (map, problem) cell's full budget: the grid's budget where the runs carry one, else the most
    evaluations any ok run of the cell spent."""
    spent = _most_spent(runs)
    budget = runs.groupby(["map", "problem"])["budget"].max().astype(float)
    return budget.fillna(spent.reindex(budget.index))


def _most_spent(runs: pd.DataFrame) -> pd.Series:
    """Per (map, problem) cell with ok runs: the most evaluations one of them spent (a run row's evaluations are
    its last generation's, and they are cumulative)."""
    ok = runs[runs["status"] == "ok"]
    return ok.groupby(["map", "problem"])["evaluations"].max().astype(float)


def fixed_budget_table(
    runs: pd.DataFrame,
    success: PoseTarget,
    budgets: tuple[int, ...] = FIXED_BUDGETS,
) -> pd.DataFrame:
    """Per (map, problem, algorithm, budget): runs (every stored run: a failed one has no pose and counts as
    unsuccessful), the success rate at that budget (the best-so-far pose of the last generation within the
    budget meets the success target; a run with no generation within it has no pose yet and counts as a
    failure) and the median translation error there (over the runs with a pose). A run that ended before the
    budget keeps its final pose. `budget` is "full" for the most evaluations a run of the cell actually spent,
    so that the full column is every run's final pose, as the ranking's success.

    Read from the ok runs' rows: their target columns at `budgets` (store.targets; see carries_target_columns)
    and at the full budget their own pose."""
    ok = runs[runs["status"] == "ok"]
    poses = _RowPoses(ok, success)
    spent = _most_spent(runs)
    rows = []
    for (map_name, problem), cell in runs.groupby(["map", "problem"], sort=True):
        if (map_name, problem) not in spent.index:
            continue  # no ok run in the cell: nothing to measure
        full = float(spent[(map_name, problem)])
        cell_budgets = [(str(b), float(b)) for b in budgets if b < full]
        cell_budgets.append(("full", full))
        for algorithm, group_runs in cell.groupby("algorithm", sort=True):
            group = poses.group(map_name, problem, algorithm)
            for label, budget in cell_budgets:
                met, translation = poses.at(group, label, budget)
                rows.append(
                    {
                        "map": map_name, "problem": problem, "algorithm": algorithm, "budget": label,
                        "evaluations": budget, "runs": len(group_runs), "successes": int(met.sum()),
                        "success_rate": met.sum() / len(group_runs),
                        "translation_error_median_m": float(np.median(translation))
                        if len(translation) else float("nan"),
                    }
                )  # fmt: skip
    return pd.DataFrame(rows)


class _RowPoses:
    """The ok runs' best-so-far poses at a budget, from their rows: their target columns at a fixed budget, and
    at the full budget their own pose."""

    def __init__(self, ok: pd.DataFrame, success: PoseTarget) -> None:
        self._groups = {key: group for key, group in ok.groupby(GROUP, sort=False)}
        self._empty = ok.iloc[:0]
        self._success = success

    def group(self, map_name: str, problem: str, algorithm: str) -> pd.DataFrame:
        return self._groups.get((map_name, problem, algorithm), self._empty)

    def at(self, group: pd.DataFrame, label: str, budget: float) -> tuple[np.ndarray, np.ndarray]:
        """Of each run with a pose within `budget`: whether it meets the success target, and its translation
        error (NaN ones left out, as a median skips them)."""
        if label == "full":  # every run whose evaluations are counted is within the most any run spent
            posed = group[group["evaluations"].astype(float) <= budget]
            translation = posed["translation_error_m"].to_numpy(dtype=float)
            met = self._success.met(translation, posed["rotation_error_rad"].to_numpy(dtype=float), None, None)
        else:
            columns = budget_columns(int(label))
            posed = group[group[columns.success].notna()]
            translation = posed[columns.translation_error_m].to_numpy(dtype=float)
            met = posed[columns.success].astype(bool).to_numpy()
        return met, translation[~np.isnan(translation)]
