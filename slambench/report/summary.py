"""`slambench report`: writes summary.md, summary.csv (one row per (map, problem, algorithm) with `rank`,
`success_rate` and `ert`, names fixed, over every run: `runs`, `runs_ok`, `runs_failed`, `hit_then_left`, `rank_tied`,
...; then the final-E statistics over the ok runs; `error_rank` is the cell's rank by median final E; with several
kernels a `kernel` column after `problem`), ceiling.csv where a certified optimum is known (analysis.tables.Report.
ceiling_summary: the ceiling and success within reach per (map, problem, kernel, algorithm)) and, for --format
html, report.html."""

from __future__ import annotations

from pathlib import Path

from slambench.analysis.load import check_option
from slambench.analysis.tables import build_report
from slambench.report.markdown import to_markdown
from slambench.store.atomic import write_text_atomically

REPORT_FORMATS = ("md", "csv", "html")
HTML_FILE = "report.html"
CEILING_FILE = "ceiling.csv"


def report_folder(folder: Path, fmt: str = "md") -> str:
    """Write folder/summary.md and folder/summary.csv (and folder/report.html for fmt "html"), atomically, and
    return the text of the requested format."""
    check_option(fmt, REPORT_FORMATS, "--format")
    report = build_report(Path(folder))
    texts = {"md": to_markdown(report), "csv": report.summary.to_csv(index=False)}
    if fmt == "html":
        from slambench.report.html_page import to_html

        texts["html"] = to_html(report)
    for kind, text in texts.items():
        name = HTML_FILE if kind == "html" else f"summary.{kind}"
        write_text_atomically(report.results.folder / name, text)
    if not report.ceiling.empty:
        write_text_atomically(report.results.folder / CEILING_FILE, report.ceiling_summary.to_csv(index=False))
    return texts[fmt]
