"""Success within fixed CPU times, each run's end told apart: a method that ended is done, a run cut is censored.

A robot asks "does it localise me within t seconds of CPU". A run that reached the success target at
`hit_cpu_s_success` <= t succeeded within t. A run without success by t is one of two kinds:
- done: it ended by its method's own rule (`stop` finished or stalled: ICP converged, csm's search complete) or
  failed; it would not succeed later, so it is a failure at every t;
- censored: the grid's limit cut it (`stop` budget, generations, time or timeout) at its `cpu_s`, before t; what
  it would have done by t is unknown, so it leaves the count there.
With k successes by t and c runs censored before t out of n, success within t lies between k / n (every censored
run would have failed) and (k + c) / n (every one would have succeeded), the table's `success_low` and
`success_high`: no assumption made. `success_km` is the Kaplan-Meier estimate 1 - S(t) over the hitting times (a
done run stays at risk for ever, a censored one until its stop), which assumes the cut runs are like the others
at their stop; a run cut by an evaluation budget is usually a hard one (informative censoring), so it leans high.
With no censored run before t all three are k / n. Rows stored before the `stop` column have it inferred from
their evaluations, generations and CPU seconds (`run_stops`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from slambench.analysis.load import GROUP
from slambench.store.targets import ERROR_TARGETS, SUCCESS_KEY, hit_columns

FIXED_TIMES_S = (0.01, 0.1, 1.0)
CUT_STOPS = frozenset({"budget", "generations", "time", "timeout"})  # the grid's limits; every other stop is done
FIXED_TIME_COLUMNS = [
    "runs",
    "successes",
    "stopped",
    "censored",
    "running",
    "success_low",
    "success_high",
    "success_km",
]
HIT_COLUMN = hit_columns(SUCCESS_KEY).cpu_s
PROFILE_START_S = 1e-3  # a robot's shortest latency of interest: the profile's first t
PROFILE_PER_DECADE = 4  # t's of the profile per factor of ten
PROFILE_TARGETS = (("success", SUCCESS_KEY), *((target.name, target.column_key) for target in ERROR_TARGETS))
PROFILE_COLUMNS = ["runs", "reached", "censored", "reached_low", "reached_high"]


def run_stops(runs: pd.DataFrame) -> pd.Series:
    """Why each run ended: its stored `stop`, else inferred by the loop's own rule (engine.loop: the grid's limit
    first): a failed run "timeout" or "failed"; an ok one "time" when it spent its time budget, "budget" its
    evaluations, "generations" its generations, else "finished"."""
    stored = runs["stop"] if "stop" in runs.columns else pd.Series(None, index=runs.index, dtype=object)

    def column(name: str) -> pd.Series:
        return runs[name].astype(float) if name in runs.columns else pd.Series(np.nan, index=runs.index)

    failed = runs["status"] != "ok"
    timed_out = runs.get("message", pd.Series("", index=runs.index)).fillna("").str.startswith("timed out")
    budget, evaluations = column("budget"), column("evaluations")
    time_budget, cpu = column("time_budget_s"), column("cpu_s")
    generations, run = column("generations"), column("generations_run")
    inferred = np.select(
        [
            failed & timed_out,
            failed,
            time_budget.notna() & (cpu >= time_budget),
            budget.notna() & (evaluations >= budget),
            budget.isna() & generations.notna() & (run >= generations),
        ],
        ["timeout", "failed", "time", "budget", "generations"],
        default="finished",
    )
    return stored.where(stored.notna(), pd.Series(inferred, index=runs.index)).astype(str)


def success_within(hits: np.ndarray, stops: np.ndarray, t: float) -> tuple[float, int, int]:
    """(Kaplan-Meier success within t, successes by t, runs censored before t) of one cell's runs.

    hits: each run's CPU seconds to success (NaN without success); stops: each run's CPU seconds at its end when
    the grid's limit cut it (censored there), +inf when it was done (at risk for ever)."""
    hits, stops = np.asarray(hits, dtype=float), np.asarray(stops, dtype=float)
    if not len(hits):
        return math.nan, 0, 0
    hit = np.isfinite(hits) & (hits <= t)
    censored = ~hit & (stops < t)  # a run's hit never comes after its stop: cut before t, and no success by then
    survival = 1.0
    for time in np.unique(hits[hit]):
        at_risk = np.sum(np.where(np.isfinite(hits), hits >= time, False) | (~np.isfinite(hits) & (stops >= time)))
        survival *= 1.0 - np.sum(hits[hit] == time) / at_risk
    return 1.0 - survival, int(hit.sum()), int(censored.sum())


def fixed_time_table(runs: pd.DataFrame, times: Sequence[float] = FIXED_TIMES_S) -> pd.DataFrame:
    """Per (map, problem, algorithm) and t: runs; by t, the runs that succeeded, that stopped without success by
    their method's rule (or failed), that the grid's limit cut before t (censored) and that are still running;
    success within t's bounds (success_low = successes / runs, success_high = (successes + censored) / runs) and
    success_km.

    A cell's t's end at its time budget where the grid gave one (the budget itself is a t): beyond it every run is
    cut, nothing is known. success_km is the Kaplan-Meier estimate only where no run is censored before t, where
    it is successes / runs: the censoring here is by evaluation caps and timeouts, which cut the slow runs, so it
    is informative and Kaplan-Meier's carried-forward survival would overstate success (NaN there; the bounds
    say what is known). `times` are in the runs' CPU-seconds unit (reference seconds after
    analysis.machines.per_reference_seconds)."""
    frame = _hits_and_ends(runs, HIT_COLUMN)
    rows = []
    for key, cell in frame.groupby(GROUP, sort=True):
        budget = cell["_budget"].max()
        limit = float(budget) if np.isfinite(budget) else math.inf
        within = sorted({t for t in times if t <= limit} | ({limit} if np.isfinite(limit) else set()))
        hits, cut, done = (cell[column].to_numpy() for column in ("_hit", "_end", "_done"))
        n = len(cell)
        for t in within:
            _, successes, censored = success_within(hits, cut, t)
            hit = np.isfinite(hits) & (hits <= t)
            stopped = int(np.sum(~hit & (done <= t)))
            rows.append({**dict(zip(GROUP, key, strict=True)), "t_s": t, "runs": n, "successes": successes,
                         "stopped": stopped, "censored": censored, "running": n - successes - stopped - censored,
                         "success_low": successes / n, "success_high": (successes + censored) / n,
                         "success_km": successes / n if censored == 0 else math.nan})  # fmt: skip
    return pd.DataFrame(rows, columns=[*GROUP, "t_s", *FIXED_TIME_COLUMNS])


def _hits_and_ends(runs: pd.DataFrame, hit_column: str) -> pd.DataFrame:
    """runs' GROUP columns with _hit (CPU seconds to the target, NaN without), _end (CPU seconds where the grid's
    limit cut the run, +inf for a run that was done), _done (CPU seconds where a done run ended by its own rule or
    failed, +inf for a cut one) and _budget (the run's time budget, NaN without one)."""
    cut = run_stops(runs).isin(CUT_STOPS).to_numpy()
    hits = runs[hit_column].astype(float).to_numpy() if hit_column in runs.columns else np.full(len(runs), np.nan)
    cpu = runs["cpu_s"].astype(float).fillna(0.0).to_numpy()
    ends, done = np.where(cut, cpu, np.inf), np.where(cut, np.inf, cpu)
    return runs[GROUP].assign(_hit=hits, _end=ends, _done=done, _budget=runs.get("time_budget_s", np.nan))


def log_time_grid(end: float, start: float = PROFILE_START_S, per_decade: int = PROFILE_PER_DECADE) -> list[float]:
    """start, start * 10^(1/per_decade), ... up to `end`, and `end` itself (a grid of one t where end <= start)."""
    if not end > start:
        return [start]
    steps = int(math.floor(per_decade * math.log10(end / start) + 1e-9))
    grid = [start * 10 ** (k / per_decade) for k in range(steps + 1)]
    return grid if math.isclose(grid[-1], end, rel_tol=1e-9) else [*grid, end]


def anytime_profile(runs: pd.DataFrame, per_decade: int = PROFILE_PER_DECADE) -> pd.DataFrame:
    """Per (map, problem, algorithm), target (success, then each E target) and t on a log grid from 1 ms to the
    cell's time budget (its longest run's CPU seconds without one): runs, reached (by t), censored (cut before
    t without reaching it), reached_low = reached / runs and reached_high = (reached + censored) / runs.

    An E target counts only the runs whose instance has a known certified optimum (none: no rows)."""
    known = runs.groupby(["map", "instance", "problem"])["optimum_error"].transform("max").notna()
    rows = []
    for target, key in PROFILE_TARGETS:
        subset = runs if key == SUCCESS_KEY else runs[known]
        if subset.empty:
            continue
        frame = _hits_and_ends(subset, hit_columns(key).cpu_s).assign(_cpu=subset["cpu_s"].astype(float))
        for cell_key, cell in frame.groupby(GROUP, sort=True):
            budget = cell["_budget"].max()
            end = float(budget) if np.isfinite(budget) else float(cell["_cpu"].max())
            hits, ends, n = cell["_hit"].to_numpy(), cell["_end"].to_numpy(), len(cell)
            for t in log_time_grid(end, per_decade=per_decade):
                _, reached, censored = success_within(hits, ends, t)
                rows.append({**dict(zip(GROUP, cell_key, strict=True)), "target": target, "t_s": t, "runs": n,
                             "reached": reached, "censored": censored, "reached_low": reached / n,
                             "reached_high": (reached + censored) / n})  # fmt: skip
    return pd.DataFrame(rows, columns=[*GROUP, "target", "t_s", *PROFILE_COLUMNS])


def stop_counts(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (map, problem, algorithm): how many runs ended by each stop (the rule applied to each, said)."""
    counts = runs[GROUP].assign(stop=run_stops(runs)).value_counts().unstack(fill_value=0)
    return counts.reset_index()
