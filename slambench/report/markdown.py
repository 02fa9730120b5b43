"""The report as Markdown: notes, the ranking, pairwise tests, ERT and fixed-budget matrices, the final-E table and
per-instance outcomes, per (map, problem) cell. The HTML page (report.html_page) reuses the same rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from slambench.analysis.load import CELL
from slambench.analysis.machines import machines_markdown
from slambench.analysis.ranking import OUTCOME_COLUMNS
from slambench.analysis.tables import Report
from slambench.errors import ResultsError
from slambench.report.ceiling_tables import CEILING_HEADERS, CEILING_NOTES, REACH_HEADERS, ceiling_rows, reach_rows
from slambench.report.provenance import provenance_lines
from slambench.store.folder import ResultsFolder

MARKDOWN_NOTES = """\
Columns of the final E tables (statistics over the ok runs; failed runs are counted, never averaged):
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


def _success_thresholds(folder: Path) -> str:
    """The thresholds the runs were judged by, as the stored grid says (the success column is the truth; this
    only words the header, so an unreadable grid file falls back to the defaults' wording)."""
    try:
        success = (ResultsFolder(folder).read_grid() or {})["success"]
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


# ------------------------------------------------------------------------------------------------ Markdown

BENCHMARK_NOTES = """\
How to read the tables:
- Every stored run counts: a failed run (a timeout included) is an unsuccessful run in the ranking, the ERT,
  the fixed budgets and the pairwise tests; only the final E tables are over the ok runs.
- **rank**: within the (map, problem) cell, by success rate (highest first), then by ERT to the success
  target (lowest first). Algorithms with the same success rate and the same ERT share a rank (competition
  ranking: 1 2 2 4) and are listed by label. **success**: runs whose final pose is within {success} of the
  ground truth, out of all runs (ok and **failed**), with a Wilson 95% interval.
- **ERT**: expected running time to the success target, COCO's definition with simulated restarts: the
  evaluations of all runs, each counted up to its first hit or its end (a failed run: the evaluations it
  reports, else the cell's budget), divided by the number of hits (inf: no run hit it), pooled over instances
  and seeds. Its 95% interval: with hits, the percentile bootstrap over runs; without a hit, from the Wilson
  upper bound p_u of the hit rate (0 of n): [mean evaluations spent x (1 - p_u) / p_u, inf]; "one run" where
  a single run gives no interval. A run hits a target at the cumulative evaluations of the first generation
  whose best-so-far pose meets it, so a run that met the target and later moved away counts as a hit here but
  not as a final success: **hit, then left** counts those runs.
- The intervals and tests treat the runs of a cell (instances x seeds) as independent samples: they describe
  the seed-to-seed variation on these instances, not how a method would do on other instances (the
  per-instance tables show how much the instances differ).
- **ERT (CPU s)**: the same ERT on the CPU seconds of the search (its setup not counted) in place of
  evaluations; **CPU s to success**: the median CPU seconds at which the runs that hit the success target hit
  it. **CPU**, **setup CPU**: median CPU seconds of the search and of the method's setup (its per-map
  precomputation: grids, trees, features; not in cpu_s, nor in any time budget). Blank for runs stored before
  CPU time was recorded.
- **outcomes**: where the certified optimum E* of the instance is known, solved / optimum-elsewhere (reached E*
  within 1%, but E*'s pose is not at the truth: the objective is ambiguous there) / not-converged, out of the
  ok runs with a known outcome.
- **transl.**, **rot.** of the successful runs: their median final translation (m) and rotation (deg) errors.
  **evals**, **time**: median evaluations of E and median wall time (s) per ok run.
- **Pairwise tests**, over all pairs of the cell: Fisher's exact test of the success counts, and the log-rank
  test (scipy.stats.logrank) of the hitting times of the success target, where a run without a hit (stopped
  early, failed or out of budget) is censored at the cell's budget: it has not hit within it. Each family is
  Holm-corrected over the cell's pairs. p = 1 where the hits leave nothing to tell apart (for example every
  run of both hit at the same evaluation count); a blank log-rank p: no run of either hit the target. The
  direction: **ERT ratio** (ERT of the first over the second) and which of the two is **faster** to the target.
- **ERT per target**: pose targets (translation, rotation) and, where E* is known, E targets
  E <= E* (1 + eps). The stored best-so-far E is under the run's objective ({objective}); E* is the exact E,
  so under the field objective the comparison is as good as the field's approximation of E.
- **Fixed budgets**: success rate (out of all runs) and median translation error of the best-so-far pose after
  that many evaluations (a run that ended earlier keeps its final pose); **full** is the most evaluations a run
  of the cell spent, that is every run's final pose.
"""

RANKING_COLUMNS = (  # header, column, format
    ("rank", "rank", "d"),
    ("algorithm", "algorithm", "s"),
    ("success", "success_text", "s"),
    ("failed", "runs_failed", "d"),
    ("95% CI", "success_ci", "s"),
    ("ERT (evals)", "ert", ".0f"),
    ("ERT 95% CI", "ert_ci", "s"),
    ("hit, then left", "hit_then_left", "d"),
    ("ERT (CPU s)", "ert_s", ".3g"),
    ("CPU s to success (median)", "success_median_s", ".3g"),
    ("outcomes: solved / elsewhere / not conv.", "outcomes", "s"),
    ("transl. of successes (m)", "success_translation_median_m", ".3g"),
    ("rot. of successes (deg)", "success_rotation_median_deg", ".3g"),
    ("evals", "evaluations_median", ".0f"),
    ("time (s)", "elapsed_median_s", ".3g"),
    ("CPU (s)", "cpu_median_s", ".3g"),
    ("setup CPU (s)", "setup_median_s", ".3g"),
)


def ranking_headers(reference_seconds: bool) -> list[str]:
    """The ranking table's headers; CPU seconds say their unit (reference seconds under --per-reference-second)."""
    headers = [header for header, _, _ in RANKING_COLUMNS]
    if not reference_seconds:
        return headers
    return [header.replace("CPU s", "CPU ref. s").replace("CPU (s)", "CPU (ref. s)") for header in headers]


def ranking_title(cell: pd.DataFrame) -> str:
    """What the cell is ranked by: success within the time budget then ERT in seconds for a time-first cell
    (analysis.ranking), success then ERT in evaluations otherwise."""
    if "ranked_by" in cell.columns and (cell["ranked_by"] == "time").all():
        return "Ranking: success within the time budget, then ERT (CPU s) to it"
    return "Ranking: success, then ERT to the success target"


def ranking_rows(cell: pd.DataFrame) -> list[list[str]]:
    """The formatted cells of a ranking table (shared by Markdown and HTML)."""
    rows = []
    for _, row in cell.iterrows():
        values = row.to_dict() | {
            "success_text": f"{row['successes']}/{row['runs']}",
            "success_ci": _interval(row["success_low"], row["success_high"], ".2f"),
            "ert_ci": "one run" if row["ert_runs"] == 1 else _interval(row["ert_low"], row["ert_high"], ".0f"),
            "outcomes": (
                " / ".join(str(row[column]) for column in OUTCOME_COLUMNS.values()) + f" of {row['outcome_known']}"
                if row["outcome_known"] else "unknown"
            ),
        }  # fmt: skip
        rows.append([_format(values[column], spec) for _, column, spec in RANKING_COLUMNS])
    return rows


def pairwise_rows(cell: pd.DataFrame) -> list[list[str]]:
    return [
        [
            f"{row['algorithm_a']} vs {row['algorithm_b']}",
            f"{row['success_a']} vs {row['success_b']}",
            _format(row["p_success_holm"], ".2g"),
            _format(row["p_hitting_holm"], ".2g"),
            _format(row["ert_ratio"], ".3g"),
            row["faster"],
        ]  # fmt: skip
        for _, row in cell.iterrows()
    ]


PAIRWISE_HEADERS = (
    "pair", "successes", "p success (Fisher, Holm)", "p hitting time (log-rank, Holm)", "ERT ratio", "faster",
)  # fmt: skip


def ert_matrix(report: Report, map_name: str, problem: str, order: list[str]) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the cell's ERT per target: "ERT (hits/runs)" per algorithm and target."""
    cell = report.erts[(report.erts["map"] == map_name) & (report.erts["problem"] == problem)]
    names = [t.name for t in report.targets if t.name in set(cell["target"])]
    rows = []
    for algorithm in order:
        values = cell[cell["algorithm"] == algorithm].set_index("target")
        row = [algorithm]
        for name in names:
            if name in values.index:
                entry = values.loc[name]
                row.append(f"{_format(entry['ert'], '.0f')} ({entry['hits']}/{entry['runs']})")
            else:
                row.append("")
        rows.append(row)
    headers = ["algorithm", *[n + (" (success)" if n == report.success.name else "") for n in names]]
    return headers, rows


def budget_matrix(report: Report, map_name: str, problem: str, order: list[str]) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the cell's fixed-budget values: "rate, median transl." per algorithm and budget."""
    cell = report.budgets[(report.budgets["map"] == map_name) & (report.budgets["problem"] == problem)]
    budgets = list(dict.fromkeys(zip(cell["budget"], cell["evaluations"], strict=True)))
    rows = []
    for algorithm in order:
        values = cell[cell["algorithm"] == algorithm].set_index("budget")
        row = [algorithm]
        for label, _ in budgets:
            if label in values.index:
                entry = values.loc[label]
                row.append(
                    f"{entry['successes']}/{entry['runs']}, {_format(entry['translation_error_median_m'], '.3g')} m"
                )
            else:
                row.append("")
        rows.append(row)
    headers = ["algorithm"] + [f"{label} ({evaluations:.0f} evals)" if label == "full" else f"{label} evals"
                               for label, evaluations in budgets]  # fmt: skip
    return headers, rows


def fixed_time_matrix(
    report: Report, map_name: str, problem: str, order: list[str]
) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the cell's success within fixed CPU times: "k/n, rate" (and the runs censored)."""
    table = report.fixed_times
    cell = table[(table["map"] == map_name) & (table["problem"] == problem)]
    times = sorted(set(cell["t_s"]))
    unit = "ref. s" if report.per_reference_second else "s"
    rows = []
    for algorithm in order:
        values = cell[cell["algorithm"] == algorithm].set_index("t_s")
        row = [algorithm]
        for t in times:
            if t not in values.index:
                row.append("")
                continue
            entry = values.loc[t]
            text = f"{entry['successes']}/{entry['runs']}"
            if entry["censored"]:  # the bounds: every censored run failed, or every one succeeded
                high = _format(100.0 * entry["success_high"], ".0f")
                text += f" ({entry['censored']} censored: {_format(100.0 * entry['success_low'], '.0f')}-{high}%)"
            if entry["running"]:
                text += f", {entry['running']} running"
            row.append(text)
        rows.append(row)
    return ["algorithm"] + [f"within {t:g} {unit}" for t in times], rows


def stop_lines(report: Report, map_name: str, problem: str) -> list[str]:
    """How the cell's runs ended, and the rule each stop gets in the fixed-time table."""
    stops = report.stops[(report.stops["map"] == map_name) & (report.stops["problem"] == problem)]
    totals = stops.drop(columns=["map", "problem", "algorithm"]).sum()
    ended = ", ".join(f"{name} {int(count)}" for name, count in totals.items() if count)
    return [
        f"Runs ended: {ended}. A run without success that ended by its method's rule (finished, stalled) or failed "
        "is a failure at every t; one cut by the grid's limit (budget, generations, time, timeout) before t is "
        "censored at its stop: success within t is then only known to lie between k/n (every censored run would "
        "have failed) and (k + censored)/n; a run still going at t is running. The t's end at the cell's time "
        "budget (beyond it every run is cut). fixed_times.csv counts successes, stopped, censored and running; its "
        "Kaplan-Meier column is given only where no run is censored before t (censoring by a cap or a timeout cuts "
        "the slow runs: informative).",
        "",
    ]


def instance_matrix(report: Report, map_name: str, problem: str, order: list[str]) -> tuple[list[str], list[list[str]]]:
    """Headers and rows of the per-instance success table of a suite: successes/ok runs per algorithm."""
    cell = report.instances[(report.instances["map"] == map_name) & (report.instances["problem"] == problem)]
    rows = []
    for instance, group in cell.groupby("instance", sort=True):
        values = group.set_index("algorithm")
        row = [str(instance), _format(group["degeneracy"].iloc[0], ".3g")]
        row += [f"{values.loc[a, 'successes']}/{values.loc[a, 'runs_ok']}" if a in values.index else "" for a in order]
        rows.append(row)
    return ["instance", "degeneracy", *order], rows


def error_rows(cell: pd.DataFrame, headers: list[str]) -> list[list[str]]:
    rows = []
    for _, row in cell.iterrows():
        cells = [_format(row[MARKDOWN_COLUMNS[header][0]], MARKDOWN_COLUMNS[header][1]) for header in headers]
        if row["a12_magnitude"]:
            cells[headers.index("A12")] += f" ({row['a12_magnitude']})"
        rows.append(cells)
    return rows


def error_headers(errors: pd.DataFrame) -> list[str]:
    return [header for header, (column, _) in MARKDOWN_COLUMNS.items() if column in errors.columns]


def to_markdown(report: Report, comparisons: dict | None = None) -> str:
    """The report as Markdown. `comparisons`: report.comparisons.comparison_figures of the report, whose files
    report.summary wrote under plots/ (linked as images, with the critical difference's ranks as a table)."""
    results, runs = report.results, report.results.runs
    failed = int((runs["status"] != "ok").sum())
    objective = ", ".join(sorted(runs["objective"].dropna().unique()))
    lines = [
        f"# slambench summary: {results.folder.name}",
        "",
        f"{len(runs)} runs ({len(runs) - failed} ok, {failed} failed) in {report.ranking.groupby(CELL).ngroups} "
        f"{cell_names(report)} cells; objective: {objective}; success target: within {report.success.name}.",
        "",
        BENCHMARK_NOTES.format(
            success=f"{report.success.translation_m:g} m and {report.success.rotation_deg:g} degrees",
            objective=objective,
        ),  # fmt: skip
        "The final E tables (the paper's measure) follow each cell's benchmark tables.",
        "",
        MARKDOWN_NOTES.format(thresholds=_success_thresholds(results.folder)),
    ]
    lines += truth_lines(runs)
    lines += provenance_lines(runs, results.folder.name)
    lines += ["## Machines", ""] + machines_markdown(report.machines) + [""]
    if report.per_reference_second:
        lines += [
            "CPU seconds are in reference seconds (`--per-reference-second`): each run's divided by its machine's "
            "calibration, the CPU seconds of the fixed reference workload.",
            "",
        ]
    if report.hits.empty:
        lines += ["No generation rows of finished runs are stored: hitting times and ERT are not computed.", ""]
    suites = report.suites()
    headers = error_headers(report.errors)
    for (map_name, problem), cell in report.ranking.groupby(CELL, sort=True):
        order = list(cell["algorithm"])
        lines += [
            f"## {map_name} map, {problem} problem",
            "",
            f"### {ranking_title(cell)}",
            "",
        ]
        lines += _markdown_table(ranking_headers(report.per_reference_second), ranking_rows(cell), first_left=1)
        pairs = report.pairwise[(report.pairwise["map"] == map_name) & (report.pairwise["problem"] == problem)]
        lines += comparison_lines(pairs, (comparisons or {}).get((map_name, problem)))
        if not report.erts.empty:
            lines += ["### ERT per target: evaluations (hits/runs)", ""]
            lines += _markdown_table(*ert_matrix(report, map_name, problem, order), first_left=0)
            lines += ["### Fixed budgets: successes/runs, median translation error", ""]
            lines += _markdown_table(*budget_matrix(report, map_name, problem, order), first_left=0)
            lines += ["### Success within fixed CPU times of the search", ""]
            lines += _markdown_table(*fixed_time_matrix(report, map_name, problem, order), first_left=0)
            lines += stop_lines(report, map_name, problem)
        errors = report.errors[(report.errors["map"] == map_name) & (report.errors["problem"] == problem)]
        lines += ["### Final E (the paper's measure, over the ok runs)", ""]
        lines += _markdown_table(headers, error_rows(errors, headers), first_left=headers.index("algorithm"))
        if map_name in suites:
            lines += ["### Success per instance (successes/ok runs)", ""]
            lines += _markdown_table(*instance_matrix(report, map_name, problem, order), first_left=0)
    lines += ceiling_markdown(report)
    return "\n".join(lines)


def truth_lines(runs: pd.DataFrame) -> list[str]:
    """One line per map whose log poses were checked (answers.truth): its instances checked, refused by the rule,
    the median offset of the reference pose from the log's. Maps of zero offsets (not a log) and folders without
    offset columns give none."""
    from slambench.answers.truth import truth_refused

    if "truth_offset_m" not in runs:
        return []
    offsets = runs.dropna(subset=["truth_offset_m", "truth_offset_rad"]).drop_duplicates(["map", "instance"])
    lines = []
    for map_name, group in offsets.groupby("map", sort=True):
        if not (group["truth_offset_m"] > 0).any():
            continue
        refused = sum(
            truth_refused(m, r) for m, r in zip(group["truth_offset_m"], group["truth_offset_rad"], strict=True)
        )
        lines.append(
            f"- Truth check, {map_name}: {len(group)} instances checked, {refused} refused by the rule; median offset "
            f"{group['truth_offset_m'].median():.3f} m / {np.degrees(group['truth_offset_rad'].median()):.2f} deg"
            " (a `truth: checked` suite skips the candidates the rule refuses before they become instances: "
            "`slambench maps --truth` counts those per log)."
        )
    return lines + [""] if lines else []


def cell_names(report: Report) -> str:
    """What a cell of this report is: (map, problem), or (map, problem, kernel) under several kernels."""
    return "(map, problem, kernel)" if report.kernel_labels else "(map, problem)"


def ceiling_markdown(report: Report) -> list[str]:
    """The ceiling section (report.ceiling_tables): after the cells, where a certified optimum is known."""
    if report.ceiling.empty:
        return []
    success = f"{report.success.translation_m:g} m and {report.success.rotation_deg:g} degrees"
    lines = ["## The ceiling of each objective: how often its certified optimum is the truth", ""]
    lines += [CEILING_NOTES.format(success=success)]
    lines += _markdown_table(list(CEILING_HEADERS), ceiling_rows(report.ceiling), first_left=0)
    lines += ["### Success against the ceiling, and success within reach", ""]
    lines += _markdown_table(list(REACH_HEADERS), reach_rows(report.ceiling, report.within_reach), first_left=0)
    return lines


def comparison_lines(pairs: pd.DataFrame, comparisons) -> list[str]:
    """A cell's comparisons in Markdown: its figures as image links (plots/), the critical difference's Friedman
    p and average ranks, and the pairwise tests of the significant pairs only (all pairs: pairwise.csv)."""
    from slambench.report.comparisons import SIGNIFICANCE, significant_pairs

    lines = []
    for stem, caption, _ in comparisons.figures if comparisons is not None else []:
        lines += [f"![{caption}](plots/{stem}.png)", ""]
    critical = comparisons.critical if comparisons is not None else None
    if critical is not None:
        lines += [
            f"Average ranks over {critical.instances} instances (success rate, then median final E; 1 = best): "
            f"Friedman p = {critical.friedman_p:.2g}, Nemenyi critical difference {critical.critical_difference:.2f}.",
            "",
        ]
        rows = [[name, f"{rank:.2f}"] for name, rank in zip(critical.algorithms, critical.average_ranks, strict=True)]
        lines += _markdown_table(["algorithm", "average rank"], rows, first_left=0)
    if not pairs.empty:
        significant = significant_pairs(pairs)
        lines += [
            f"### Pairwise tests: the {len(significant)} of {len(pairs)} pairs with a Holm-corrected p < "
            f"{SIGNIFICANCE:g} (every pair: pairwise.csv)",
            "",
        ]
        if len(significant):
            lines += _markdown_table(list(PAIRWISE_HEADERS), pairwise_rows(significant), first_left=0)
    return lines


def _markdown_table(headers: list[str], rows: list[list[str]], *, first_left: int) -> list[str]:
    lines = ["| " + " | ".join(headers) + " |"]
    lines.append("|" + "|".join("---" if i == first_left else "---:" for i in range(len(headers))) + "|")
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return [*lines, ""]


def _interval(low: float, high: float, spec: str) -> str:
    if low is None or high is None or pd.isna(low) or pd.isna(high):
        return ""
    return f"[{_format(low, spec)}, {_format(high, spec)}]"
