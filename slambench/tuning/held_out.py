"""The held-out verdict: a tuned method against its defaults on the test instances, with the report's tests.

The test grid (the tuning file's `test:`) runs the method's entry as written (its label) and the tuned entry
(label LABEL-tuned) into `OUT/LABEL/test-<digest>/`, a results folder named by the tuned parameters, so that a new
tuning never mixes with an old one's runs; `slambench report` reads it like any folder. When tuning kept the
defaults the tuned entry is the default one: it is not run twice, and the table says so. `held_out.md` in OUT
gathers every tuned method's rows: per (map, problem), and pooled over the maps per problem, the two success
rates and the difference at the instance level (seeds nested in instances: analysis.paired) with its interval,
sign-flip test and Holm correction over the table; then the tuned methods against each other (the probability of
first place, bootstrapped over instances).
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
    """Per (map, problem) of a method's test folder, and pooled over its maps per problem when it has several:
    default and tuned success (runs and instances), the paired difference at the instance level with its interval
    and sign-flip p (analysis.paired), and the two ERTs (per map only)."""
    from slambench.analysis.load import load_results
    from slambench.analysis.tables import build_report

    summary = build_report(folder).summary
    runs = load_results(folder, generations=False).runs
    tuned_label = label + "-tuned" if improved else label
    rows = []
    for (map_name, problem), cell in summary.groupby(["map", "problem"], sort=False):
        by_label = cell.set_index("algorithm")
        part = runs[(runs["map"] == map_name) & (runs["problem"] == problem)]
        row = _paired_row(label, str(map_name), problem, improved, part, tuned_label)
        row |= {"default_ert": float(by_label.loc[label, "ert"]), "tuned_ert": float(by_label.loc[tuned_label, "ert"])}
        rows.append(row)
    if len(set(summary["map"])) > 1:
        for problem in dict.fromkeys(summary["problem"]):
            part = runs[runs["problem"] == problem]
            maps = part["map"].nunique()
            row = _paired_row(label, f"all {maps} maps", problem, improved, part, tuned_label)
            rows.insert(0, row | {"default_ert": math.nan, "tuned_ert": math.nan})
    return rows


def _paired_row(label: str, map_name: str, problem: str, improved: bool, runs: pd.DataFrame, tuned: str) -> dict:
    from slambench.analysis.paired import instance_rates, paired_difference

    default_rates, tuned_rates = instance_rates(runs, label), instance_rates(runs, tuned)
    paired = paired_difference(tuned_rates, default_rates)

    def count(name: str) -> tuple[int, int]:
        own = runs[runs["algorithm"] == name]
        return int(((own["status"] == "ok") & own["success"].fillna(False).astype(bool)).sum()), len(own)

    (default_successes, default_runs), (tuned_successes, tuned_runs) = count(label), count(tuned)
    return {
        "algorithm": label, "map": map_name, "problem": problem, "tuned": improved,
        "default_successes": default_successes, "default_runs": default_runs,
        "tuned_successes": tuned_successes, "tuned_runs": tuned_runs, "instances": paired.instances,
        "difference": paired.difference if improved else math.nan,
        "difference_low": paired.low if improved else math.nan,
        "difference_high": paired.high if improved else math.nan,
        "paired_p": paired.p if improved else math.nan,
    }  # fmt: skip


def write_held_out(out: Path, folders: dict[str, tuple[Path, bool]]) -> pd.DataFrame:
    """held_out.md and held_out.csv in `out`, over every tuned method (label -> (test folder, improved)).

    The family: every row of the table whose method was tuned (each map and problem, and the pooled rows); its
    sign-flip p-values are Holm-corrected over the whole family (`holm_p`), and `differs` says holm_p < 0.05."""
    from slambench.analysis.stats import holm

    rows = [row for label, (folder, improved) in folders.items() for row in held_out_rows(label, folder, improved)]
    table = pd.DataFrame(rows)
    if not table.empty:
        family = table["tuned"].astype(bool) & table["paired_p"].notna()
        table["holm_p"] = math.nan
        table.loc[family, "holm_p"] = holm(table.loc[family, "paired_p"].to_numpy(dtype=float))
    lines = [
        "| method | map | problem | default: success | tuned: success | tuned - default, per instance (95% CI) "
        "| sign-flip p | Holm p | default: ERT | tuned: ERT |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in table.to_dict("records"):
        default = f"{row['default_successes']}/{row['default_runs']}"
        if row["tuned"]:
            tuned = f"{row['tuned_successes']}/{row['tuned_runs']}"
            change = (
                f"{100 * row['difference']:+.0f} pts ({100 * row['difference_low']:+.0f} to "
                f"{100 * row['difference_high']:+.0f}), {row['instances']} instances"
            )
            p = f"{row['paired_p']:.2g}"
            holm_p = f"{row['holm_p']:.2g}" + (" differs" if row["holm_p"] < 0.05 else "")
        else:
            tuned, change, p, holm_p = "(defaults kept)", "-", "-", "-"
        tuned_ert = _number(row["tuned_ert"]) if row["tuned"] else "-"
        lines.append(
            f"| {row['algorithm']} | {row['map']} | {row['problem']} | {default} | {tuned} | {change} | {p} "
            f"| {holm_p} | {_number(row['default_ert'])} | {tuned_ert} |"
        )
    lines += [
        "",
        "Held-out instances (the tuning file's `test:`); success k/n runs. The unit of every test is the instance: "
        "each instance's success rate over its seeds, tuned minus default, averaged over the instances (pts: "
        "percentage points), with its 95% percentile bootstrap interval over instances and a two-sided sign-flip "
        "permutation test (analysis.paired); Holm-corrected over every comparison of this table (`differs`: Holm "
        "p < 0.05). ERT to the success target in evaluations (inf: no success). Each method's entry: "
        f"OUT/LABEL/{TUNED_FILE}.",
        "",
    ]
    lines += _first_place_lines(folders)
    write_text_atomically(out / HELD_OUT_FILE, "\n".join(lines) + "\n")
    write_text_atomically(out / HELD_OUT_CSV, table.to_csv(index=False))
    return table


def _first_place_lines(folders: dict[str, tuple[Path, bool]]) -> list[str]:
    """Tuned against tuned: per problem, on the instances every tuned method ran, each one's bootstrap
    probability of the highest mean success rate (analysis.paired.rank_probabilities)."""
    from slambench.analysis.load import load_results
    from slambench.analysis.paired import instance_rates, rank_probabilities

    if len(folders) < 2:
        return []
    columns: dict[str, dict[str, pd.Series]] = {}
    for label, (folder, improved) in folders.items():
        runs = load_results(folder, generations=False).runs
        for problem, part in runs.groupby("problem", sort=False):
            columns.setdefault(str(problem), {})[label] = instance_rates(part, label + "-tuned" if improved else label)
    lines = [
        "Tuned against tuned (each method's tuned entry, or its defaults where they were kept): the probability, "
        "bootstrapped over the instances all of them ran, that each has the highest mean success rate.",
        "",
        "| problem | instances | " + " | ".join(folders) + " |",
        "|---|---:|" + "---:|" * len(folders),
    ]
    for problem, by_label in columns.items():
        rates = pd.DataFrame(by_label).dropna()
        shares = rank_probabilities(rates)
        lines.append(
            f"| {problem} | {len(rates)} | "
            + " | ".join(f"{shares.get(label, math.nan):.2f}" for label in folders)
            + " |"
        )
    return lines + [""]


def _number(value: float) -> str:
    if math.isnan(value):
        return "-"
    return "inf" if not math.isfinite(value) else f"{value:.4g}"
