"""`slambench report`: the files it writes into a results folder, all from one analysis.tables.Report.

- summary.md, and summary.csv (its column names are fixed): one row per (map, problem, algorithm) over every
  run (`rank`, `success_rate`, `ert`, `runs`, `runs_ok`, `runs_failed`, `hit_then_left`, `rank_tied`, ...), then
  the final-E statistics over the ok runs (`error_rank`: the cell's rank by median final E); with several
  kernels a `kernel` column after `problem`;
- ceiling.csv where a certified optimum is known (Report.ceiling_summary: the ceiling and success within reach
  per (map, problem, kernel, algorithm)), and pairwise.csv (every pair's tests, ranking.pairwise_tests);
- plots/<map>_<problem>_pairwise.png and plots/<map>_<problem>_critical_difference.png, which summary.md links
  to, and report.html for --format html;
- fixed_times.csv (analysis.anytime.fixed_time_table: success within fixed CPU times, censored runs apart) and
  anytime.csv (analysis.anytime.anytime_profile: success and E targets reached by t, t on a log grid from 1 ms);
- machines.csv (analysis.machines.machine_table: the machines of each cell, their calibration, the flag);
- overview.md (report.overview: the success table with every cell as a column, and the fixed-time table of a
  grid with a time budget: the verdicts a paper quotes, with the report's provenance);
- side_by_side.md with `--side-by-side OURS,THEIRS` (report.side_by_side: judged by instance, Holm over the file).

A sequential folder (problems tracking, kidnapped) gets report.sequences' files instead.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from slambench.analysis.load import check_option
from slambench.analysis.sequences import is_sequential_folder
from slambench.analysis.tables import build_report
from slambench.errors import SlambenchError
from slambench.report.comparisons import comparison_figures
from slambench.report.markdown import to_markdown
from slambench.report.overview import overview_markdown
from slambench.report.side_by_side import side_by_side_markdown
from slambench.report.style import save_figure
from slambench.store.atomic import write_text_atomically

REPORT_FORMATS = ("md", "csv", "html")
HTML_FILE = "report.html"
CEILING_FILE = "ceiling.csv"
PAIRWISE_FILE = "pairwise.csv"
SIDE_BY_SIDE_FILE = "side_by_side.md"
OVERVIEW_FILE = "overview.md"
MACHINES_FILE = "machines.csv"
FIXED_TIMES_FILE = "fixed_times.csv"
ANYTIME_FILE = "anytime.csv"
PLOTS_DIR = "plots"


def report_folder(
    folder: Path,
    fmt: str = "md",
    side_by_side: Sequence[tuple[str, str]] = (),
    *,
    per_reference_second: bool = False,
    replays: Callable | None = None,
) -> str:
    """Write folder/summary.md and folder/summary.csv (and folder/report.html for fmt "html"), atomically, and
    return the text of the requested format. Each (ours, theirs) of `side_by_side` adds their table
    (report.side_by_side) to folder/side_by_side.md, and to the returned text of fmt "md". per_reference_second:
    CPU seconds in units of each run's machine calibration (analysis.machines). A sequential folder (its grid's
    problems tracking, kidnapped) gets its own report (report.sequences; `replays`: run id -> the replay that
    gives a track figure its candidates, report.tracks)."""
    check_option(fmt, REPORT_FORMATS, "--format")
    if is_sequential_folder(Path(folder)):
        from slambench.report.sequences import report_sequences

        if side_by_side:
            raise SlambenchError(
                "compares single-scan runs; this folder is sequential (problems tracking, kidnapped)",
                key="--side-by-side",
            )
        return report_sequences(Path(folder), fmt, per_reference_second=per_reference_second, replays=replays)
    report = build_report(Path(folder), per_reference_second=per_reference_second)
    pairs = side_by_side_markdown(report.results.runs, side_by_side) if side_by_side else ""
    comparisons = comparison_figures(report)
    plots = report.results.folder / PLOTS_DIR
    plots.mkdir(exist_ok=True)
    for cell in comparisons.values():
        for stem, _, figure in cell.figures:
            save_figure(figure, plots / f"{stem}.png")
    texts = {"md": to_markdown(report, comparisons), "csv": report.summary.to_csv(index=False)}
    if fmt == "html":
        from slambench.report.html_page import to_html

        texts["html"] = to_html(report, comparisons)

    def write(name: str, text: str) -> None:
        write_text_atomically(report.results.folder / in_unit(name, per_reference_second), text)

    for kind, text in texts.items():
        write(HTML_FILE if kind == "html" else f"summary.{kind}", text)
    write(OVERVIEW_FILE, overview_markdown(report, report.results.folder.name))
    write(PAIRWISE_FILE, report.pairwise.to_csv(index=False))
    write(MACHINES_FILE, report.machines.to_csv(index=False))
    write(FIXED_TIMES_FILE, report.fixed_times.to_csv(index=False))
    write(ANYTIME_FILE, report.anytime.to_csv(index=False))
    if pairs:
        write(SIDE_BY_SIDE_FILE, pairs)
        texts["md"] += "\n" + pairs
    if not report.ceiling.empty:
        write(CEILING_FILE, report.ceiling_summary.to_csv(index=False))
    return texts[fmt]


def in_unit(name: str, reference_seconds: bool) -> str:
    """A report file's name in its unit of seconds: `summary.md` in CPU seconds, `summary-ref.md` in reference
    seconds (--per-reference-second), so that neither overwrites the other."""
    if not reference_seconds:
        return name
    stem, dot, suffix = name.partition(".")
    return f"{stem}-ref{dot}{suffix}"
