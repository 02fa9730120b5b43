"""Figures of a results folder: mean curves with bootstrap bands, and box plots of the final results.

Figures are built on matplotlib's object API (Figure, no pyplot), so nothing needs a display, no global state
is touched, and figures are freed with their last reference; the canvas is Agg for PNG and the vector backends
for SVG and PDF. Every algorithm label keeps one colour in every figure (see algorithm_color).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter, MaxNLocator, NullLocator, ScalarFormatter

from slambench.analysis.curves import curves
from slambench.analysis.kernel_cells import split_by_kernel
from slambench.analysis.load import CELL, METRICS, X_AXES, check_option, load_results
from slambench.analysis.sequences import is_sequential_folder
from slambench.errors import SlambenchError
from slambench.report.style import DPI, algorithm_color, algorithm_order, file_slug, save_figure

FORMATS = ("png", "svg", "pdf")
CURVE_SIZE_IN = (8.0, 4.8)
BOXPLOT_SIZE_IN = (10.0, 4.8)
Y_CLIP_PERCENTILE = 98.0

X_LABELS = {
    "generation": "generation",
    "evaluations": "evaluations of E (cumulative)",
    "seconds": "wall-clock time since the run's setup (s)",
}
Y_LABELS = {
    "best": "best E of the generation (m$^2$)\nsum of squared distances, lower is better",
    "best-so-far": "best E so far (m$^2$)\nsum of squared distances, lower is better",
    "translation-error": "translation error of the best-so-far pose (m)\nlower is better",
}
METRIC_TITLES = {
    "best": "best error of each generation",
    "best-so-far": "best error so far",
    "translation-error": "translation error of the best-so-far pose",
}


KINDS = ("curves", "boxplot", "ecdf", "poses", "ceiling", "comparisons", "sensitivity", "tracks")


def plot_folder(
    folder: Path,
    *,
    x: str = "generation",
    metric: str = "best",
    fmt: str = "png",
    log: bool = False,
    kind: str | None = None,
    replays: Callable | None = None,
) -> list[Path]:
    """Write the figures of a results folder into folder/plots/ and return the paths written.

    kind None (the default): the curves and the box plots. "curves":
    <map>_<problem>_<metric>_<x>.<fmt> per (map, problem) cell; "boxplot": <map>_<problem>_final_boxplot.<fmt>;
    "ecdf": <map>_<problem>_ecdf.<fmt> per cell and all_ecdf.<fmt> (slambench.report.ecdf) against evaluations,
    or with x "seconds" <map>_<problem>_ecdf_seconds.<fmt> and all_ecdf_seconds.<fmt> against CPU seconds; "poses":
    <map>_<instance>_<problem>_poses.<fmt> per (map, instance, problem), <map>_<problem>_poses.<fmt> where the
    map entry is its only instance (slambench.report.poses); "ceiling": ceiling.<fmt>, the ceiling of each kernel
    and each method's success against it (slambench.report.ceiling; none without a certified optimum);
    "comparisons": <map>_<problem>_pairwise.<fmt> (the p-value matrix of the pairwise tests) and
    <map>_<problem>_critical_difference.<fmt> (Demšar's diagram) per cell, the figures `slambench report` also
    writes as PNG (slambench.report.comparisons); "sensitivity": `folder` is a tuning folder (slambench tune's
    OUT, or one method's OUT/LABEL) and each method gets LABEL/plots/sensitivity.<fmt> (report.sensitivity).
    With several kernels each <problem> is "<problem> (<kernel>)"
    (analysis.kernel_cells). A sequential folder (problems tracking, kidnapped) has its own figures
    (report.tracks): kind None both, "ecdf" <problem>_localise_ecdf.<fmt>, "tracks" <map>_<problem>_tracks.<fmt>
    (`replays`: run id -> the replay that gives a track panel its candidates, None: drawn without).
    """
    check_option(x, X_AXES, "--x")
    check_option(metric, METRICS, "--metric")
    check_option(fmt, FORMATS, "--format")
    if kind is not None:
        check_option(kind, KINDS, "--kind")
    folder = Path(folder)
    if kind != "sensitivity" and is_sequential_folder(folder):
        from slambench.report.sequence_plots import plot_sequences

        return plot_sequences(folder, kind=kind, fmt=fmt, replays=replays)
    if kind == "tracks":
        raise SlambenchError("--kind tracks draws a sequential folder (problems tracking, kidnapped)", key="--kind")
    if kind == "sensitivity":
        from slambench.report.sensitivity import FIGURE_STEM, sensitivity_figures

        written = []
        for plots_folder, figure in sensitivity_figures(folder):
            plots_folder.mkdir(exist_ok=True)
            written.append(save_figure(figure, plots_folder / f"{FIGURE_STEM}.{fmt}"))
        return written
    # the ECDFs read one row per run (analysis.tables.build_report): no generations unless they are needed
    results = split_by_kernel(load_results(folder, generations=kind not in ("ecdf", "comparisons")))
    plots = folder / "plots"
    figures = []
    if kind in (None, "curves"):
        figures += curve_figures(results, metric=metric, x=x, log=log)
    if kind in (None, "boxplot"):
        figures += boxplot_figures(results, log=log)
    if kind == "ecdf":
        from slambench.analysis.tables import build_report
        from slambench.report.ecdf import ecdf_figures

        report = build_report(folder)
        ecdf_x = "seconds" if x == "seconds" else "evaluations"  # the ECDF's axes: --x seconds, else evaluations
        figures += ecdf_figures(report.hits, [target.name for target in report.targets], ecdf_x)
    if kind == "comparisons":
        from slambench.analysis.tables import build_report
        from slambench.report.comparisons import comparison_figures

        cells = comparison_figures(build_report(folder)).values()
        figures += [(stem, figure) for cell in cells for stem, _, figure in cell.figures]
    if kind == "poses":
        from slambench.report.poses import poses_figures
        from slambench.store.folder import ResultsFolder

        figures += poses_figures(results.ok_runs, ResultsFolder(folder).read_grid(), folder)
    if kind == "ceiling":
        from slambench.analysis.tables import build_report
        from slambench.report.ceiling import ceiling_figures

        report = build_report(folder)
        figures += ceiling_figures(report.ceiling, report.within_reach)
    plots.mkdir(exist_ok=True)
    return [save_figure(figure, plots / f"{file_slug(stem)}.{fmt}") for stem, figure in figures]


def curve_figures(results, *, metric: str, x: str, log: bool) -> list[tuple[str, Figure]]:
    """(file stem, figure) of the mean curves, per (map, problem) cell."""
    curve_table = curves(results, metric=metric, x=x)
    truth = results.runs.groupby(CELL)["truth_error"].median()
    figures = []
    for (map_name, problem), cell in curve_table.groupby(CELL, sort=True):
        reference = truth.get((map_name, problem)) if metric != "translation-error" else None
        figure = curve_figure(cell, map_name, problem, metric=metric, x=x, log=log, truth_error=reference)
        figures.append((f"{file_slug(map_name)}_{file_slug(problem)}_{metric}_{x}", figure))
    return figures


def boxplot_figures(results, *, log: bool) -> list[tuple[str, Figure]]:
    """(file stem, figure) of the final results' box plots, per (map, problem) cell."""
    truth = results.runs.groupby(CELL)["truth_error"].median()
    figures = []
    for (map_name, problem), cell in results.runs.groupby(CELL, sort=True):
        figure = boxplot_figure(cell, map_name, problem, log=log, truth_error=truth.get((map_name, problem)))
        figures.append((f"{file_slug(map_name)}_{file_slug(problem)}_final_boxplot", figure))
    return figures


def curve_figure(
    cell: pd.DataFrame,
    map_name: str,
    problem: str,
    *,
    metric: str,
    x: str,
    log: bool = False,
    truth_error: float | None = None,
) -> Figure:
    """One (map, problem) cell of `analysis.curves`: each algorithm's mean curve and band, legend with n runs.

    Linear y-axis: from 0 to the 98th percentile of all plotted mean values, raised if needed so that every
    algorithm's final mean stays visible. That keeps the first generations (or one diverging curve or band)
    from flattening everything else; the figure says so when it clips. `log` shows the full range instead.
    """
    figure = Figure(figsize=CURVE_SIZE_IN, dpi=DPI, layout="constrained")
    axes = figure.add_subplot()
    finals = []
    carried = False
    for algorithm in algorithm_order(cell["algorithm"]):
        rows = cell[cell["algorithm"] == algorithm]
        if not (rows["n_running"].to_numpy() > 0).any():
            continue  # no point on this axis: a method that counts no evaluations, on the evaluations axis
        color = algorithm_color(algorithm)
        label = f"{algorithm} (n={rows['n_runs'].iloc[0]})"
        # Solid while some run is still going, dashed once all have stopped (ICP) and values are carried forward.
        last_running = int(np.flatnonzero(rows["n_running"].to_numpy() > 0)[-1])
        running, stopped = rows.iloc[: last_running + 1], rows.iloc[last_running:]
        axes.plot(running["x"], running["mean"], color=color, lw=1.8, label=label)
        if len(stopped) > 1:
            axes.plot(stopped["x"], stopped["mean"], color=color, lw=1.2, linestyle="--")
            carried = True
        axes.fill_between(rows["x"], rows["low"], rows["high"], color=color, alpha=0.15, linewidth=0)
        finals.append(rows["mean"].dropna().iloc[-1])
    if carried:
        axes.plot([], [], color="#555555", lw=1.2, linestyle="--", label="all runs stopped:\nfinal values carried")
    if truth_error is not None and np.isfinite(truth_error):
        axes.axhline(truth_error, color="#555555", linestyle=":", linewidth=1.2, label="E at ground truth (exact)")
    if log:
        _log_y(axes)
    else:
        means = cell["mean"].dropna().to_numpy()
        top = 1.05 * max(np.percentile(means, Y_CLIP_PERCENTILE), max(finals))
        axes.set_ylim(0.0, top)
        if np.nanmax(cell["high"].to_numpy()) > top:
            # In the legend, outside the axes, so the note can never cover a curve.
            note = f"y-axis clipped at the\n{Y_CLIP_PERCENTILE:g}th percentile of the\nmeans; --log shows all"
            axes.plot([], [], " ", label=note)
    axes.set_xlim(cell["x"].min(), cell["x"].max())
    if x != "seconds":
        axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes.set_xlabel(X_LABELS[x])
    axes.set_ylabel(Y_LABELS[metric])
    axes.set_title(f"{map_name} map, {problem} problem: {METRIC_TITLES[metric]}\nmean over seeds, 95% bootstrap band")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    return figure


def boxplot_figure(
    cell_runs: pd.DataFrame, map_name: str, problem: str, *, log: bool = False, truth_error: float | None = None
) -> Figure:
    """Final best error and final translation error of every ok run, per algorithm, side by side."""
    figure = Figure(figsize=BOXPLOT_SIZE_IN, dpi=DPI, layout="constrained")
    panels = figure.subplots(1, 2)
    ok = cell_runs[cell_runs["status"] == "ok"]
    order = algorithm_order(cell_runs["algorithm"])
    failed = cell_runs[cell_runs["status"] != "ok"].groupby("algorithm").size()
    tick_labels = [
        f"{a}\nn={int((ok['algorithm'] == a).sum())}" + (f", {failed[a]} failed" if a in failed else "") for a in order
    ]
    jitter = np.random.default_rng(0)  # fixed: the same folder draws the same figure
    for axes, column, ylabel in (
        (panels[0], "best_error", "final best E (m$^2$), lower is better"),
        (panels[1], "translation_error_m", "final translation error (m), lower is better"),
    ):
        samples = [ok.loc[ok["algorithm"] == a, column].to_numpy(dtype=float) for a in order]
        positions = np.arange(1, len(order) + 1)
        boxes = axes.boxplot(
            samples, positions=positions, widths=0.55, patch_artist=True, showfliers=False,
            medianprops={"color": "black"},
        )  # fmt: skip
        for box, algorithm in zip(boxes["boxes"], order, strict=True):
            box.set_facecolor(algorithm_color(algorithm))
            box.set_alpha(0.35)
        for position, values, algorithm in zip(positions, samples, order, strict=True):
            offsets = jitter.uniform(-0.15, 0.15, values.size)
            axes.scatter(position + offsets, values, s=14, color=algorithm_color(algorithm), zorder=3)
        axes.set_xticks(positions, tick_labels)
        axes.set_ylabel(ylabel)
        axes.grid(True, axis="y", alpha=0.3)
        if log:
            _log_y(axes)
    if truth_error is not None and np.isfinite(truth_error):
        panels[0].axhline(truth_error, color="#555555", linestyle=":", linewidth=1.2, label="E at ground truth")
        panels[0].legend(loc="best", frameon=False, fontsize=8)
    figure.suptitle(f"{map_name} map, {problem} problem: final results over seeds (ok runs; dots are runs)")
    return figure


def _log_y(axes) -> None:
    """Log y-axis (call after drawing). Over less than a decade there is no power of ten to label, and
    matplotlib's minor labels all read alike (4e-01), so plain linear-spaced labels are placed instead."""
    axes.set_yscale("log", nonpositive="clip")
    low, high = axes.dataLim.y0, axes.dataLim.y1
    if low > 0 and high / low < 10.0:
        axes.yaxis.set_major_locator(MaxNLocator(6))
        axes.yaxis.set_major_formatter(ScalarFormatter(useOffset=False))
        axes.yaxis.set_minor_locator(NullLocator())
    else:
        axes.yaxis.set_major_formatter(LogFormatter())  # "1000", "0.01" rather than 10^3, 10^-2
