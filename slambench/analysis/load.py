"""From a results folder to numbers: loading, mean curves with bootstrap bands, the summary table and the report.

A results folder (DESIGN.md section 3) holds one Parquet file per finished run in runs/ and one per run in
generations/. Only runs whose row exists are finished; generation rows of runs without one (interrupted) are
ignored, and failed runs (status "failed", NaN numbers) are counted but excluded from every statistic.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from slambench.errors import ResultsError, SlambenchError
from slambench.stats import a12_magnitude, bootstrap_mean_band, holm, mann_whitney_p, vargha_delaney_a12
from slambench.store import GENERATIONS_DIR, RUNS_DIR, read_grid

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
REPORT_FORMATS = ("md", "csv", "html")
# Columns of the second wave (DESIGN.md section 3): null until filled, absent from older folders. Missing ones are
# added as nulls; a missing or null `instance` is the map entry itself (one instance per map, as before suites).
OPTIONAL_RUN_COLUMNS = (
    "instance", "budget", "degeneracy", "optimum_error", "optimum_gap", "optimum_x", "optimum_y", "optimum_alpha",
    "optimum_translation_m", "optimum_rotation_rad", "outcome",
)  # fmt: skip
OUTCOMES = ("solved", "optimum-elsewhere", "not-converged")
MAX_GRID_POINTS = 500  # evaluations / seconds axes: at most this many points on the common grid


@dataclass(frozen=True)
class Results:
    """A loaded results folder: every stored run (ok and failed) and the generation rows of the ok runs."""

    folder: Path
    runs: pd.DataFrame
    generations: pd.DataFrame

    @property
    def ok_runs(self) -> pd.DataFrame:
        return self.runs[self.runs["status"] == "ok"]


def load_results(folder: Path, *, generations: bool = True, require_generations: bool = True) -> Results:
    """Load a results folder; ResultsError (one line naming the folder) if it is missing, empty or foreign.

    require_generations=False: a folder without generation rows of ok runs loads with an empty generations table
    (the report then has no hitting times) rather than failing; unreadable files still fail."""
    folder = Path(folder)
    if not folder.exists():
        raise ResultsError("no such results folder", source=folder)
    if not folder.is_dir():
        raise ResultsError("not a results folder (it is a file)", source=folder)
    if not (folder / RUNS_DIR).is_dir():
        raise ResultsError(f"not a slambench results folder (it has no {RUNS_DIR}/ folder)", source=folder)
    runs = _read_table(folder, RUNS_DIR, RUN_COLUMNS)
    if runs is None:
        raise ResultsError(f"no runs stored yet (the {RUNS_DIR}/ folder is empty)", source=folder)
    table = pd.DataFrame(columns=list(GENERATION_COLUMNS))
    if generations:
        stored = _read_table(folder, GENERATIONS_DIR, GENERATION_COLUMNS)
        ok_ids = runs.loc[runs["status"] == "ok", "run_id"]
        if ok_ids.empty and require_generations:
            raise ResultsError(f"no ok runs to draw (all {len(runs)} stored runs failed)", source=folder)
        if (stored is None or not stored["run_id"].isin(ok_ids).any()) and require_generations:
            raise ResultsError(f"no generation rows of finished runs in {GENERATIONS_DIR}/", source=folder)
        if stored is not None:
            table = stored[stored["run_id"].isin(ok_ids)].reset_index(drop=True)
    runs = with_optional_columns(runs)
    # The run's instance is the truth for its generation rows (older folders have none there).
    table = table.assign(instance=table["run_id"].map(runs.set_index("run_id")["instance"]))
    return Results(folder=folder, runs=runs, generations=table)


def with_optional_columns(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs table with every OPTIONAL_RUN_COLUMNS column present (nulls where unknown) and `instance` set."""
    runs = runs.copy()
    for column in OPTIONAL_RUN_COLUMNS:
        if column not in runs.columns:
            runs[column] = None if column in ("instance", "outcome") else np.nan
        elif column not in ("instance", "outcome"):
            runs[column] = runs[column].astype(float)
    runs["instance"] = runs["instance"].where(runs["instance"].notna(), runs["map"]).astype(str)
    return runs


def _read_table(folder: Path, subfolder: str, required: tuple[str, ...]) -> pd.DataFrame | None:
    # One file per run; names starting with "." or "_" are temporary files of atomic writes (as for pyarrow).
    files = sorted(p for p in (folder / subfolder).glob("*.parquet") if not p.name.startswith((".", "_")))
    if not files:
        return None
    tables = []
    for path in files:
        try:
            tables.append(pq.read_table(path))
        except (pa.ArrowException, OSError) as error:
            raise ResultsError(f"unreadable Parquet file {path.name}: {error}", source=folder / subfolder) from None
    try:
        table = pa.concat_tables(tables, promote_options="default")
    except pa.ArrowException as error:
        raise ResultsError(f"files with incompatible columns: {error}", source=folder / subfolder) from None
    missing = [column for column in required if column not in table.column_names]
    if missing:
        raise ResultsError(
            f"not a slambench results folder ({subfolder}/ lacks columns {', '.join(missing)})", source=folder
        )
    return table.to_pandas()


# ---------------------------------------------------------------------------------------------- curves


def curves(results: Results, *, metric: str = "best", x: str = "generation") -> pd.DataFrame:
    """Every algorithm's mean curve over seeds with its 95% bootstrap band, per (map, problem).

    Returns one row per (map, problem, algorithm, x point): n_runs, x, n_running (runs whose last record is at or
    after x: the others contribute their carried-forward final value), mean, low, high.

    Every run's curve is first put on a grid common to its (map, problem) cell, stepwise: the value at a grid
    point is the run's value at its last record at or before that point, so that seeds (and algorithms) are
    averaged at the same x.
    - x = generation: the grid is 1 .. the cell's largest generation. ICP stops early (its error no longer
      changes) and so has fewer generations; its last value is carried forward to the common horizon, because
      that pose is what the run delivers at every later generation, and because averaging only the seeds still
      running would make the mean jump each time one stops.
    - x = evaluations or seconds: the records of different runs fall at different x (ICP spends 1 evaluation per
      generation, the others a population; wall time varies), so each run is interpolated onto a common grid
      (the union of the recorded x values, or MAX_GRID_POINTS evenly spaced ones when that is larger), again
      stepwise and carried forward after the run ends. Before a run's first record it has no value, and the
      algorithm's mean starts where all its runs have one.
    """
    column = check_option(metric, METRICS, "--metric")
    x_column = check_option(x, X_AXES, "--x")
    frames = []
    for cell_key, cell in results.generations.groupby(CELL, sort=True):
        grid = _common_grid(cell[x_column].to_numpy(dtype=float), integral=(x == "generation"))
        for algorithm, rows in cell.groupby("algorithm", sort=True):
            per_run = [run for _, run in rows.sort_values(x_column).groupby("run_id", sort=True)]
            matrix = np.stack(
                [
                    _step_values(run[x_column].to_numpy(dtype=float), run[column].to_numpy(dtype=float), grid)
                    for run in per_run
                ]
            )
            last_x = np.array([run[x_column].iloc[-1] for run in per_run], dtype=float)
            mean, low, high = bootstrap_mean_band(matrix)
            frames.append(
                pd.DataFrame(
                    {
                        "map": cell_key[0],
                        "problem": cell_key[1],
                        "algorithm": algorithm,
                        "n_runs": matrix.shape[0],
                        "x": grid,
                        "n_running": (last_x[:, None] >= grid[None, :]).sum(axis=0),
                        "mean": mean,
                        "low": low,
                        "high": high,
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)


def _common_grid(x_values: np.ndarray, *, integral: bool) -> np.ndarray:
    if integral:
        return np.arange(1.0, x_values.max() + 1.0)
    unique = np.unique(x_values)
    if unique.size <= MAX_GRID_POINTS:
        return unique
    return np.linspace(unique[0], unique[-1], MAX_GRID_POINTS)


def _step_values(x_values: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """A run's value at each grid point: that of its last record at or before it (NaN before its first)."""
    index = np.searchsorted(x_values, grid, side="right") - 1
    stepped = values[np.maximum(index, 0)]
    return np.where(index >= 0, stepped, np.nan)


def check_option(value: str, options: dict[str, str] | tuple[str, ...], key: str) -> str:
    """The option's value (or, for a dict of choices, what it maps to); SlambenchError naming the key if unknown."""
    if value not in options:
        raise SlambenchError(f"unknown value {value!r}; choose one of {', '.join(options)}", key=key)
    return options[value] if isinstance(options, dict) else value


# ----------------------------------------------------------------------------------------- summary table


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


# ---------------------------------------------------------------------------------------------- report


def report_folder(folder: Path, fmt: str = "md") -> str:
    """The report of a results folder (slambench.report.report_folder: summary.md, summary.csv, report.html)."""
    from slambench.report import report_folder as write_report

    return write_report(folder, fmt)


MARKDOWN_NOTES = """\
Columns (statistics over the ok runs; failed runs are counted, never averaged):
- **E**: the run's final best error, the sum of squared distances between the scan points (at the pose found)
  and their nearest map points, in m^2, under the run's objective; lower is better. The paper's curves plot
  the best E of each generation; the final E is the best found in the whole run. *exact E* is that pose under
  the exact (KD-tree) objective, *E at truth* the exact E at the ground-truth pose: a final E below it means the
  minimum of E is not at the ground truth.
- **success**: runs whose final pose is within {thresholds} of the ground truth,
  out of the ok runs.
- **transl.**, **rot.**: median translation (m) and rotation (degrees) errors of the final pose.
  **evals**: mean evaluations of E per run. **time**: median wall time per run (s).
- **rank**: by median final E within the (map, problem) cell, ties broken by the mean; 1 is the cell's best.
- **p (Holm)**: two-sided Mann-Whitney U test of this algorithm's final E against the cell's best,
  Holm-corrected over the comparisons of the cell (the best's own row is blank).
- **A12**: Vargha-Delaney effect size P(X < Y) + 0.5 P(X = Y), X a run of the cell's best and Y a run of this
  algorithm: 0.5 no difference, 1 the best is always lower; |A12 - 0.5| >= 0.06 / 0.14 / 0.21 is a small /
  medium / large effect.
"""

MARKDOWN_COLUMNS = {  # header -> (column, format)
    "rank": ("rank", "d"),
    "algorithm": ("algorithm", "s"),
    "ok": ("runs_ok", "d"),
    "failed": ("runs_failed", "d"),
    "E mean": ("best_error_mean", ".4g"),
    "E std": ("best_error_std", ".4g"),
    "E median": ("best_error_median", ".4g"),
    "exact E median": ("exact_best_error_median", ".4g"),
    "E at truth": ("truth_error", ".4g"),
    "success": ("success", "s"),
    "transl. median (m)": ("translation_error_median_m", ".3g"),
    "rot. median (deg)": ("rotation_error_median_deg", ".3g"),
    "evals": ("evaluations_mean", ".0f"),
    "time median (s)": ("elapsed_median_s", ".3g"),
    "p (Holm)": ("p_value_holm", ".2g"),
    "A12": ("a12", ".2f"),
}


def to_markdown(table: pd.DataFrame, results: Results) -> str:
    """The summary as Markdown: a header explaining the columns, then one table per (map, problem) cell."""
    runs = results.runs
    failed = int((runs["status"] != "ok").sum())
    lines = [
        f"# slambench summary: {results.folder.name}",
        "",
        f"{len(runs)} runs ({len(runs) - failed} ok, {failed} failed) in {table.groupby(CELL).ngroups} "
        f"(map, problem) cells; objective: {', '.join(sorted(runs['objective'].dropna().unique()))}.",
        "",
        MARKDOWN_NOTES.format(thresholds=_success_thresholds(results.folder)),
    ]
    headers = [header for header, (column, _) in MARKDOWN_COLUMNS.items() if column in table.columns]
    for (map_name, problem), cell in table.groupby(CELL, sort=True):
        lines += [f"## {map_name} map, {problem} problem", ""]
        lines.append("| " + " | ".join(headers) + " |")
        lines.append("|" + "|".join("---" if header == "algorithm" else "---:" for header in headers) + "|")
        for _, row in cell.iterrows():
            cells = [_format(row[MARKDOWN_COLUMNS[header][0]], MARKDOWN_COLUMNS[header][1]) for header in headers]
            if row["a12_magnitude"]:
                cells[headers.index("A12")] += f" ({row['a12_magnitude']})"
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def _success_thresholds(folder: Path) -> str:
    """The thresholds the runs were judged by, as the stored grid says (the success column is the truth; this
    only words the header, so an unreadable grid file falls back to the defaults' wording)."""
    try:
        success = (read_grid(folder) or {})["success"]
        return (
            f"{float(success['translation_m']):g} m and {float(success['rotation_deg']):g} degrees (as the grid sets)"
        )
    except (ResultsError, TypeError, KeyError, ValueError):
        return "the grid's thresholds (0.2 m and 2 degrees\n  unless it sets others)"


def _format(value: object, spec: str) -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and np.isnan(value)):
        return ""
    if spec == "s":
        return str(value)
    return format(int(value) if spec == "d" else float(value), spec)
