"""The report of a sequential results folder (its grid's problems are tracking, kidnapped: a run is one window of a
log's scans, localised scan by scan), from analysis.sequences' numbers.

`slambench report DIR` writes summary.md and summary.csv (analysis.sequences.TABLE_COLUMNS: one row per (map,
problem, algorithm), scope "map", then one per (problem, algorithm) over all maps, map "all", scope "pooled"), the
ECDF figures under plots/ (which summary.md links to; report.tracks draws them) and, for --format html,
report.html: one self-contained page in report.html_page's style with the tables, the ECDFs and the track figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from slambench.analysis.load import check_option
from slambench.analysis.sequences import (
    SEQUENCE_CELL,
    pooled_table,
    sequence_table,
    summary_table,
)
from slambench.report.sequence_ecdf import ecdf_figures
from slambench.report.sequence_plots import load_sequence_runs, sequence_figures
from slambench.report.style import file_slug, save_figure
from slambench.report.tracks import PLOTS_DIR, ReplaySource
from slambench.store.atomic import write_text_atomically

HTML_FILE = "report.html"
REPORT_FORMATS = ("md", "csv", "html")  # report.summary's

HEADERS = [
    "rank", "method", "success k/n [Wilson 95% CI]", "localised", "median distance to localise (m)",
    "median CPU to localise (s)", "ATE (m)", "RPE (m)", "localised fraction", "lost events",
]  # fmt: skip

NOTES = """\
How to read the tables (one run = one window of a log, ~{length} of travel, under one seed; every stored run
counts, a failed run as one that never localised):
- **success**: runs localised at the window's end and over its last 2 m (within {success} of the truth at every
  scan of that stretch), out of all runs, with a Wilson 95% interval. **localised**: runs that localised at some
  scan: within the thresholds there and at every scan of the next metre of travel.
- **median distance / CPU to localise**: the distance travelled and the CPU seconds spent until the run
  localised, median over ALL runs, a run that never localised counting as infinite: **∞** when fewer than half of
  the runs localised (or exactly half: the median then lies between a finite value and ∞).
- **ATE**, **RPE**: median over the localised runs of the translation RMSE of the absolute pose error and of
  the scan-to-scan relative pose error from the localising scan on (evo, unaligned); **∞** where an estimate was
  missing in that range. Blank where no run localised.
- **localised fraction**: the mean share of a run's scans within the thresholds. **lost events**: their sum over
  the runs: the estimate, having been within the thresholds, went more than 1 m out.
- **rank**: within the (map, problem), by success rate (highest first), then by the median CPU seconds to
  localise (lowest first, ∞ last); equal in both: a shared rank (1 2 2 4), listed by label.
- The intervals treat the runs (windows x seeds) as independent samples: they describe the seed-to-seed
  variation on these windows, not how a method would do on other windows.
"""


# ------------------------------------------------------------------------------------------------ tables


def table_rows(table: pd.DataFrame) -> list[list[str]]:
    """The formatted cells of a sequence table (analysis.sequences.sequence_table rows), as HEADERS."""
    rows = []
    for row in table.itertuples(index=False):
        success = f"{row.successes}/{row.runs} [{_number(row.success_low, '.2f')}, {_number(row.success_high, '.2f')}]"
        if row.runs_failed:
            success += f" ({row.runs_failed} failed)"
        rows.append(
            [
                str(row.rank) + ("=" if row.rank_tied else ""),
                str(row.algorithm),
                success,
                f"{row.localised}/{row.runs}",
                _number(row.localise_distance_median_m, ".2f"),
                _number(row.localise_cpu_median_s, "#.3g"),  # 1.00, 0.0700: three digits, always
                _number(row.ate_median_m, ".3f"),
                _number(row.rpe_median_m, ".3f"),
                _number(row.localised_fraction_mean, ".0%"),
                str(row.lost_events),
            ]
        )
    return rows


def _number(value: object, spec: str) -> str:
    if value is None or value is pd.NA or (isinstance(value, float) and np.isnan(value)):
        return ""
    if np.isinf(float(value)):  # type: ignore[arg-type]
        return "∞"
    return format(float(value), spec)  # type: ignore[arg-type]


def _markdown_table(headers: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(headers) + " |"]
    lines.append("|" + "|".join("---" if i == 1 else "---:" for i in range(len(headers))) + "|")
    return [*lines, *("| " + " | ".join(row) + " |" for row in rows), ""]


def _intro(runs: pd.DataFrame, grid: dict | None, reference_seconds: bool = False) -> tuple[str, str]:
    """(the line under the title, the notes), worded from the runs and the stored grid."""
    failed = int((runs["status"] != "ok").sum())
    windows = runs.groupby("map")["instance"].nunique()
    maps = ", ".join(f"{name} ({count} window{'s' if count != 1 else ''})" for name, count in windows.items())
    success = (grid or {}).get("success") or {}
    thresholds = f"{float(success.get('translation_m', 0.2)):g} m and {float(success.get('rotation_deg', 2.0)):g} deg"
    travelled = pd.to_numeric(runs.get("travelled_m"), errors="coerce").dropna() if "travelled_m" in runs else None
    length = f"{travelled.median():.0f} m" if travelled is not None and len(travelled) else "20 m"
    line = (
        f"{len(runs)} runs ({len(runs) - failed} ok, {failed} failed) of sequential localisation; maps: {maps}; "
        f"problems: {', '.join(sorted(runs['problem'].unique()))}; success within {thresholds}."
    )
    if reference_seconds:
        line += (
            " CPU seconds are reference seconds (--per-reference-second): each run's divided by its machine's "
            "calibration."
        )
    return line, NOTES.format(success=thresholds, length=length)


def to_markdown(
    folder: Path, runs: pd.DataFrame, grid: dict | None, ecdf_stems: dict[str, str], *, reference_seconds: bool = False
) -> str:
    """summary.md: the notes, a table per (map, problem), the pooled table and ECDF figure of each problem."""
    line, notes = _intro(runs, grid, reference_seconds)
    lines = [f"# slambench summary: {Path(folder).name} (sequential localisation)", "", line, "", notes]
    for (map_name, problem), cell in sequence_table(runs).groupby(SEQUENCE_CELL, sort=True):
        lines += [f"## {map_name} map, {problem} problem", ""]
        lines += _markdown_table(HEADERS, table_rows(cell))
    for problem, cell in pooled_table(runs).groupby("problem", sort=True):
        maps = ", ".join(sorted(runs.loc[runs["problem"] == problem, "map"].unique()))
        lines += [f"## {problem} problem, all maps pooled ({maps})", ""]
        lines += _markdown_table(HEADERS, table_rows(cell))
        if problem in ecdf_stems:
            lines += [f"![{problem}: fraction of windows localised]({PLOTS_DIR}/{ecdf_stems[problem]}.png)", ""]
    return "\n".join(lines)


def to_html(
    folder: Path,
    runs: pd.DataFrame,
    grid: dict | None,
    ecdfs: dict[str, Figure],
    tracks: dict[tuple, Figure | Path],
    *,
    reference_seconds: bool = False,
) -> str:
    """report.html: the page of report.html_page's shell and style, with the tables and figures inline (a track
    figure given as a PNG file is inlined from the file)."""
    from slambench.report.html_page import STYLE, _anchor, _e, _img, _notes_list, _table

    line, notes = _intro(runs, grid, reference_seconds)
    name = Path(folder).name
    cells = list(sequence_table(runs).groupby(SEQUENCE_CELL, sort=True))
    problems = list(pooled_table(runs).groupby("problem", sort=True))
    nav = [f'<a href="#{_anchor(m, p)}">{_e(m)}, {_e(p)}</a>' for (m, p), _ in cells]
    nav += [f'<a href="#{_anchor("all", p)}">{_e(p)}, all maps</a>' for p, _ in problems]
    parts = [
        f"<h1>slambench report: {_e(name)} (sequential localisation)</h1>",
        f"<p>{_e(line)}</p>",
        "<nav>" + "".join(nav) + "</nav>",
        f'<div class="notes">{_notes_list(notes)}</div>',
    ]
    for (map_name, problem), cell in cells:
        parts.append(f'<h2 id="{_anchor(map_name, problem)}">{_e(map_name)} map, {_e(problem)} problem</h2>')
        parts.append(_table(HEADERS, table_rows(cell), left=1))
        figure = tracks.get((map_name, problem))
        if figure is not None:
            caption = f"Tracks of the worst-solved window ({map_name}, {problem})"
            image = _png_html(figure, caption) if isinstance(figure, Path) else _img(figure, caption)
            parts.append(f"<h3>{_e(caption)}</h3>{image}")
    for problem, cell in problems:
        maps = ", ".join(sorted(runs.loc[runs["problem"] == problem, "map"].unique()))
        parts.append(f'<h2 id="{_anchor("all", problem)}">{_e(problem)} problem, all maps pooled ({_e(maps)})</h2>')
        parts.append(_table(HEADERS, table_rows(cell), left=1))
        if problem in ecdfs:
            caption = f"{problem}: fraction of windows localised against distance travelled and CPU seconds"
            parts.append(f"<h3>{_e(caption)}</h3>{_img(ecdfs[problem], caption)}")
    body = "\n".join(parts)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>slambench report: {_e(name)}</title>\n<style>{STYLE}</style>\n</head>\n"
        f"<body>\n{body}\n</body>\n</html>\n"
    )


# ------------------------------------------------------------------------------------------------ report


def report_sequences(
    folder: Path, fmt: str = "md", *, per_reference_second: bool = False, replays: ReplaySource | None = None
) -> str:
    """Write folder/summary.md, folder/summary.csv and the ECDF PNGs under plots/ (and folder/report.html for
    fmt "html", with the track figures: those under plots/ drawn after the folder's last run was stored are
    inlined as they are, the others drawn, `replays` giving their candidates) and return the requested text."""
    check_option(fmt, REPORT_FORMATS, "--format")
    folder = Path(folder)
    runs, grid = load_sequence_runs(folder, per_reference_second=per_reference_second)
    ecdfs = dict(ecdf_figures(runs, reference_seconds=per_reference_second))
    plots = folder / PLOTS_DIR
    plots.mkdir(exist_ok=True)
    for stem, figure in ecdfs.items():
        save_figure(figure, plots / f"{stem}.png")
    problems = {problem: f"{file_slug(problem)}_localise_ecdf" for problem in runs["problem"].unique()}
    stems = {problem: stem for problem, stem in problems.items() if stem in ecdfs}
    markdown = to_markdown(folder, runs, grid, stems, reference_seconds=per_reference_second)
    texts = {"md": markdown, "csv": summary_table(runs).to_csv(index=False)}
    if fmt == "html":
        # a track figure `slambench plot --kind tracks` drew after the last run was stored is reused: its replays
        # are the costly part of the page (`make sequences` plots the tracks, then writes this page)
        stems_of = {key: f"{file_slug(key[0])}_{file_slug(key[1])}_tracks" for key in _cells(runs)}
        newest = _newest_data_mtime(folder)
        shown: dict[tuple, Figure | Path] = {}
        for key, stem in stems_of.items():
            path = plots / f"{stem}.png"
            if path.is_file() and path.stat().st_mtime >= newest:
                shown[key] = path
        missing = [key for key in stems_of if key not in shown]
        if missing:
            wanted = pd.MultiIndex.from_frame(runs[SEQUENCE_CELL]).isin(missing)
            drawn = dict(sequence_figures(folder, ("tracks",), replays, runs=runs[wanted], grid=grid))
            shown |= {key: drawn[stems_of[key]] for key in missing if stems_of[key] in drawn}
        by_problem = {problem: ecdfs[stem] for problem, stem in stems.items()}
        texts["html"] = to_html(folder, runs, grid, by_problem, shown, reference_seconds=per_reference_second)
    for kind, text in texts.items():
        write_text_atomically(folder / (HTML_FILE if kind == "html" else f"summary.{kind}"), text)
    return texts[fmt]


def _cells(runs: pd.DataFrame) -> list[tuple[str, str]]:
    return sorted(runs.groupby(SEQUENCE_CELL).groups)


def _newest_data_mtime(folder: Path) -> float:
    """The modification time of the folder's newest grid, run or generation file."""
    from slambench.store.schema import GENERATIONS_DIR, GRID_FILE, RUNS_DIR

    paths = [folder / GRID_FILE, *(folder / RUNS_DIR).iterdir(), *(folder / GENERATIONS_DIR).iterdir()]
    return max((path.stat().st_mtime for path in paths if path.exists()), default=float("inf"))


def _png_html(path: Path, caption: str) -> str:
    """A PNG file as the page's inline image, scaled and quantised as report.html_page does a figure."""
    import base64
    import io

    from PIL import Image

    from slambench.report.html_page import HTML_DPI, _e
    from slambench.report.style import DPI

    image = Image.open(path).convert("RGB")
    scale = HTML_DPI / DPI
    image = image.resize((round(image.width * scale), round(image.height * scale)), Image.Resampling.LANCZOS)
    out = io.BytesIO()
    image.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(out, format="png", optimize=True)
    return f'<img alt="{_e(caption)}" src="data:image/png;base64,{base64.b64encode(out.getvalue()).decode("ascii")}">'
