"""overview.md: a folder's verdicts on one page, the tables a paper (or this project's README) quotes, written by
code so that no number is copied by hand.

- Success: one row per method, one column per cell, "k/n (rate, [Wilson 95%]) #rank" with the cell's rank of
  summary.csv (success first, then ERT; a time-first grid by success within its budget, then ERT in seconds).
  Methods in the order of their mean rank over the cells they ran in. A grid of several maps adds, first, one
  column per problem pooled over its maps ("all N maps": the runs summed, no rank).
- Within fixed CPU times (grids with a time budget): one row per cell and t of fixed_times.csv, one column per
  method, the share of the runs that reached the success target by t; where runs were censored before t, the
  bounds (every censored run failed, every one succeeded) follow. Several maps: the pooled rows first.
- The comparisons asked for with --side-by-side are in side_by_side.md (report.side_by_side), judged by instance
  with Holm over that file; the report's provenance closes the page.
"""

from __future__ import annotations

import math

import pandas as pd

from slambench.analysis.stats import wilson_interval
from slambench.analysis.tables import Report
from slambench.report.provenance import provenance_lines


def overview_markdown(report: Report, folder_name: str) -> str:
    """The folder's overview page as Markdown."""
    summary = report.summary
    cells = _cells(summary)
    order = _method_order(summary)
    lines = [f"# {folder_name}: the verdicts at a glance", ""]
    lines += ["## Success", "", _success_note(summary), ""]
    pooled = _pooled_success(summary, order)
    headers = ["algorithm", *pooled.columns, *[", ".join(cell) for cell in cells]]
    rows = [[row[0], *pooled.loc[row[0]].tolist(), *row[1:]] for row in _success_rows(summary, cells, order)]
    lines += _table(headers, rows)
    times = report.fixed_times
    if _has_time_budget(report.results.runs) and len(times):
        unit = "ref. s" if report.per_reference_second else "s"
        lines += ["## Within fixed CPU times", "", _time_note(unit), ""]
        lines += _table([f"within ({unit})", *order], _time_rows(_with_pooled_times(times), order, unit))
    lines += provenance_lines(report.results.runs, folder_name)
    return "\n".join(lines)


def _cells(summary: pd.DataFrame) -> list[tuple[str, ...]]:
    columns = ["map", "problem"] + (["kernel"] if "kernel" in summary else [])
    return [tuple(str(value) for value in key) for key in summary[columns].drop_duplicates().itertuples(index=False)]


def _cell_rows(summary: pd.DataFrame, cell: tuple[str, ...]) -> pd.DataFrame:
    columns = ["map", "problem"] + (["kernel"] if "kernel" in summary else [])
    mask = pd.Series(True, index=summary.index)
    for column, value in zip(columns, cell, strict=True):
        mask &= summary[column].astype(str) == value
    return summary[mask]


def _method_order(summary: pd.DataFrame) -> list[str]:
    ranks = summary.groupby("algorithm", sort=False)["rank"].mean()
    return sorted(ranks.index, key=lambda name: (float(ranks[name]), str(name)))


def _success_rows(summary: pd.DataFrame, cells: list[tuple[str, ...]], order: list[str]) -> list[list[str]]:
    by_cell = {cell: _cell_rows(summary, cell).set_index("algorithm") for cell in cells}
    rows = []
    for algorithm in order:
        row = [algorithm]
        for cell in cells:
            table = by_cell[cell]
            if algorithm not in table.index:
                row.append("-")
                continue
            entry = table.loc[algorithm]
            rate = 100.0 * entry["successes"] / entry["runs"] if entry["runs"] else math.nan
            row.append(
                f"{int(entry['successes'])}/{int(entry['runs'])} ({rate:.0f}%, "
                f"[{entry['success_low']:.2f}, {entry['success_high']:.2f}]) #{int(entry['rank'])}"
            )
        rows.append(row)
    return rows


def _pooled_success(summary: pd.DataFrame, order: list[str]) -> pd.DataFrame:
    """Per method, one column per problem pooled over the maps ("all N maps, problem"), where it has several
    maps (under several kernels, per problem and kernel); empty otherwise."""
    maps = summary["map"].astype(str).unique()
    if len(maps) < 2:
        return pd.DataFrame(index=order)
    keys = ["problem"] + (["kernel"] if "kernel" in summary else [])
    columns = {}
    for key, part in summary.groupby(keys, sort=False):
        key = key if isinstance(key, tuple) else (key,)
        if part["map"].nunique() < 2:
            continue  # one map: its own column says it
        title = ", ".join([f"all {part['map'].nunique()} maps", *map(str, key)])
        totals = part.groupby("algorithm")[["successes", "runs"]].sum()
        column = {}
        for algorithm in order:
            if algorithm not in totals.index:
                column[algorithm] = "-"
                continue
            k, n = (int(value) for value in totals.loc[algorithm])
            low, high = wilson_interval(k, n)
            column[algorithm] = f"{k}/{n} ({100.0 * k / n:.0f}%, [{low:.2f}, {high:.2f}])"
        columns[title] = column
    return pd.DataFrame(columns).reindex(order)


def _with_pooled_times(times: pd.DataFrame) -> pd.DataFrame:
    """fixed_times.csv's rows with, for several maps, rows pooled over the maps per (problem, algorithm, t) first
    (map "all N maps": the counts summed; bounds from the sums)."""
    maps = times["map"].astype(str).unique()
    if len(maps) < 2:
        return times
    counts = ["runs", "successes", "stopped", "censored", "running"]
    pooled = times.groupby(["problem", "algorithm", "t_s"], sort=False)[counts].sum().reset_index()
    pooled["map"] = f"all {len(maps)} maps"
    pooled["success_low"] = pooled["successes"] / pooled["runs"]
    pooled["success_high"] = (pooled["successes"] + pooled["censored"]) / pooled["runs"]
    return pd.concat([pooled, times], ignore_index=True)


def _time_rows(times: pd.DataFrame, order: list[str], unit: str) -> list[list[str]]:
    rows = []
    for (map_name, problem, t), group in times.groupby(["map", "problem", "t_s"], sort=False):
        entries = group.set_index("algorithm")
        row = [f"{map_name} {problem}, {t:g} {unit}"]
        for algorithm in order:
            if algorithm not in entries.index:
                row.append("-")
                continue
            entry = entries.loc[algorithm]
            text = f"{100.0 * entry['success_low']:.0f}%"
            if entry["censored"]:
                text += f" ({100.0 * entry['success_low']:.0f}-{100.0 * entry['success_high']:.0f}%)"
            row.append(text)
        rows.append(row)
    return rows


def _has_time_budget(runs: pd.DataFrame) -> bool:
    return "time_budget_s" in runs and bool(runs["time_budget_s"].astype(float).notna().any())


RANKED_BY = {
    "evaluations": "success at the run's end, then the ERT in evaluations",
    "time": "success within the time budget, then the ERT in CPU seconds",
}


def _success_note(summary: pd.DataFrame) -> str:
    kinds = sorted(set(summary.get("ranked_by", pd.Series(dtype=str)).dropna().astype(str)))
    how = " or ".join(RANKED_BY.get(kind, kind) for kind in kinds) or RANKED_BY["evaluations"]
    return (
        "Success k of n runs (a failed run is unsuccessful), the rate, its Wilson 95% interval and the method's rank"
        f" within the cell (summary.csv: {how}). Methods in the order of their mean rank over the cells they ran"
        " in; '-': no runs there."
    )


def _time_note(unit: str) -> str:
    return (
        f"The share of the runs that reached the success target within t CPU {unit} of search (fixed_times.csv);"
        " where runs were cut by the grid's limit before t, the bounds follow in brackets (every censored run"
        " failed, every one succeeded). The t's end at the cell's time budget."
    )


def _table(headers: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(headers) + " |", "|---|" + "---:|" * (len(headers) - 1)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return [*lines, ""]
