"""Two methods side by side per (map, problem): a re-implementation against the library it is held to.

For each cell both methods ran in: success k/n with its Wilson interval, the median final translation error
(m) and the median search CPU (s) of the ok runs, and Fisher's exact test of the two success rates: a
difference with p < 0.05 is more than the seed (and instance) noise of these runs and is marked `differs`.
"""

from __future__ import annotations

import math

import pandas as pd

from slambench.analysis.load import CELL
from slambench.analysis.stats import fisher_p
from slambench.errors import ResultsError

DIFFERENCE_LEVEL = 0.05
HEADERS = ["map", "problem", "{a}: success", "{b}: success", "Fisher p", "{a}: transl. (m)", "{b}: transl. (m)"]
HEADERS += ["{a}: CPU (s)", "{b}: CPU (s)"]


def parse_pair(text: str) -> tuple[str, str]:
    """`OURS,THEIRS` -> (ours, theirs); refused in one line otherwise."""
    names = [name.strip() for name in text.split(",")]
    if len(names) != 2 or not all(names) or names[0] == names[1]:
        raise ResultsError(f"--side-by-side takes two different labels as OURS,THEIRS, got {text!r}")
    return names[0], names[1]


def side_by_side_rows(summary: pd.DataFrame, ours: str, theirs: str) -> list[dict[str, object]]:
    """One row per (map, problem) where both labels have runs, in the summary's order."""
    labels = set(summary["algorithm"])
    missing = [label for label in (ours, theirs) if label not in labels]
    if missing:
        raise ResultsError(f"--side-by-side: no runs of {', '.join(missing)} in this folder; labels: {sorted(labels)}")
    rows = []
    for (map_name, problem), cell in summary.groupby(CELL, sort=False):
        by_label = cell.set_index("algorithm")
        if ours not in by_label.index or theirs not in by_label.index:
            continue
        a, b = by_label.loc[ours], by_label.loc[theirs]
        p = fisher_p(int(a["successes"]), int(a["runs"]), int(b["successes"]), int(b["runs"]))
        rows.append({"map": map_name, "problem": problem, "ours": a, "theirs": b, "p": p})
    return rows


def _success(row: pd.Series) -> str:
    return f"{int(row['successes'])}/{int(row['runs'])} ({row['success_low']:.2f}-{row['success_high']:.2f})"


def _number(value: float) -> str:
    return "-" if value is None or not math.isfinite(float(value)) else f"{float(value):.3g}"


def side_by_side_markdown(summary: pd.DataFrame, ours: str, theirs: str) -> str:
    """The side-by-side table of `ours` against `theirs` as Markdown, with a line saying how it reads."""
    headers = [header.format(a=ours, b=theirs) for header in HEADERS]
    lines = [f"### {ours} against {theirs}", "", "| " + " | ".join(headers) + " |"]
    lines.append("|" + "---|" * 2 + "---:|" * (len(headers) - 2))
    for row in side_by_side_rows(summary, ours, theirs):
        a, b = row["ours"], row["theirs"]
        verdict = f"{row['p']:.2g}" + (" differs" if row["p"] < DIFFERENCE_LEVEL else "")
        cells = [row["map"], row["problem"], _success(a), _success(b), verdict]
        cells += [_number(a["translation_error_median_m"]), _number(b["translation_error_median_m"])]
        cells += [_number(a["cpu_median_s"]), _number(b["cpu_median_s"])]
        lines.append("| " + " | ".join(str(cell) for cell in cells) + " |")
    lines += [
        "",
        f"Success k/n (Wilson 95%); Fisher's exact test of the two rates (`differs`: p < {DIFFERENCE_LEVEL});"
        " median final translation error and search CPU over the ok runs.",
    ]
    return "\n".join(lines) + "\n"
