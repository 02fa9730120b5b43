"""The benchmark ranking of a (map, problem) cell: success first, then the ERT to the success target, with
pairwise tests over all pairs of the cell.

Every stored run counts: a failed run (status failed, a timeout included) is an unsuccessful run, in the
success rate's denominator, in the ERT (targets.hitting_times) and in both tests; the table shows how many
failed. Pairwise, for every pair of algorithms of the cell: Fisher's exact test of the success counts, and the
log-rank test of the hitting times of the success target (right-censored at the cell's budget where a run never
hit it), each Holm-corrected over all pairs of the cell, with the direction: the ratio of the two ERTs and which
of the pair is faster.

A time-first cell (every run under a `time_budget_s`) is ranked as its question is asked: by success *within the
budget* (the run's first hit of the success target at or before its time budget: a method whose step overran the
budget and answered after it did not answer in time), then by the ERT in CPU seconds with the same criterion
(each run's seconds to that hit, or to its end capped at the budget, over the hits within it). Its rows say so
(`ranked_by`: `time`; `evaluations` elsewhere) and keep the final-pose success beside it (`successes_final`).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd

from slambench.analysis.load import CELL, GROUP
from slambench.analysis.stats import fisher_p, holm, logrank_p, wilson_interval
from slambench.analysis.targets import SECONDS_COLUMNS
from slambench.store.hitting import hit_columns
from slambench.store.schema import OUTCOMES
from slambench.store.targets import SUCCESS_KEY

OUTCOME_COLUMNS = {outcome: "outcome_" + outcome.replace("-", "_") for outcome in OUTCOMES}


def ranking_table(
    runs: pd.DataFrame, success_ert: pd.DataFrame, success_hits: pd.DataFrame | None = None
) -> pd.DataFrame:
    """One row per (map, problem, algorithm) of `runs` (all stored runs, optional columns filled), sorted by cell
    and rank. `success_ert`: the targets.ert_table rows of the success target; `success_hits`: the
    targets.hitting_times rows of the success target (for hit_then_left: ok runs that met the success target
    at some generation but whose final pose does not; None where no hitting times are known).

    rank: by success rate (highest first), then by ERT to the success target (lowest first, inf last), with
    competition ranking (1 2 2 4) for algorithms whose success rate and ERT are both equal (the label only orders
    the listing within a tie). The success rate carries a Wilson 95% interval. Shown, not ranked by: ert_s, the
    ERT in CPU seconds, success_median_s, the median CPU seconds of the search at which the runs that hit the
    success target hit it, and the median CPU seconds of the search and of the setup (a method's per-map
    precomputation, which a robot pays once).
    """
    left = pd.Series(dtype=float)
    if success_hits is not None and len(success_hits):
        leaver = success_hits["hit"].astype(bool) & ~success_hits["success"].astype(bool)
        left = success_hits.assign(_left=leaver).groupby(GROUP)["_left"].sum()
    rows = []
    for key, group in runs.groupby(GROUP, sort=True):
        done = group[group["status"] == "ok"]
        successful = done[done["success"].astype(bool)]
        successes, trials = len(successful), len(group)
        low, high = wilson_interval(successes, trials)
        known = done["outcome"].dropna()
        row = dict(zip(GROUP, key, strict=True)) | {
            "runs": trials,
            "runs_ok": len(done),
            "runs_failed": trials - len(done),
            "successes": successes,
            "success_rate": successes / trials,
            "success_low": low,
            "success_high": high,
            "hit_then_left": int(left.get(key, 0)) if len(left) else pd.NA,
            "outcome_known": len(known),
            **{column: int((known == outcome).sum()) for outcome, column in OUTCOME_COLUMNS.items()},
            "success_translation_median_m": successful["translation_error_m"].median(),
            "success_rotation_median_deg": np.degrees(successful["rotation_error_rad"].astype(float)).median(),
            "evaluations_median": done["evaluations"].astype(float).median(),
            "elapsed_median_s": done["elapsed_s"].astype(float).median(),
            # NaN for runs stored without CPU times
            "cpu_median_s": done.get("cpu_s", pd.Series(dtype=float)).astype(float).median(),
            "setup_median_s": done.get("setup_s", pd.Series(dtype=float)).astype(float).median(),
        }
        rows.append(row)
    table = pd.DataFrame(rows)
    table["hit_then_left"] = table["hit_then_left"].astype("Int64")
    # reindex: the seconds columns are NaN where `success_ert` has none
    ert = success_ert.set_index(GROUP).reindex(columns=["runs", "ert", "ert_low", "ert_high", *SECONDS_COLUMNS])
    table = table.join(ert.rename(columns={"runs": "ert_runs", "hit_median_s": "success_median_s"}), on=GROUP)
    table = _time_first(table, runs)
    cells = [_rank(cell) for _, cell in table.groupby(CELL, sort=True)]
    return pd.concat(cells, ignore_index=True)


def within_budget(group: pd.DataFrame) -> tuple[int, float]:
    """(successes within the time budget, ERT in CPU seconds to them) of one time-first cell's runs: a run's hit
    counts at or before its budget; each run spends its seconds to that hit, or to its end capped at the budget."""
    budget = group["time_budget_s"].astype(float).to_numpy()
    column = hit_columns(SUCCESS_KEY).cpu_s
    hit = group[column].astype(float).to_numpy() if column in group.columns else np.full(len(group), np.nan)
    cpu = group["cpu_s"].astype(float).fillna(0.0).to_numpy()
    within = np.isfinite(hit) & (hit <= budget)
    spent = np.where(within, hit, np.minimum(cpu, budget)).sum()
    hits = int(within.sum())
    return hits, (float(spent) / hits if hits else np.inf)


def _time_first(table: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """Time-first cells' rows: success and ERT within the budget (module docstring); `ranked_by` on every row."""
    table = table.assign(ranked_by="evaluations", successes_final=table["successes"])
    if "time_budget_s" not in runs.columns:
        return table
    for key, group in runs.groupby(GROUP, sort=True):
        if not group["time_budget_s"].notna().all():
            continue
        successes, ert_s = within_budget(group)
        row = (table[GROUP] == pd.Series(key, index=GROUP)).all(axis=1)
        trials = len(group)
        low, high = wilson_interval(successes, trials)
        table.loc[row, ["successes", "success_rate", "success_low", "success_high"]] = [
            successes,
            successes / trials,
            low,
            high,
        ]
        # The seconds' ERT with the same criterion as the success (its interval is the final poses': not shown).
        table.loc[row, ["ert_s", "ert_s_low", "ert_s_high", "ranked_by"]] = [ert_s, np.nan, np.nan, "time"]
    return table


def _rank(cell: pd.DataFrame) -> pd.DataFrame:
    """Competition ranking on (success rate, ERT): 1 + the number of algorithms strictly better; a time-first
    row's ERT is its seconds' (`_time_first`)."""
    timed = (cell["ranked_by"] == "time").to_numpy()
    ert_column = np.where(timed, cell["ert_s"].astype(float), cell["ert"].astype(float))
    rate, ert = cell["success_rate"].to_numpy(dtype=float), np.nan_to_num(ert_column, nan=np.inf)
    order = cell.assign(_rate=-rate, _ert=ert).sort_values(["_rate", "_ert", "algorithm"], kind="stable").index
    better = (rate[None, :] > rate[:, None]) | ((rate[None, :] == rate[:, None]) & (ert[None, :] < ert[:, None]))
    rank = pd.Series(1 + better.sum(axis=1), index=cell.index).astype("Int64")
    tied = pd.Series(rank.duplicated(keep=False), index=cell.index)
    return cell.assign(rank=rank, rank_tied=tied).loc[order]


def pairwise_tests(ranking: pd.DataFrame, success_hits: pd.DataFrame) -> pd.DataFrame:
    """Every pair (a, b) of algorithms within each cell, a listed above b: successes (of all runs), Fisher's exact
    p-value and its Holm adjustment over the cell's pairs, log-rank p-value of the success target's hitting
    times (each run without a hit censored at logrank_evaluations: the budget) and its Holm adjustment (a family
    of its own), and the direction: ert_a, ert_b, ert_ratio (ert_a / ert_b) and faster (the label of the pair
    with the lower ERT; "equal", or "neither" where neither hit)."""
    rows = []
    for (map_name, problem), cell in ranking.groupby(CELL, sort=False):
        cell = cell[cell["rank"].notna()]
        hits = success_hits[(success_hits["map"] == map_name) & (success_hits["problem"] == problem)]
        by_algorithm = {algorithm: group for algorithm, group in hits.groupby("algorithm")}
        empty = hits.iloc[:0]
        pairs = []
        for (_, a), (_, b) in combinations(cell.iterrows(), 2):
            ha, hb = by_algorithm.get(a["algorithm"], empty), by_algorithm.get(b["algorithm"], empty)
            pairs.append(
                {
                    "map": map_name, "problem": problem, "algorithm_a": a["algorithm"], "algorithm_b": b["algorithm"],
                    "success_a": f"{a['successes']}/{a['runs']}", "success_b": f"{b['successes']}/{b['runs']}",
                    "p_success": fisher_p(a["successes"], a["runs"], b["successes"], b["runs"]),
                    "p_hitting": logrank_p(
                        ha["logrank_evaluations"].to_numpy(), ha["hit"].to_numpy(),
                        hb["logrank_evaluations"].to_numpy(), hb["hit"].to_numpy(),
                    ),
                    **direction(a["algorithm"], a["ert"], b["algorithm"], b["ert"]),
                }
            )  # fmt: skip
        if pairs:
            frame = pd.DataFrame(pairs)
            frame["p_success_holm"] = holm(frame["p_success"].to_numpy())
            frame["p_hitting_holm"] = holm(frame["p_hitting"].to_numpy())
            rows.append(frame)
    columns = [
        "map", "problem", "algorithm_a", "algorithm_b", "success_a", "success_b", "p_success", "p_success_holm",
        "p_hitting", "p_hitting_holm", "ert_a", "ert_b", "ert_ratio", "faster",
    ]  # fmt: skip
    return pd.concat(rows, ignore_index=True)[columns] if rows else pd.DataFrame(columns=columns)


def direction(label_a: str, ert_a: float, label_b: str, ert_b: float) -> dict:
    """Which of a pair reaches the success target faster: ert_ratio = ert_a / ert_b (inf when only b hit, 0 when
    only a did, NaN when neither did or an ERT is unknown) and `faster`: the label with the lower ERT, "equal"
    or "neither" (no run of either hit)."""
    ert_a, ert_b = float(ert_a), float(ert_b)
    if np.isnan(ert_a) or np.isnan(ert_b):
        ratio, faster = np.nan, ""
    elif np.isinf(ert_a) and np.isinf(ert_b):
        ratio, faster = np.nan, "neither"
    else:
        ratio = np.inf if np.isinf(ert_a) else ert_a / ert_b
        faster = "equal" if ert_a == ert_b else (label_a if ert_a < ert_b else label_b)
    return {"ert_a": ert_a, "ert_b": ert_b, "ert_ratio": ratio, "faster": faster}


def instance_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (map, problem, instance, algorithm): degeneracy (the instance's, where known), successes, ok runs."""
    ok = runs[runs["status"] == "ok"]
    table = ok.groupby([*CELL, "instance", "algorithm"], sort=True).agg(
        degeneracy=("degeneracy", "first"),
        successes=("success", lambda s: int(s.astype(bool).sum())),
        runs_ok=("success", "size"),
    )
    return table.reset_index()
