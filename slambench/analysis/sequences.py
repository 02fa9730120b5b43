"""The numbers of a sequential results folder (problems tracking, kidnapped: a run is one window of a log's scans),
from its run rows alone (the tracking figures answers.trajectory defines, stored by the engine on each run row).

Per (map, problem, algorithm) over every stored run of the cell, windows x seeds (`sequence_table`):

- `runs`, `runs_ok`, `runs_failed`, `successes`, `success_rate` with its Wilson 95% interval (`success_low`,
  `success_high`): `success` is the run row's (localised at the window's end and over its last 2 m); a failed run
  (status failed, a timeout included) is an unsuccessful run that never localised.
- `localised` (runs that localised at some scan) and `localised_rate`.
- `localise_distance_median_m`, `localise_cpu_median_s`: the median over ALL runs of the distance travelled and of
  the CPU seconds spent until the run localised, a run that never localised (or failed) counting as +inf. So the
  median is inf unless more than half of the runs localised: a failure is never dropped from it.
- `ate_median_m`, `rpe_median_m` over the localised runs (`tracked_runs` of them): a localised run whose figure is
  NaN (an estimate in its range was NaN) counts as +inf; one that localised at its last scan has none and is left
  out.
- `localised_fraction_mean` (a failed run: 0) and `lost_events` (their sum).
- `rank` within the (map, problem): success rate (highest first), then the median CPU seconds to localise (lowest
  first, inf last), competition ranking (1 2 2 4) where both are equal (`rank_tied`), listed by label in a tie:
  the project's success-first ranking (analysis.ranking) with the CPU to localise in place of the ERT.

`pooled_table`: the same per (problem, algorithm) over all maps (map "all"). `localise_ecdf`: per (problem,
algorithm), the fraction of the (window x seed) runs localised by a distance travelled or by CPU seconds.
`worst_windows`: per (map, problem) the worst-solved window, the one the track figures show.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from slambench.analysis.stats import wilson_interval
from slambench.store.folder import ResultsFolder

SEQUENCE_PROBLEMS = ("tracking", "kidnapped")  # search.sequence.SEQUENCE_KINDS, which analysis may not import
SEQUENCE_CELL = ["map", "problem"]
SEQUENCE_GROUP = ["map", "problem", "algorithm"]
POOLED_MAP = "all"  # the `map` of the pooled rows
ECDF_AXES = {"distance": "localise_distance_m", "cpu": "localise_cpu_s"}

# summary.csv's columns, in order (scope: "map" for a (map, problem) row, "pooled" for a row over all maps)
TABLE_COLUMNS = [
    "scope", *SEQUENCE_GROUP, "rank", "rank_tied", "runs", "runs_ok", "runs_failed", "windows", "seeds",
    "successes", "success_rate", "success_low", "success_high", "localised", "localised_rate",
    "localise_distance_median_m", "localise_cpu_median_s", "tracked_runs", "ate_median_m", "rpe_median_m",
    "localised_fraction_mean", "lost_events",
]  # fmt: skip


def is_sequential_grid(grid: Mapping[str, Any] | None) -> bool:
    """Whether a stored grid's problems are sequential (tracking, kidnapped)."""
    problems = (grid or {}).get("problems") or []
    return isinstance(problems, list) and any(problem in SEQUENCE_PROBLEMS for problem in problems)


def is_sequential_folder(folder: Path) -> bool:
    """Whether the results folder's stored grid is sequential (False without a readable grid.yaml)."""
    try:
        return is_sequential_grid(ResultsFolder(Path(folder)).read_grid())
    except Exception:  # noqa: BLE001 - an unreadable grid: the single-scan report names the problem
        return False


def run_figures(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs with the figures every table reads, failed runs made explicit: `ok`, `succeeded` and `did_localise`
    (False for a failed run), `distance_to_localise` and `cpu_to_localise` (+inf where never localised),
    `fraction` (the localised fraction; 0 for a failed run), `lost` (0 for a failed run), `ate`, `rpe` (+inf where
    a localised run's figure is NaN, NaN where there is none: not localised, or localised at the last scan)."""
    runs = runs.copy()
    ok = (runs["status"] == "ok").to_numpy()
    localised = ok & _flag(runs, "localised")
    index = runs.get("localise_scans", pd.Series(np.nan, index=runs.index)).astype(float).to_numpy() - 1.0
    scans = runs.get("sequence_scans", pd.Series(np.nan, index=runs.index)).astype(float).to_numpy()
    tracked = localised & (scans - index >= 2)  # evo's ATE and RPE need two scans from the localising one
    figures = {
        "ok": ok,
        "succeeded": ok & _flag(runs, "success"),
        "did_localise": localised,
        "distance_to_localise": np.where(localised, _numbers(runs, "localise_distance_m"), np.inf),
        "cpu_to_localise": np.where(localised, _numbers(runs, "localise_cpu_s"), np.inf),
        "fraction": np.where(ok, np.nan_to_num(_numbers(runs, "localised_fraction"), nan=0.0), 0.0),
        "lost": np.where(ok, np.nan_to_num(_numbers(runs, "lost_events"), nan=0.0), 0.0),
        "tracked": tracked,
    }
    for column, source in (("ate", "ate_m"), ("rpe", "rpe_m")):
        values = _numbers(runs, source)
        figures[column] = np.where(tracked, np.where(np.isnan(values), np.inf, values), np.nan)
    return runs.assign(**figures)


def sequence_table(runs: pd.DataFrame, by: list[str] | None = None) -> pd.DataFrame:
    """One row per (map, problem, algorithm) of `runs` (every stored run, failed ones too), sorted by cell and rank:
    the columns of the module docstring (TABLE_COLUMNS), scope "map"."""
    figures = run_figures(runs)
    by = SEQUENCE_GROUP if by is None else by
    rows = []
    for key, group in figures.groupby(by, sort=True):
        successes, trials = int(group["succeeded"].sum()), len(group)
        low, high = wilson_interval(successes, trials)
        localised = int(group["did_localise"].sum())
        tracked = group[group["tracked"]]
        rows.append(
            dict(zip(by, key, strict=True))
            | {
                "runs": trials,
                "runs_ok": int(group["ok"].sum()),
                "runs_failed": trials - int(group["ok"].sum()),
                "windows": group["instance"].nunique() if "instance" in group else np.nan,
                "seeds": group["seed"].nunique() if "seed" in group else np.nan,
                "successes": successes,
                "success_rate": successes / trials,
                "success_low": low,
                "success_high": high,
                "localised": localised,
                "localised_rate": localised / trials,
                "localise_distance_median_m": _median(group["distance_to_localise"]),
                "localise_cpu_median_s": _median(group["cpu_to_localise"]),
                "tracked_runs": len(tracked),
                "ate_median_m": _median(tracked["ate"]),
                "rpe_median_m": _median(tracked["rpe"]),
                "localised_fraction_mean": float(group["fraction"].mean()),
                "lost_events": int(group["lost"].sum()),
            }
        )
    table = pd.DataFrame(rows)
    if table.empty:
        return pd.DataFrame(columns=TABLE_COLUMNS)
    if "map" not in table:
        table["map"] = POOLED_MAP
    cells = [_rank(cell) for _, cell in table.groupby(SEQUENCE_CELL, sort=True)]
    table = pd.concat(cells, ignore_index=True).assign(scope="map")
    return table[TABLE_COLUMNS]


def pooled_table(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per (problem, algorithm) over all maps (map "all", scope "pooled"), ranked within each problem."""
    table = sequence_table(runs, by=["problem", "algorithm"])
    return table.assign(map=POOLED_MAP, scope="pooled")


def summary_table(runs: pd.DataFrame) -> pd.DataFrame:
    """summary.csv: the (map, problem) rows, then the pooled rows of each problem."""
    return pd.concat([sequence_table(runs), pooled_table(runs)], ignore_index=True)


def localise_ecdf(runs: pd.DataFrame, axis: str = "distance") -> pd.DataFrame:
    """Per (problem, algorithm), over all maps, windows and seeds: `runs`, and the step points of the fraction of
    those runs localised by x (axis "distance": metres travelled, `localise_distance_m`; "cpu": CPU seconds,
    `localise_cpu_s`), one row per localised run in order of x: `x` and `fraction` (the share of all the runs,
    failed and never-localised ones included, localised at or before x). A group without a localised run has
    one row with x NaN and fraction 0."""
    if axis not in ECDF_AXES:
        raise ValueError(f"axis must be one of {', '.join(ECDF_AXES)}, not {axis!r}")
    figures = run_figures(runs)
    column = "distance_to_localise" if axis == "distance" else "cpu_to_localise"
    rows = []
    for (problem, algorithm), group in figures.groupby(["problem", "algorithm"], sort=True):
        values = np.sort(group[column].to_numpy(dtype=float))
        values = values[np.isfinite(values)]
        n = len(group)
        if values.size == 0:
            rows.append({"problem": problem, "algorithm": algorithm, "runs": n, "x": np.nan, "fraction": 0.0})
        for index, value in enumerate(values):
            rows.append(
                {"problem": problem, "algorithm": algorithm, "runs": n, "x": value, "fraction": (index + 1) / n}
            )
    return pd.DataFrame(rows, columns=["problem", "algorithm", "runs", "x", "fraction"])


def fraction_localised_by(runs: pd.DataFrame, limits: np.ndarray, axis: str = "distance") -> np.ndarray:
    """The fraction of `runs` (all of them) localised by each of `limits` (metres or CPU seconds)."""
    figures = run_figures(runs)
    values = figures["distance_to_localise" if axis == "distance" else "cpu_to_localise"].to_numpy(dtype=float)
    limits = np.asarray(limits, dtype=float)
    if len(values) == 0:
        return np.zeros(limits.shape)
    return (values[None, :] <= limits.reshape(-1, 1)).mean(axis=1).reshape(limits.shape)


def worst_windows(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (map, problem), the worst-solved window: the lowest success share over all its runs (every method and
    seed; a failed run is unsuccessful), ties broken by the lowest mean localised fraction (a failed run's is 0),
    then by the lowest id (natural order: seq-53 before seq-118). Columns map, problem, instance, success_share,
    localised_fraction_mean, runs."""
    figures = run_figures(runs)
    shares = (
        figures.groupby([*SEQUENCE_CELL, "instance"], sort=True)
        .agg(success_share=("succeeded", "mean"), localised_fraction_mean=("fraction", "mean"), runs=("ok", "size"))
        .reset_index()
    )
    shares["_order"] = shares["instance"].map(natural_key)
    shares = shares.sort_values([*SEQUENCE_CELL, "success_share", "localised_fraction_mean", "_order"], kind="stable")
    worst = shares.groupby(SEQUENCE_CELL, sort=True).head(1).drop(columns="_order")
    return worst.reset_index(drop=True)


def natural_key(text: object) -> tuple:
    """A sort key reading the digits of `text` as numbers: seq-53 < seq-118."""
    parts = re.split(r"(\d+)", str(text))
    return tuple((0, int(part), "") if part.isdigit() else (1, 0, part) for part in parts)


def _rank(cell: pd.DataFrame) -> pd.DataFrame:
    """Competition ranking on (success rate, median CPU to localise): 1 + the number of algorithms strictly better."""
    rate = cell["success_rate"].to_numpy(dtype=float)
    cpu = cell["localise_cpu_median_s"].fillna(np.inf).to_numpy(dtype=float)
    order = cell.assign(_rate=-rate, _cpu=cpu).sort_values(["_rate", "_cpu", "algorithm"], kind="stable").index
    better = (rate[None, :] > rate[:, None]) | ((rate[None, :] == rate[:, None]) & (cpu[None, :] < cpu[:, None]))
    rank = pd.Series(1 + better.sum(axis=1), index=cell.index).astype("Int64")
    tied = pd.Series(rank.duplicated(keep=False), index=cell.index)
    return cell.assign(rank=rank, rank_tied=tied).loc[order]


def _median(values: pd.Series) -> float:
    """The median, +inf values included as values (NaN without any)."""
    values = values.to_numpy(dtype=float)
    return float(np.median(values)) if values.size else float("nan")


def _flag(runs: pd.DataFrame, column: str) -> np.ndarray:
    if column not in runs:
        return np.zeros(len(runs), dtype=bool)
    return runs[column].astype("boolean").fillna(False).to_numpy(dtype=bool)


def _numbers(runs: pd.DataFrame, column: str) -> np.ndarray:
    if column not in runs:
        return np.full(len(runs), np.nan)
    return pd.to_numeric(runs[column], errors="coerce").astype(float).to_numpy()
