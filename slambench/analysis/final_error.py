"""The paper's measure: the final best error E per (map, problem, algorithm), ranked and tested against the best."""

from __future__ import annotations

import numpy as np
import pandas as pd

from slambench.analysis.load import CELL, GROUP
from slambench.analysis.stats import a12_magnitude, holm, mann_whitney_p, vargha_delaney_a12


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (map, problem, algorithm), sorted by cell and rank. Statistics are over the ok runs only.

    rank: by the median final best error within the cell (robust to one diverging seed, and the statistic the
    rank-based test compares), ties broken by the mean, then by label; 1 is the cell's best. Each other algorithm
    is tested against the best: two-sided Mann-Whitney U on the final best errors, Holm-corrected over the
    cell's comparisons, and A12 = P(X < Y) + 0.5 P(X = Y) with X a run of the best, Y a run of this algorithm.
    """
    counts = runs.groupby(GROUP, sort=True)["status"].agg(
        runs_ok=lambda status: int((status == "ok").sum()), runs_failed=lambda status: int((status != "ok").sum())
    )
    ok = runs[runs["status"] == "ok"].assign(
        rotation_error_deg=lambda frame: np.degrees(frame["rotation_error_rad"].astype(float)),
        success=lambda frame: frame["success"].astype(bool),
    )
    named = {
        "best_error_mean": ("best_error", "mean"),
        "best_error_std": ("best_error", "std"),
        "best_error_median": ("best_error", "median"),
    }
    if "exact_best_error" in ok.columns:
        named["exact_best_error_median"] = ("exact_best_error", "median")
    named |= {
        "successes": ("success", "sum"),
        "translation_error_median_m": ("translation_error_m", "median"),
        "rotation_error_median_deg": ("rotation_error_deg", "median"),
        "evaluations_mean": ("evaluations", "mean"),
        "elapsed_median_s": ("elapsed_s", "median"),
    }
    statistics = ok.groupby(GROUP, sort=True).agg(**named)
    table = counts.join(statistics).reset_index()
    truth = runs.groupby(CELL, sort=True)["truth_error"].median().rename("truth_error")
    table = table.join(truth, on=CELL)
    table["successes"] = table["successes"].fillna(0).astype(int)
    table["success_rate"] = table["successes"] / table["runs_ok"].where(table["runs_ok"] > 0)
    table["success"] = table["successes"].astype(str) + "/" + table["runs_ok"].astype(str)
    cells = [_rank_and_test(cell, ok) for _, cell in table.groupby(CELL, sort=True)]
    table = pd.concat(cells, ignore_index=True)
    columns = [
        *GROUP, "runs_ok", "runs_failed", "best_error_mean", "best_error_std", "best_error_median",
        "exact_best_error_median", "truth_error", "success", "successes", "success_rate",
        "translation_error_median_m", "rotation_error_median_deg", "evaluations_mean", "elapsed_median_s",
        "rank", "p_value", "p_value_holm", "a12", "a12_magnitude",
    ]  # fmt: skip
    return table[[column for column in columns if column in table.columns]]


def _rank_and_test(cell: pd.DataFrame, ok: pd.DataFrame) -> pd.DataFrame:
    cell = cell.sort_values(["best_error_median", "best_error_mean", "algorithm"], na_position="last")
    ranked = cell["best_error_median"].notna()
    cell = cell.assign(rank=pd.Series(np.arange(1, len(cell) + 1), index=cell.index).where(ranked).astype("Int64"))
    errors = {
        algorithm: group["best_error"].to_numpy(dtype=float)
        for algorithm, group in ok[
            (ok["map"] == cell["map"].iloc[0]) & (ok["problem"] == cell["problem"].iloc[0])
        ].groupby("algorithm")
    }
    p_value = np.full(len(cell), np.nan)
    a12 = np.full(len(cell), np.nan)
    if ranked.any():
        best = errors[cell["algorithm"].iloc[0]]
        for i, (algorithm, is_ranked) in enumerate(zip(cell["algorithm"], ranked, strict=True)):
            if i > 0 and is_ranked:
                p_value[i] = mann_whitney_p(best, errors[algorithm])
                a12[i] = vargha_delaney_a12(best, errors[algorithm])
    return cell.assign(
        p_value=p_value, p_value_holm=holm(p_value), a12=a12, a12_magnitude=[a12_magnitude(a) for a in a12]
    )
