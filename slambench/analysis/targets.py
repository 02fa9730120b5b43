"""Fixed-target and fixed-budget analysis: targets, hitting times, ERT, and values at fixed budgets.

A target is a pose target (the best-so-far pose within a translation and a rotation threshold of the ground
truth) or an E target (best-so-far E <= E* (1 + eps), only for runs whose instance has a known certified
optimum E*). A run's hitting time for a target is the cumulative evaluation count of the first generation whose
best-so-far meets it (from the generations table), or none. ERT follows COCO: the evaluations of all runs of a
group, each counted up to its hit or its end, divided by the number of hits (inf without one), pooled over the
instances and seeds of a (map, problem, algorithm). The same, on the CPU seconds of the search (`cpu_s` of the
generation rows) in place of evaluations, is `ert_s`: one ERT function taking either spent column. Folders made
before cpu_s existed have NaN seconds there, and so NaN `ert_s`.

E targets compare the stored best-so-far E, which is under the run's `objective`, with E*, which is the exact
(KD-tree) E. For objective "exact" the comparison is exact; for "field" (the default) the distance field
approximates the exact E within its grid resolution, so a run near E* may meet or miss the tightest target
(eps = 0.01) by that approximation. The report says which objective the runs used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from slambench.analysis.stats import bootstrap_ert_interval, expected_running_time

GROUP = ["map", "problem", "algorithm"]
SECONDS_COLUMNS = ("ert_s", "ert_s_low", "ert_s_high", "hit_median_s")  # ert_table's columns in CPU seconds


@dataclass(frozen=True)
class PoseTarget:
    translation_m: float
    rotation_deg: float

    @property
    def name(self) -> str:
        return f"{self.translation_m:g} m, {self.rotation_deg:g} deg"

    def met(self, translation_m: np.ndarray, rotation_rad: np.ndarray, error: np.ndarray, optimum: np.ndarray):
        # <=, as the runner judges `success`; NaN errors (no pose) never meet a target.
        return (translation_m <= self.translation_m) & (rotation_rad <= np.radians(self.rotation_deg))


@dataclass(frozen=True)
class ErrorTarget:
    eps: float

    @property
    def name(self) -> str:
        return f"E <= E* (1 + {self.eps:g})"

    def met(self, translation_m: np.ndarray, rotation_rad: np.ndarray, error: np.ndarray, optimum: np.ndarray):
        return error <= optimum * (1.0 + self.eps)  # NaN optimum (unknown E*): never, and such rows are dropped


Target = PoseTarget | ErrorTarget

POSE_TARGETS = (PoseTarget(1.0, 10.0), PoseTarget(0.5, 5.0), PoseTarget(0.2, 2.0), PoseTarget(0.05, 1.0))
ERROR_TARGETS = (ErrorTarget(1.0), ErrorTarget(0.1), ErrorTarget(0.01))
FIXED_BUDGETS = (100, 1000)  # and each cell's full budget
DEFAULT_SUCCESS = PoseTarget(0.2, 2.0)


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


def hitting_times(generations: pd.DataFrame, runs: pd.DataFrame, targets: tuple[Target, ...]) -> pd.DataFrame:
    """One row per (ok run, target): map, problem, algorithm, instance, seed, run_id, target (its name), kind
    ("pose" or "E"), hit, hitting_evaluations (NaN without a hit), end_evaluations (the run's last cumulative
    count) and spent (evaluations up to the hit or the end); the same in CPU seconds of the search,
    hitting_cpu_s, end_cpu_s and spent_s (NaN where the generations have no cpu_s). E targets only for runs
    whose E* is known.

    `runs` are the ok runs with the optional columns filled (analysis.with_optional_columns); `generations`
    their generation rows.
    """
    keys = ["run_id", "map", "problem", "algorithm", "instance", "seed"]
    table = generations.sort_values(["run_id", "evaluations"], kind="stable")
    if "cpu_s" not in table.columns:
        table = table.assign(cpu_s=np.nan)
    optimum = table["run_id"].map(runs.set_index("run_id")["optimum_error"]).to_numpy(dtype=float)
    end = table.groupby("run_id", sort=True)["evaluations"].max().astype(float)
    end_s = table.groupby("run_id", sort=True)["cpu_s"].max().astype(float).reindex(end.index).to_numpy()
    columns = (
        table["translation_error_m"].to_numpy(dtype=float),
        table["rotation_error_rad"].to_numpy(dtype=float),
        table["best_so_far_error"].to_numpy(dtype=float),
        optimum,
    )
    base = runs[keys].set_index("run_id").loc[end.index].reset_index()
    known_optimum = base["run_id"].map(runs.set_index("run_id")["optimum_error"]).notna().to_numpy()
    frames = []
    for target in targets:
        met = target.met(*columns)
        first = table.loc[met].groupby("run_id", sort=True)["evaluations"].min().astype(float)
        hitting = base["run_id"].map(first).to_numpy(dtype=float)
        first_s = table.loc[met].groupby("run_id", sort=True)["cpu_s"].min().astype(float)  # cpu_s grows with evals
        hitting_s = np.where(np.isnan(hitting), np.nan, base["run_id"].map(first_s).to_numpy(dtype=float))
        frame = base.assign(
            target=target.name,
            kind="pose" if isinstance(target, PoseTarget) else "E",
            hit=~np.isnan(hitting),
            hitting_evaluations=hitting,
            end_evaluations=end.to_numpy(),
            spent=np.where(np.isnan(hitting), end.to_numpy(), hitting),
            hitting_cpu_s=hitting_s,
            end_cpu_s=end_s,
            spent_s=np.where(np.isnan(hitting), end_s, hitting_s),
        )
        frames.append(frame if isinstance(target, PoseTarget) else frame[known_optimum])
    return pd.concat(frames, ignore_index=True)


def ert_of(group: pd.DataFrame, spent: str = "spent") -> tuple[float, float, float]:
    """ERT of a group of hitting_times rows on its `spent` column ("spent": evaluations, "spent_s": CPU
    seconds), and its 95% bootstrap interval: (ert, low, high)."""
    values, hit = group[spent].to_numpy(dtype=float), group["hit"].to_numpy(dtype=bool)
    return expected_running_time(values, hit), *bootstrap_ert_interval(values, hit)


def ert_table(hits: pd.DataFrame, targets: tuple[Target, ...]) -> pd.DataFrame:
    """Per (map, problem, algorithm, target): runs, hits, ert and its 95% bootstrap interval (ert_low,
    ert_high); ert_s, its interval (ert_s_low, ert_s_high) and hit_median_s, the median CPU seconds of the
    runs that hit (NaN where the runs have no cpu_s). Targets in the given order within each group."""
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


def full_budgets(runs: pd.DataFrame, generations: pd.DataFrame) -> pd.Series:
    """Each (map, problem) cell's full budget: the grid's budget where the runs carry one, else the most
    evaluations any run of the cell spent."""
    spent = generations.groupby(["map", "problem"])["evaluations"].max().astype(float)
    budget = runs.groupby(["map", "problem"])["budget"].max().astype(float)
    return budget.reindex(spent.index).fillna(spent)


def fixed_budget_table(
    generations: pd.DataFrame, runs: pd.DataFrame, success: PoseTarget, budgets: tuple[int, ...] = FIXED_BUDGETS
) -> pd.DataFrame:
    """Per (map, problem, algorithm, budget): runs, the success rate at that budget (the best-so-far pose of
    the last generation within the budget meets the success target; a run with no generation within it has no
    pose yet and counts as a failure) and the median translation error there (over the runs with a pose). A run
    that ended before the budget keeps its final pose. `budget` is "full" for the cell's full budget."""
    table = generations.sort_values(["run_id", "evaluations"], kind="stable")
    full = full_budgets(runs, generations)
    rows = []
    for (map_name, problem), cell in table.groupby(["map", "problem"], sort=True):
        cell_budgets = [(str(b), float(b)) for b in budgets if b < full[(map_name, problem)]]
        cell_budgets.append(("full", float(full[(map_name, problem)])))
        for algorithm, group in cell.groupby("algorithm", sort=True):
            run_ids = group["run_id"].unique()
            for label, budget in cell_budgets:
                within = group[group["evaluations"] <= budget]
                last = within.groupby("run_id", sort=True).tail(1)
                met = success.met(
                    last["translation_error_m"].to_numpy(dtype=float),
                    last["rotation_error_rad"].to_numpy(dtype=float), None, None,
                )  # fmt: skip
                rows.append(
                    {
                        "map": map_name, "problem": problem, "algorithm": algorithm, "budget": label,
                        "evaluations": budget, "runs": len(run_ids), "successes": int(met.sum()),
                        "success_rate": met.sum() / len(run_ids),
                        "translation_error_median_m": float(last["translation_error_m"].median())
                        if len(last) else float("nan"),
                    }
                )  # fmt: skip
    return pd.DataFrame(rows)
