"""The held-out verdict: a tuned method against its defaults on the test instances, with the report's tests.

The test grid (the tuning file's `test:`) runs the method's entry as written (its label) and the tuned entry
(label LABEL-tuned) into `OUT/LABEL/test-<digest>/`, a results folder named by the tuned parameters, so that a new
tuning never mixes with an old one's runs; `slambench report` reads it like any folder. When tuning kept the
defaults the tuned entry is the default one: it is not run twice, and the table says so. `held_out.md` in OUT
gathers every tuned method's rows: per (map, problem) the two success rates, Fisher's exact test and the two ERTs,
and, when the test grid has several maps, the counts pooled over them per problem.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from slambench.engine.grid import AlgorithmEntry
from slambench.engine.runner import run_grid
from slambench.errors import SlambenchError
from slambench.store.atomic import write_text_atomically
from slambench.tuning.study import TUNED_FILE, MethodTuning, TuningOutcome, params_digest

HELD_OUT_FILE = "held_out.md"
HELD_OUT_CSV = "held_out.csv"


def test_folder(tuning: MethodTuning, outcome: TuningOutcome) -> Path:
    return tuning.folder / f"test-{params_digest(outcome.tuned_params)}"


def run_held_out(tuning: MethodTuning, outcome: TuningOutcome) -> Path:
    """Run the default and tuned entries on the test grid; return its results folder (reported)."""
    from slambench.report.summary import report_folder

    entries = [tuning.entry]
    tuned = AlgorithmEntry.model_validate(tuning.tuned_entry(outcome))
    if outcome.improved:
        entries.append(tuned)
    grid = tuning.plan.test.model_copy(
        update={"name": f"{tuning.plan.name}-{tuning.label}-test", "algorithms": entries}
    )
    folder = test_folder(tuning, outcome)
    result = run_grid(grid, folder, workers=tuning.workers, scheduler=tuning.scheduler)
    if result.lost:
        raise SlambenchError(f"{folder}: {len(result.lost)} runs did not finish ({result.lost_reason})")
    pairs = [(tuned.label, tuning.label)] if outcome.improved else []
    report_folder(folder, "md", pairs)
    return folder


def held_out_rows(label: str, folder: Path, improved: bool) -> list[dict]:
    """Per (map, problem) of a method's test folder: default and tuned success, Fisher's p, the two ERTs."""
    from slambench.analysis.stats import fisher_p
    from slambench.analysis.tables import build_report

    summary = build_report(folder).summary
    rows = []
    for (map_name, problem), cell in summary.groupby(["map", "problem"], sort=False):
        by_label = cell.set_index("algorithm")
        default = by_label.loc[label]
        tuned = by_label.loc[label + "-tuned"] if improved else default
        p = fisher_p(int(tuned["successes"]), int(tuned["runs"]), int(default["successes"]), int(default["runs"]))
        rows.append(
            {
                "algorithm": label, "map": map_name, "problem": problem, "tuned": improved,
                "default_successes": int(default["successes"]), "default_runs": int(default["runs"]),
                "tuned_successes": int(tuned["successes"]), "tuned_runs": int(tuned["runs"]),
                "fisher_p": p if improved else math.nan, "default_ert": float(default["ert"]),
                "tuned_ert": float(tuned["ert"]),
            }
        )  # fmt: skip
    return rows


def write_held_out(out: Path, folders: dict[str, tuple[Path, bool]]) -> pd.DataFrame:
    """held_out.md and held_out.csv in `out`, over every tuned method (label -> (test folder, improved))."""
    rows = []
    for label, (folder, improved) in folders.items():
        cells = held_out_rows(label, folder, improved)
        rows += _pooled(cells) + cells if len({row["map"] for row in cells}) > 1 else cells
    table = pd.DataFrame(rows)
    lines = [
        "| method | map | problem | default: success | tuned: success | Fisher p | default: ERT | tuned: ERT |",
        "|---|---|---|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        tuned = f"{row['tuned_successes']}/{row['tuned_runs']}" if row["tuned"] else "(defaults kept)"
        p = f"{row['fisher_p']:.2g}" + (" differs" if row["fisher_p"] < 0.05 else "") if row["tuned"] else "-"
        lines.append(
            f"| {row['algorithm']} | {row['map']} | {row['problem']} | {row['default_successes']}/{row['default_runs']}"
            f" | {tuned} | {p} | {_number(row['default_ert'])} | {_number(row['tuned_ert']) if row['tuned'] else '-'} |"
        )
    lines += [
        "",
        "Held-out instances (the tuning file's `test:`); success k/n; Fisher's exact test of the two rates (`differs`:"
        " p < 0.05); ERT to the success target in evaluations (inf: no success). Each method's entry: "
        f"OUT/LABEL/{TUNED_FILE}.",
    ]
    write_text_atomically(out / HELD_OUT_FILE, "\n".join(lines) + "\n")
    write_text_atomically(out / HELD_OUT_CSV, table.to_csv(index=False))
    return table


def _pooled(cells: list[dict]) -> list[dict]:
    """One row per problem over every map of a method's test grid: the summed counts and their Fisher test (ERTs
    are per cell: pooled rows leave them out)."""
    from slambench.analysis.stats import fisher_p

    rows = []
    for problem in dict.fromkeys(row["problem"] for row in cells):
        part = [row for row in cells if row["problem"] == problem]
        sums = {key: sum(row[key] for row in part) for key in ("default_successes", "default_runs", "tuned_successes",
                                                                "tuned_runs")}  # fmt: skip
        improved = part[0]["tuned"]
        p = fisher_p(sums["tuned_successes"], sums["tuned_runs"], sums["default_successes"], sums["default_runs"])
        rows.append(
            {"algorithm": part[0]["algorithm"], "map": f"all {len(part)} maps", "problem": problem, "tuned": improved,
             **sums, "fisher_p": p if improved else math.nan, "default_ert": math.nan, "tuned_ert": math.nan}
        )  # fmt: skip
    return rows


def _number(value: float) -> str:
    if math.isnan(value):
        return "-"
    return "inf" if not math.isfinite(value) else f"{value:.4g}"
