"""`slambench report`: the benchmark report of a results folder, as Markdown, CSV (summary.csv) or one HTML page.

Per (map, problem) cell: the ranking (success rate, then ERT to the success target; slambench.ranking), the
pairwise tests over all pairs, the ERT to every target and the values at fixed budgets (slambench.targets), then
the paper's measure, the final E table of analysis.summary_table, and for suites a table per instance.
summary.csv: one row per (map, problem, algorithm) with `rank`, `success_rate` and `ert` (names fixed) and the
final-E statistics (`error_rank` is the cell's rank by median final E).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from slambench.analysis import (
    CELL,
    GROUP,
    MARKDOWN_COLUMNS,
    MARKDOWN_NOTES,
    REPORT_FORMATS,
    Results,
    _format,
    _success_thresholds,
    check_option,
    load_results,
    summary_table,
)  # fmt: skip
from slambench.atomic import write_text_atomically
from slambench.errors import ResultsError
from slambench.ranking import OUTCOME_COLUMNS, instance_table, pairwise_tests, ranking_table
from slambench.store import read_grid
from slambench.targets import (
    FIXED_BUDGETS,
    PoseTarget,
    Target,
    all_targets,
    ert_table,
    fixed_budget_table,
    hitting_times,
    success_target,
)  # fmt: skip

HTML_FILE = "report.html"


@dataclass(frozen=True)
class Report:
    """Every table of the report of one results folder."""

    results: Results
    success: PoseTarget
    targets: tuple[Target, ...]
    errors: pd.DataFrame  # analysis.summary_table: the paper's measure (final E)
    ranking: pd.DataFrame  # ranking.ranking_table
    pairwise: pd.DataFrame  # ranking.pairwise_tests
    hits: pd.DataFrame  # targets.hitting_times
    erts: pd.DataFrame  # targets.ert_table
    budgets: pd.DataFrame  # targets.fixed_budget_table
    instances: pd.DataFrame  # ranking.instance_table

    @property
    def summary(self) -> pd.DataFrame:
        """summary.csv: the ranking's columns, then the final-E statistics (rank by E renamed error_rank)."""
        errors = self.errors.rename(columns={"rank": "error_rank"})
        extra = [c for c in errors.columns if c not in self.ranking.columns or c in GROUP]
        table = self.ranking.merge(errors[extra], on=GROUP, how="left")
        first = [*GROUP, "rank", "success_rate", "ert"]
        return table[first + [c for c in table.columns if c not in first]]

    def suites(self) -> set[str]:
        """The maps with more than one instance."""
        counts = self.results.runs.groupby("map")["instance"].nunique()
        return set(counts[counts > 1].index)


def build_report(folder: Path) -> Report:
    results = load_results(Path(folder), require_generations=False)
    grid = _grid(results.folder)
    success = success_target(grid)
    targets = all_targets(success)
    ok = results.ok_runs
    generations = results.generations
    if generations.empty or "rotation_error_rad" not in generations.columns:
        hits = pd.DataFrame(columns=[*GROUP, "instance", "seed", "run_id", "target", "kind", "hit", "spent"])
        erts = pd.DataFrame(columns=[*GROUP, "target", "runs", "hits", "ert", "ert_low", "ert_high"])
        budgets = pd.DataFrame(columns=[*GROUP, "budget", "evaluations", "runs", "successes", "success_rate"])
    else:
        hits = hitting_times(generations, ok, targets)
        erts = ert_table(hits, targets)
        budgets = fixed_budget_table(generations, ok, success, FIXED_BUDGETS)
    success_erts = erts[erts["target"] == success.name]
    ranking = ranking_table(results.runs, success_erts)
    pairwise = pairwise_tests(ranking, hits[hits["target"] == success.name])
    return Report(
        results=results, success=success, targets=targets, errors=summary_table(results.runs), ranking=ranking,
        pairwise=pairwise, hits=hits, erts=erts, budgets=budgets, instances=instance_table(results.runs),
    )  # fmt: skip


def report_folder(folder: Path, fmt: str = "md") -> str:
    """Write folder/summary.md and folder/summary.csv (and folder/report.html for fmt "html"), atomically, and
    return the text of the requested format."""
    check_option(fmt, REPORT_FORMATS, "--format")
    report = build_report(Path(folder))
    texts = {"md": to_markdown(report), "csv": report.summary.to_csv(index=False)}
    if fmt == "html":
        from slambench.report_html import to_html

        texts["html"] = to_html(report)
    for kind, text in texts.items():
        name = HTML_FILE if kind == "html" else f"summary.{kind}"
        write_text_atomically(report.results.folder / name, text)
    return texts[fmt]


def _grid(folder: Path) -> dict | None:
    try:
        return read_grid(folder)
    except ResultsError:
        return None  # the thresholds fall back to the defaults; the runs' `success` column is the truth


# ------------------------------------------------------------------------------------------------ Markdown

BENCHMARK_NOTES = """\
How to read the tables (statistics over the ok runs; failed runs are counted, never averaged):
- **rank**: within the (map, problem) cell, by success rate (highest first), then by ERT to the success
  target (lowest first), then by label. **success**: runs whose final pose is within {success} of the ground
  truth, out of the ok runs, with a Wilson 95% interval.
- **ERT**: expected running time to the success target, COCO's definition with simulated restarts: the
  evaluations of all runs, each counted up to its first hit or its end, divided by the number of hits
  (inf: no run hit it), pooled over instances and seeds, with a percentile-bootstrap 95% interval over runs. A
  run hits a target at the cumulative evaluations of the first generation whose best-so-far pose meets it,
  so a run that met the target and later moved away counts as a hit here but not as a final success.
- **outcomes**: where the certified optimum E* of the instance is known, solved / optimum-elsewhere (reached E*
  within 1%, but E*'s pose is not at the truth: the objective is ambiguous there) / not-converged, out of the
  runs with a known outcome.
- **transl.**, **rot.** of the successful runs: their median final translation (m) and rotation (deg) errors.
  **evals**, **time**: median evaluations of E and median wall time (s) per run.
- **Pairwise tests**, over all pairs of the cell: Fisher's exact test of the success counts, and the log-rank
  test (scipy.stats.logrank) of the hitting times of the success target, right-censored at the run's end where
  it never hit; each family Holm-corrected over the cell's pairs. A blank log-rank p: no run of either hit
  the target while runs of both were still going (for example one method's runs all ended before the other's
  first hit), so the test has nothing to compare.
- **ERT per target**: pose targets (translation, rotation) and, where E* is known, E targets
  E <= E* (1 + eps). The stored best-so-far E is under the run's objective ({objective}); E* is the exact E,
  so under the field objective the comparison is as good as the field's approximation of E.
- **Fixed budgets**: success rate and median translation error of the best-so-far pose after that many
  evaluations (a run that ended earlier keeps its final pose).
"""

RANKING_COLUMNS = (  # header, column, format
    ("rank", "rank", "d"),
    ("algorithm", "algorithm", "s"),
    ("success", "success_text", "s"),
    ("95% CI", "success_ci", "s"),
    ("ERT (evals)", "ert", ".0f"),
    ("ERT 95% CI", "ert_ci", "s"),
    ("outcomes: solved / elsewhere / not conv.", "outcomes", "s"),
    ("transl. of successes (m)", "success_translation_median_m", ".3g"),
    ("rot. of successes (deg)", "success_rotation_median_deg", ".3g"),
    ("evals", "evaluations_median", ".0f"),
    ("time (s)", "elapsed_median_s", ".3g"),
)


def ranking_rows(cell: pd.DataFrame) -> list[list[str]]:
    """The formatted cells of a ranking table (shared by Markdown and HTML)."""
    rows = []
    for _, row in cell.iterrows():
        values = row.to_dict() | {
            "success_text": f"{row['successes']}/{row['runs_ok']}",
            "success_ci": _interval(row["success_low"], row["success_high"], ".2f"),
            "ert_ci": _interval(row["ert_low"], row["ert_high"], ".0f"),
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
        ]  # fmt: skip
        for _, row in cell.iterrows()
    ]


PAIRWISE_HEADERS = ("pair", "successes", "p success (Fisher, Holm)", "p hitting time (log-rank, Holm)")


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


def to_markdown(report: Report) -> str:
    results, runs = report.results, report.results.runs
    failed = int((runs["status"] != "ok").sum())
    objective = ", ".join(sorted(runs["objective"].dropna().unique()))
    lines = [
        f"# slambench summary: {results.folder.name}",
        "",
        f"{len(runs)} runs ({len(runs) - failed} ok, {failed} failed) in {report.ranking.groupby(CELL).ngroups} "
        f"(map, problem) cells; objective: {objective}; success target: within {report.success.name}.",
        "",
        BENCHMARK_NOTES.format(
            success=f"{report.success.translation_m:g} m and {report.success.rotation_deg:g} degrees",
            objective=objective,
        ),  # fmt: skip
        "The final E tables (the paper's measure) follow each cell's benchmark tables.",
        "",
        MARKDOWN_NOTES.format(thresholds=_success_thresholds(results.folder)),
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
            "### Ranking: success, then ERT to the success target",
            "",
        ]
        lines += _markdown_table([h for h, _, _ in RANKING_COLUMNS], ranking_rows(cell), first_left=1)
        pairs = report.pairwise[(report.pairwise["map"] == map_name) & (report.pairwise["problem"] == problem)]
        if not pairs.empty:
            lines += ["### Pairwise tests (all pairs, Holm-corrected)", ""]
            lines += _markdown_table(list(PAIRWISE_HEADERS), pairwise_rows(pairs), first_left=0)
        if not report.erts.empty:
            lines += ["### ERT per target: evaluations (hits/runs)", ""]
            lines += _markdown_table(*ert_matrix(report, map_name, problem, order), first_left=0)
            lines += ["### Fixed budgets: successes/runs, median translation error", ""]
            lines += _markdown_table(*budget_matrix(report, map_name, problem, order), first_left=0)
        errors = report.errors[(report.errors["map"] == map_name) & (report.errors["problem"] == problem)]
        lines += ["### Final E (the paper's measure)", ""]
        lines += _markdown_table(headers, error_rows(errors, headers), first_left=headers.index("algorithm"))
        if map_name in suites:
            lines += ["### Success per instance (successes/ok runs)", ""]
            lines += _markdown_table(*instance_matrix(report, map_name, problem, order), first_left=0)
    return "\n".join(lines)


def _markdown_table(headers: list[str], rows: list[list[str]], *, first_left: int) -> list[str]:
    lines = ["| " + " | ".join(headers) + " |"]
    lines.append("|" + "|".join("---" if i == first_left else "---:" for i in range(len(headers))) + "|")
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return [*lines, ""]


def _interval(low: float, high: float, spec: str) -> str:
    if low is None or high is None or pd.isna(low) or pd.isna(high):
        return ""
    return f"[{_format(low, spec)}, {_format(high, spec)}]"
