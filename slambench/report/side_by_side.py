"""Two methods side by side per cell: a re-implementation against the library it is held to, judged by instance.

For each (map, problem) cell both methods ran in: success k/n of the runs with its Wilson interval, then the
verdict at the instance level (analysis.paired): each instance's success rate over its seeds, the mean over the
instances both ran of OURS's rate minus THEIRS's (in points, with its 95% bootstrap interval over instances), the
two-sided sign-flip test of it, and the same p Holm-corrected over every row of the file (every cell of every
pair asked for in one report call: the family the file states). A row whose Holm p is below 0.05 is marked
`differs`. Then the median final translation error (m) and the median search CPU (s) of the ok runs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pandas as pd

from slambench.analysis.load import CELL, run_succeeded
from slambench.analysis.paired import instance_rates, paired_difference
from slambench.analysis.stats import holm, wilson_interval
from slambench.errors import ResultsError

DIFFERENCE_LEVEL = 0.05
HEADERS = ["map", "problem", "instances", "{a}: success", "{b}: success", "{a} - {b} (points)", "sign-flip p"]
HEADERS += ["Holm p", "{a}: transl. (m)", "{b}: transl. (m)", "{a}: CPU (s)", "{b}: CPU (s)"]


def parse_pair(text: str) -> tuple[str, str]:
    """`OURS,THEIRS` -> (ours, theirs); refused in one line otherwise."""
    names = [name.strip() for name in text.split(",")]
    if len(names) != 2 or not all(names) or names[0] == names[1]:
        raise ResultsError(f"--side-by-side takes two different labels as OURS,THEIRS, got {text!r}")
    return names[0], names[1]


def side_by_side_rows(runs: pd.DataFrame, pairs: Sequence[tuple[str, str]]) -> list[dict[str, object]]:
    """One row per (pair, map, problem) where both labels have runs, pairs in their order and cells in the runs'
    order; `holm` is the row's p corrected over all rows."""
    labels = set(runs["algorithm"])
    rows: list[dict[str, object]] = []
    for ours, theirs in pairs:
        missing = [label for label in (ours, theirs) if label not in labels]
        if missing:
            raise ResultsError(
                f"--side-by-side: no runs of {', '.join(missing)} in this folder; labels: {sorted(labels)}"
            )
        for (map_name, problem), cell in runs.groupby(CELL, sort=False):
            present = set(cell["algorithm"])
            if ours not in present or theirs not in present:
                continue
            a, b = (cell[cell["algorithm"] == label] for label in (ours, theirs))
            paired = paired_difference(instance_rates(cell, ours), instance_rates(cell, theirs))
            rows.append({"pair": (ours, theirs), "map": map_name, "problem": problem, "ours": _outcome(a),
                         "theirs": _outcome(b), "paired": paired})  # fmt: skip
    adjusted = holm(np.array([row["paired"].p for row in rows], dtype=float))
    for row, p in zip(rows, adjusted, strict=True):
        row["holm"] = float(p)
    return rows


def _outcome(runs: pd.DataFrame) -> dict[str, float]:
    """Success k/n of all runs (a failed run is unsuccessful), and the medians over the ok ones."""
    ok = runs[runs["status"] == "ok"]
    successes = int(run_succeeded(runs).sum())
    low, high = wilson_interval(successes, len(runs))
    return {"successes": successes, "runs": len(runs), "low": low, "high": high,
            "translation_m": _median(ok, "translation_error_m"), "cpu_s": _median(ok, "cpu_s")}  # fmt: skip


def _median(runs: pd.DataFrame, column: str) -> float:
    values = runs[column].astype(float).dropna() if column in runs else pd.Series(dtype=float)
    return float(values.median()) if len(values) else math.nan


def _success(outcome: dict[str, float]) -> str:
    return f"{outcome['successes']}/{outcome['runs']} ({outcome['low']:.2f}-{outcome['high']:.2f})"


def _number(value: float) -> str:
    return "-" if value is None or not math.isfinite(float(value)) else f"{float(value):.3g}"


def _points(paired) -> str:
    if not paired.instances:
        return "-"
    return f"{100 * paired.difference:+.0f} [{100 * paired.low:+.0f}, {100 * paired.high:+.0f}]"


def side_by_side_markdown(runs: pd.DataFrame, pairs: Sequence[tuple[str, str]]) -> str:
    """Each pair's side-by-side table as Markdown, with the lines saying how they read and what is corrected."""
    rows = side_by_side_rows(runs, pairs)
    lines: list[str] = []
    for ours, theirs in pairs:
        headers = [header.format(a=ours, b=theirs) for header in HEADERS]
        lines += [f"### {ours} against {theirs}", "", "| " + " | ".join(headers) + " |"]
        lines.append("|" + "---|" * 2 + "---:|" * (len(headers) - 2))
        for row in (row for row in rows if row["pair"] == (ours, theirs)):
            a, b, paired = row["ours"], row["theirs"], row["paired"]
            verdict = _number(row["holm"]) + (" differs" if row["holm"] < DIFFERENCE_LEVEL else "")
            cells = [row["map"], row["problem"], paired.instances, _success(a), _success(b), _points(paired)]
            cells += [_number(paired.p), verdict, _number(a["translation_m"]), _number(b["translation_m"])]
            cells += [_number(a["cpu_s"]), _number(b["cpu_s"])]
            lines.append("| " + " | ".join(str(cell) for cell in cells) + " |")
        lines.append("")
    lines += [
        "Success k/n of the runs (Wilson 95%). The difference is judged by instance (seeds nested within it): the"
        " mean over the instances both ran of each one's success rate over its seeds, first minus second, in"
        " points with its 95% bootstrap interval over instances; the two-sided sign-flip test of it; Holm's"
        f" correction over the {len(rows)} rows of this file (`differs`: Holm p < {DIFFERENCE_LEVEL}). Median final"
        " translation error and search CPU over the ok runs.",
    ]
    return "\n".join(lines) + "\n"
