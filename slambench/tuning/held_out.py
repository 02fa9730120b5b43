"""The held-out verdict: a tuned method against its defaults on the test instances, with the report's tests.

The test grid (the tuning file's `test:`) runs the method's entry as written (its label) and the tuned entry
(label LABEL-tuned) into `OUT/LABEL/test-<digest>/`, a results folder named by the tuned parameters, so that a new
tuning never mixes with an old one's runs; `slambench report` reads it like any folder. When tuning kept the
defaults the tuned entry is the default one: it is not run twice, and the table says so. Each sampler seed's tuned
entry has its folder (the same folder where two seeds found the same parameters). `held_out.md` in OUT gathers every
tuned method's rows, for each sampler seed: per (map, problem), and pooled over the maps per problem (and over the
maps the training never saw, where some test maps were also training maps: a claim about other buildings rests on
those), the two success rates and the difference at the instance level (seeds nested in instances:
analysis.paired) with its interval, sign-flip test and Holm correction over the table; then the tuned methods
against each other (each one's chosen entry: the probability of first place, bootstrapped over instances). ERT
counts a run as successful by the same criterion as the success rate (its final pose:
analysis.targets.final_success_hits).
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


def held_out_rows(label: str, folder: Path, improved: bool, seen_maps: frozenset[str] = frozenset()) -> list[dict]:
    """Per (map, problem) of a method's test folder, and pooled over its maps per problem when it has several
    (over the unseen ones apart when some were seen: `seen_maps`, the test maps that training also drew from):
    default and tuned success (runs and instances), the paired difference at the instance level with its interval
    and sign-flip p (analysis.paired), and the two ERTs (per map only; by final success)."""
    from slambench.analysis.load import load_results
    from slambench.analysis.tables import folder_success
    from slambench.analysis.targets import ert_of, final_success_hits, hitting_times

    target = folder_success(folder)
    runs = load_results(folder, generations=False, success=target).runs
    hits = final_success_hits(hitting_times(runs, (target,)))
    tuned_label = label + "-tuned" if improved else label
    rows = []
    for (map_name, problem), part in runs.groupby(["map", "problem"], sort=False):
        row = _paired_row(label, str(map_name), problem, improved, part, tuned_label)
        cell = hits[(hits["map"] == map_name) & (hits["problem"] == problem)]
        erts = {name: ert_of(cell[cell["algorithm"] == name])[0] for name in (label, tuned_label)}
        row |= {"seen_in_training": str(map_name) in seen_maps}
        rows.append(row | {"default_ert": float(erts[label]), "tuned_ert": float(erts[tuned_label])})
    maps = list(dict.fromkeys(runs["map"].astype(str)))
    pools = [("all", maps)] if len(maps) > 1 else []
    unseen = [name for name in maps if name not in seen_maps]
    if seen_maps & set(maps) and len(unseen) > 1:
        pools.append(("unseen", unseen))
    for kind, names in reversed(pools):
        for problem in reversed(list(dict.fromkeys(runs["problem"]))):
            part = runs[(runs["problem"] == problem) & runs["map"].astype(str).isin(names)]
            title = f"all {len(names)} maps" if kind == "all" else f"the {len(names)} maps not trained on"
            row = _paired_row(label, title, problem, improved, part, tuned_label)
            rows.insert(0, row | {"seen_in_training": kind == "all" and bool(seen_maps & set(names)),
                                  "default_ert": math.nan, "tuned_ert": math.nan})  # fmt: skip
    return rows


def _paired_row(label: str, map_name: str, problem: str, improved: bool, runs: pd.DataFrame, tuned: str) -> dict:
    from slambench.analysis.load import run_succeeded
    from slambench.analysis.paired import instance_rates, paired_difference

    default_rates, tuned_rates = instance_rates(runs, label), instance_rates(runs, tuned)
    paired = paired_difference(tuned_rates, default_rates)

    def count(name: str) -> tuple[int, int]:
        own = runs[runs["algorithm"] == name]
        return int(run_succeeded(own).sum()), len(own)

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


def write_held_out(
    out: Path, folders: dict[str, list[tuple[int, Path, bool, bool]]], seen_maps: frozenset[str] = frozenset()
) -> pd.DataFrame:
    """held_out.md and held_out.csv in `out`, over every tuned method (label -> [(sampler seed, test folder,
    improved, chosen)]); `seen_maps`: the test maps the training also drew instances from.

    The family: every row of the table whose entry was tuned (each seed, map and problem, and the pooled rows); its
    sign-flip p-values are Holm-corrected over the whole family (`holm_p`), and `differs` says holm_p < 0.05."""
    from slambench.analysis.stats import holm

    rows = [
        row | {"sampler_seed": seed, "chosen": chosen}
        for label, seeds in folders.items()
        for seed, folder, improved, chosen in seeds
        for row in held_out_rows(label, folder, improved, seen_maps)
    ]
    table = pd.DataFrame(rows)
    if not table.empty:
        family = table["tuned"].astype(bool) & table["paired_p"].notna()
        table["holm_p"] = math.nan
        table.loc[family, "holm_p"] = holm(table.loc[family, "paired_p"].to_numpy(dtype=float))
    lines = [
        "| method | sampler seed | map | problem | default: success | tuned: success "
        "| tuned - default, per instance (95% CI) | sign-flip p | Holm p | default: ERT | tuned: ERT |",
        "|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|",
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
        several = len(folders[row["algorithm"]]) > 1
        seed = f"{row['sampler_seed']}" + (" (chosen)" if row["chosen"] and several else "")
        place = row["map"] + (" (trained on)" if row.get("seen_in_training") else "")
        lines.append(
            f"| {row['algorithm']} | {seed} | {place} | {row['problem']} | {default} | {tuned} | {change} | {p} "
            f"| {holm_p} | {_number(row['default_ert'])} | {tuned_ert} |"
        )
    lines += [
        "",
        "Held-out instances (the tuning file's `test:`); success k/n runs. The unit of every test is the instance: "
        "each instance's success rate over its seeds, tuned minus default, averaged over the instances (pts: "
        "percentage points), with its 95% percentile bootstrap interval over instances and a two-sided sign-flip "
        "permutation test (analysis.paired); Holm-corrected over every comparison of this table (`differs`: Holm "
        "p < 0.05). ERT to the success target in evaluations, a run successful by its final pose as in the success "
        "column (inf: no success). One study per sampler seed, each with its own tuned entry (OUT/LABEL/seed-S/"
        f"{TUNED_FILE}); the chosen one, by training score, is OUT/LABEL/{TUNED_FILE}. `(trained on)`: a map the "
        "training instances were also drawn from (its test instances are others, kept apart by min_separation_m).",
        "",
    ]
    lines += _first_place_lines(folders)
    write_text_atomically(out / HELD_OUT_FILE, "\n".join(lines) + "\n")
    write_text_atomically(out / HELD_OUT_CSV, table.to_csv(index=False))
    return table


def _first_place_lines(folders: dict[str, list[tuple[int, Path, bool, bool]]]) -> list[str]:
    """Tuned against tuned: per problem, on the instances every tuned method ran, each one's bootstrap
    probability of the highest mean success rate (analysis.paired.rank_probabilities), each method by its chosen
    entry."""
    from slambench.analysis.load import load_results
    from slambench.analysis.paired import instance_rates, rank_probabilities

    if len(folders) < 2:
        return []
    columns: dict[str, dict[str, pd.Series]] = {}
    chosen = {label: next((item for item in seeds if item[3]), seeds[0]) for label, seeds in folders.items()}
    for label, (_, folder, improved, _) in chosen.items():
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
