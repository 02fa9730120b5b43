"""`slambench report --format html`: one self-contained page (no external resource: styles inline, every figure
a base64 PNG) with the report's tables and figures, which a browser opens from disk."""

from __future__ import annotations

import base64
import html
import io
import re

import pandas as pd
from matplotlib.figure import Figure

from slambench.analysis.load import CELL, run_succeeded
from slambench.analysis.tables import Report
from slambench.report.ceiling_tables import CEILING_HEADERS, CEILING_NOTES, REACH_HEADERS, ceiling_rows, reach_rows
from slambench.report.markdown import (
    BENCHMARK_NOTES,
    PAIRWISE_HEADERS,
    budget_matrix,
    cell_names,
    error_headers,
    error_rows,
    ert_matrix,
    fixed_time_matrix,
    instance_matrix,
    pairwise_rows,
    ranking_headers,
    ranking_rows,
    ranking_title,
    stop_lines,
)
from slambench.report.style import file_slug

HTML_DPI = 90  # enough on screen, and keeps the page small

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1300px; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 2px solid #ccc; } h3 { margin-top: 1.4em; }
table { border-collapse: collapse; margin: 0.5em 0 1em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: right; white-space: nowrap; }
th { background: #f0f0f0; white-space: normal; max-width: 10em; vertical-align: bottom; }
td.left, th.left { text-align: left; }
tr:nth-child(even) td { background: #fafafa; }
img { max-width: 100%; border: 1px solid #eee; margin: 0.5em 0; }
.notes { font-size: 0.9em; background: #f7f7f7; padding: 0.5em 1.5em; border-radius: 4px; }
nav a { margin-right: 1em; }
"""


def to_html(report: Report, comparisons: dict | None = None) -> str:
    """The page. `comparisons`: report.comparisons.comparison_figures of the report (computed here if None)."""
    if comparisons is None:
        from slambench.report.comparisons import comparison_figures

        comparisons = comparison_figures(report)
    results, runs = report.results, report.results.runs
    objective = ", ".join(sorted(runs["objective"].dropna().unique()))
    failed = int((runs["status"] != "ok").sum())
    cells = list(report.ranking.groupby(CELL, sort=True))
    parts = [
        f"<h1>slambench report: {_e(results.folder.name)}</h1>",
        f"<p>{len(runs)} runs ({len(runs) - failed} ok, {failed} failed) in {len(cells)} {cell_names(report)} cells; "
        f"objective: {_e(objective)}; success target: within {_e(report.success.name)}.</p>",
        "<nav>" + "".join(f'<a href="#{_anchor(m, p)}">{_e(m)}, {_e(p)}</a>' for (m, p), _ in cells) + "</nav>",
        '<div class="notes">' + _notes_html(report, objective) + "</div>",
        "<h2>Machines</h2>",
        _table(
            ["map", "problem", "CPU", "cores", "runs", "calibration (s): median (min-max)", "flagged"],
            _machine_rows(report),
            left=2,
        ),
    ]
    figures = _figures(report)
    suites = report.suites()
    headers = error_headers(report.errors)
    for (map_name, problem), cell in cells:
        order = list(cell["algorithm"])
        parts.append(f'<h2 id="{_anchor(map_name, problem)}">{_e(map_name)} map, {_e(problem)} problem</h2>')
        parts.append(f"<h3>{_e(ranking_title(cell))}</h3>")
        parts.append(_table(ranking_headers(report.per_reference_second), ranking_rows(cell), left=1))
        pairs = report.pairwise[(report.pairwise["map"] == map_name) & (report.pairwise["problem"] == problem)]
        parts += _comparisons_html(pairs, comparisons.get((map_name, problem)))
        if not report.erts.empty:
            parts.append("<h3>ERT per target: evaluations (hits/runs)</h3>")
            parts.append(_table(*ert_matrix(report, map_name, problem, order), left=0))
            parts.append("<h3>Fixed budgets: successes/runs, median translation error</h3>")
            parts.append(_table(*budget_matrix(report, map_name, problem, order), left=0))
            parts.append("<h3>Success within fixed CPU times of the search</h3>")
            parts.append(_table(*fixed_time_matrix(report, map_name, problem, order), left=0))
            parts.append(f"<p>{_e(stop_lines(report, map_name, problem)[0])}</p>")
        for caption, figure in figures.get((map_name, problem), []):
            parts.append(
                f"<h3>{_e(caption)}</h3>" + (_links(figure) if caption == _POSES_LINKS else _img(figure, caption))
            )
        errors = report.errors[(report.errors["map"] == map_name) & (report.errors["problem"] == problem)]
        parts.append("<h3>Final E (the paper's measure, over the ok runs)</h3>")
        parts.append(_table(headers, error_rows(errors, headers), left=headers.index("algorithm")))
        if map_name in suites:
            parts.append("<h3>Success per instance (successes/ok runs)</h3>")
            parts.append(_table(*instance_matrix(report, map_name, problem, order), left=0))
    parts += ceiling_html(report)
    for caption, figure in figures.get("all", []):
        parts.append(f"<h2>{_e(caption)}</h2>{_img(figure, caption)}")
    body = "\n".join(parts)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>slambench report: {_e(results.folder.name)}</title>\n<style>{STYLE}</style>\n</head>\n"
        f"<body>\n{body}\n</body>\n</html>\n"
    )


def _figures(report: Report) -> dict:
    """Figures by cell key ((map, problem) or "all"), each a list of (caption, figure)."""
    from slambench.report.ecdf import ecdf_figures
    from slambench.report.plots import boxplot_figures, curve_figures
    from slambench.report.poses import poses_figures
    from slambench.store.folder import ResultsFolder

    results = report.results
    if results.generations.empty:  # build_report read one row per run: the curves need the generations
        from slambench.analysis.load import load_results

        results = load_results(results.folder, require_generations=False)
    figures: dict = {}
    if results.generations.empty:
        return figures
    cell_keys = sorted(results.ok_runs.groupby(CELL).groups)
    stems = {f"{m}_{p}": (m, p) for m, p in cell_keys}

    def cell_of(stem: str):
        return next((key for prefix, key in stems.items() if stem.startswith(prefix + "_")), "all")

    names = [target.name for target in report.targets]
    for stem, figure in ecdf_figures(report.hits, names):
        key = "all" if stem == "all_ecdf" else cell_of(stem)
        figures.setdefault(key, []).append(("Runtime ECDF" + (" over all cells" if key == "all" else ""), figure))
    for stem, figure in curve_figures(results, metric="best", x="generation", log=False):
        figures.setdefault(cell_of(stem), []).append(("Mean best E per generation (the paper's curves)", figure))
    for stem, figure in boxplot_figures(results, log=False):
        figures.setdefault(cell_of(stem), []).append(("Final results per run", figure))
    try:
        grid = ResultsFolder(results.folder).read_grid()
    except Exception:  # noqa: BLE001 - an unreadable grid only loses the map under the poses
        grid = None
    shown, linked = worst_solved_instances(results.runs)
    for stem, figure in poses_figures(results.ok_runs[shown], grid, results.folder):
        key = next(((m, p) for m, p in cell_keys if stem.startswith(f"{m}_") and stem.endswith(f"_{p}_poses")), "all")
        figures.setdefault(key, []).append(("Final poses on the map: " + figure.get_suptitle().split("\n")[0], figure))
    for key, stems in linked.items():
        figures.setdefault(key, []).append((_POSES_LINKS, stems))
    return figures


def ceiling_html(report: Report) -> list[str]:
    """The ceiling section (report.ceiling_tables) with its figure (report.ceiling), where E* is known."""
    from slambench.report.ceiling import ceiling_figures

    if report.ceiling.empty:
        return []
    success = f"{report.success.translation_m:g} m and {report.success.rotation_deg:g} degrees"
    parts = ['<h2 id="ceiling">The ceiling of each objective: how often its certified optimum is the truth</h2>']
    parts.append('<div class="notes">' + _notes_list(CEILING_NOTES.format(success=success)) + "</div>")
    parts.append(_table(list(CEILING_HEADERS), ceiling_rows(report.ceiling), left=0))
    for caption, figure in ceiling_figures(report.ceiling, report.within_reach):
        parts.append(_img(figure, caption))
    parts.append("<h3>Success against the ceiling, and success within reach</h3>")
    parts.append(_table(list(REACH_HEADERS), reach_rows(report.ceiling, report.within_reach), left=0))
    return parts


POSES_SHOWN = 3  # pose figures on the page per cell: its worst-solved instances; the others are linked
_POSES_LINKS = "Final poses of the other instances"


def worst_solved_instances(runs) -> tuple:
    """Which ok runs' pose figures the page shows: those of the POSES_SHOWN instances of each (map, problem) with
    the lowest success rate over all their runs (ties: by instance id); and per cell the file stems of the
    others' pose figures (report.poses' names, which `slambench plot --kind poses` writes under plots/)."""
    rate = runs.assign(_success=run_succeeded(runs))
    rates = rate.groupby(["map", "problem", "instance"], sort=True)["_success"].mean().reset_index()
    rates = rates.sort_values(["map", "problem", "_success", "instance"], kind="stable")
    chosen = rates.groupby(["map", "problem"], sort=False).head(POSES_SHOWN)
    keys = set(zip(chosen["map"], chosen["problem"], chosen["instance"], strict=True))
    shown = [key in keys for key in zip(runs["map"], runs["problem"], runs["instance"], strict=True)]
    shown = pd.Series(shown, index=runs.index).reindex(runs.index[runs["status"] == "ok"]).to_numpy()
    linked: dict = {}
    for row in rates.itertuples():
        if (row.map, row.problem, row.instance) not in keys:
            stem = f"{row.map}_{row.instance}_{row.problem}" if row.instance != row.map else f"{row.map}_{row.problem}"
            linked.setdefault((row.map, row.problem), []).append(file_slug(stem + "_poses"))
    return shown, linked


def _comparisons_html(pairs, comparisons) -> list[str]:
    """A cell's p-value matrix and critical-difference diagram, and the table of its significant pairs."""
    from slambench.report.comparisons import SIGNIFICANCE, significant_pairs

    parts = []
    for _, caption, figure in comparisons.figures if comparisons is not None else []:
        parts.append(f"<h3>{_e(caption)}</h3>{_img(figure, caption)}")
    if not pairs.empty:
        significant = significant_pairs(pairs)
        parts.append(
            f"<h3>Pairwise tests: the {len(significant)} of {len(pairs)} pairs with a Holm-corrected p &lt; "
            f"{SIGNIFICANCE:g} (every pair: pairwise.csv)</h3>"
        )
        if len(significant):
            parts.append(_table(list(PAIRWISE_HEADERS), pairwise_rows(significant), left=0))
    return parts


def _img(figure: Figure, caption: str) -> str:
    data = base64.b64encode(compressed_png(figure)).decode("ascii")
    return f'<img alt="{_e(caption)}" src="data:image/png;base64,{data}">'


def compressed_png(figure: Figure) -> bytes:
    """The figure as a palette PNG (256 colours, optimised) at HTML_DPI: a quarter of the RGBA PNG's bytes for
    line plots, which use a handful of colours, with no visible loss."""
    from PIL import Image

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=HTML_DPI)
    image = (
        Image.open(io.BytesIO(buffer.getvalue())).convert("RGB").quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    )
    out = io.BytesIO()
    image.save(out, format="png", optimize=True)
    return out.getvalue()


def _links(stems: list[str]) -> str:
    """Links to pose figures in plots/ (written by `slambench plot --kind poses`)."""
    links = ", ".join(f'<a href="plots/{_e(stem)}.png">{_e(stem)}</a>' for stem in stems)
    return f"<p>{len(stems)} more, in plots/ once <code>slambench plot --kind poses</code> has drawn them: {links}</p>"


def _machine_rows(report: Report) -> list[list[str]]:
    return [
        [str(row.map), str(row.problem), str(row.machine_cpu), str(row.machine_cores), str(row.runs)]
        + [
            f"{row.calibration_s:.3g} ({row.calibration_min_s:.3g}-{row.calibration_max_s:.3g})"
            if row.calibration_s == row.calibration_s
            else "unknown"
        ]
        + ["yes" if row.flagged else ""]
        for row in report.machines.itertuples()
    ]


def _table(headers: list[str], rows: list[list[str]], *, left: int) -> str:
    def cell(tag: str, text: str, index: int) -> str:
        return f"<{tag}{' class=left' if index == left else ''}>{_e(text)}</{tag}>"

    head = "<tr>" + "".join(cell("th", h, i) for i, h in enumerate(headers)) + "</tr>"
    body = "".join("<tr>" + "".join(cell("td", c, i) for i, c in enumerate(row)) + "</tr>" for row in rows)
    return f"<table><thead>{head}</thead><tbody>{body}</tbody></table>"


def _notes_html(report: Report, objective: str) -> str:
    success = f"{report.success.translation_m:g} m and {report.success.rotation_deg:g} degrees"
    return _notes_list(BENCHMARK_NOTES.format(success=success, objective=objective))


def _notes_list(text: str) -> str:
    """Notes written as an introduction and a Markdown list, as HTML (bold kept)."""
    lines = text.strip().splitlines()
    first = next((index for index, line in enumerate(lines) if line.startswith("- ")), len(lines))
    items, current = [], None
    for line in lines[first:]:
        if line.startswith("- "):
            current = [line[2:]]
            items.append(current)
        elif current is not None:
            current.append(line.strip())
    bold = re.compile(r"\*\*(.+?)\*\*")
    rendered = [bold.sub(r"<b>\1</b>", _e(" ".join(item))) for item in items]
    intro = " ".join(line.strip() for line in lines[:first])
    return f"<p>{_e(intro)}</p><ul>" + "".join(f"<li>{item}</li>" for item in rendered) + "</ul>"


def _anchor(map_name: str, problem: str) -> str:
    return re.sub(r"[^A-Za-z0-9-]+", "-", f"{map_name}-{problem}")


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)
