"""The ceiling of an objective: how often its certified optimum is the truth, and how close each method comes
within that reach.

- The **ceiling** of (map, problem, kernel): the share of its instances whose certified optimum E* (the run rows'
  optimum_* columns, one value per instance) lies within the success thresholds of the ground truth, with a
  Wilson interval. No optimizer of that objective can succeed more often than the ceiling, except by stopping
  away from the objective's minimum.
- Per algorithm: **success** (its successes over its ok runs) and **success within reach** (its successes over
  its runs on the instances where the ceiling holds), each with a Wilson interval, and its outcome counts
  (solved / optimum-elsewhere / not-converged).

Pure functions over a runs DataFrame (slambench.analysis.load; a folder without a `kernel` column is read as
`squared`); ok runs with a certified optimum only. The thresholds are the grid's (`success:`; the defaults are
0.2 m and 2 degrees).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from slambench.analysis.stats import wilson_interval
from slambench.store.schema import OUTCOMES

DEFAULT_TRANSLATION_M = 0.2  # the grid's default success thresholds (SuccessThresholds)
DEFAULT_ROTATION_DEG = 2.0
CEILING_CELL = ["map", "problem", "kernel"]


def _with_optimum(runs: pd.DataFrame) -> pd.DataFrame:
    runs = runs[(runs["status"] == "ok") & runs["optimum_translation_m"].notna()]
    if "kernel" not in runs.columns:
        runs = runs.assign(kernel="squared")
    return runs


def instance_reach(
    runs: pd.DataFrame, translation_m: float = DEFAULT_TRANSLATION_M, rotation_deg: float = DEFAULT_ROTATION_DEG
) -> pd.DataFrame:
    """Per (map, problem, kernel, instance): `reachable`, whether E*'s pose is within the thresholds of the truth."""
    runs = _with_optimum(runs)
    keys = [*CEILING_CELL, "instance"]
    first = runs.groupby(keys, sort=True)[["optimum_translation_m", "optimum_rotation_rad"]].first().reset_index()
    first["reachable"] = (first["optimum_translation_m"] <= translation_m) & (
        first["optimum_rotation_rad"] <= math.radians(rotation_deg)
    )
    return first[[*keys, "reachable"]]


def ceiling(
    runs: pd.DataFrame, translation_m: float = DEFAULT_TRANSLATION_M, rotation_deg: float = DEFAULT_ROTATION_DEG
) -> pd.DataFrame:
    """Per (map, problem, kernel): instances, reachable (E* within the thresholds), ceiling = their share, low/high
    (its 95% Wilson interval)."""
    reach = instance_reach(runs, translation_m, rotation_deg)
    rows = []
    for cell, group in reach.groupby(CEILING_CELL, sort=True):
        count, reachable = len(group), int(group["reachable"].sum())
        low, high = wilson_interval(reachable, count)
        rows.append((*cell, count, reachable, reachable / count, low, high))
    return pd.DataFrame(rows, columns=[*CEILING_CELL, "instances", "reachable", "ceiling", "low", "high"])


def success_within_reach(
    runs: pd.DataFrame, translation_m: float = DEFAULT_TRANSLATION_M, rotation_deg: float = DEFAULT_ROTATION_DEG
) -> pd.DataFrame:
    """Per (map, problem, kernel, algorithm): runs, successes, success (+ low/high), runs_in_reach,
    successes_in_reach, within_reach (+ low/high: NaN without runs in reach), and a count per outcome."""
    runs = _with_optimum(runs)
    reach = instance_reach(runs, translation_m, rotation_deg)
    keys = [*CEILING_CELL, "instance"]
    runs = runs.merge(reach, on=keys, how="left")
    rows = []
    for cell, group in runs.groupby([*CEILING_CELL, "algorithm"], sort=True):
        success = group["success"].astype(bool).to_numpy()
        in_reach = group["reachable"].astype(bool).to_numpy()
        low, high = wilson_interval(int(success.sum()), len(success))
        reach_low, reach_high = wilson_interval(int(success[in_reach].sum()), int(in_reach.sum()))
        within = success[in_reach].mean() if in_reach.any() else np.nan
        outcomes = group["outcome"].value_counts() if "outcome" in group else pd.Series(dtype=int)
        rows.append(
            (
                *cell,
                len(success),
                int(success.sum()),
                float(success.mean()),
                low,
                high,
                int(in_reach.sum()),
                int(success[in_reach].sum()),
                float(within),
                reach_low,
                reach_high,
                *(int(outcomes.get(outcome, 0)) for outcome in OUTCOMES),
            )
        )
    columns = [*CEILING_CELL, "algorithm", "runs", "successes", "success", "low", "high"]
    columns += ["runs_in_reach", "successes_in_reach", "within_reach", "within_low", "within_high", *OUTCOMES]
    return pd.DataFrame(rows, columns=columns)
