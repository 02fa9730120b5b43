"""The localisation ECDFs of a sequential results folder (`slambench plot --kind ecdf`): per problem
(<problem>_localise_ecdf), over all maps, windows and seeds, the fraction of the runs localised against the distance
travelled (left) and against the CPU seconds of the method (right, log x), one line per method
(analysis.sequences.localise_ecdf: a run that never localised, or failed, never counts as localised).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from slambench.analysis.sequences import ECDF_AXES, localise_ecdf, run_figures
from slambench.report.style import algorithm_order, file_slug
from slambench.report.tracks import line_color

ECDF_SIZE_IN = (13.0, 4.8)
LINE_STYLES = ("-", "--", "-.", ":")  # the ECDFs' lines, in the methods' order: equal steps stay apart
CPU_START_S = 1e-3  # where the CPU axis starts when no run localised


def ecdf_figures(runs: pd.DataFrame, *, reference_seconds: bool = False) -> list[tuple[str, Figure]]:
    """(file stem, figure) per problem: <problem>_localise_ecdf, the fraction of (window x seed) runs localised
    against the distance travelled (left) and the CPU seconds (right, log x), one line per method, over all maps."""
    figures = []
    for problem, rows in runs.groupby("problem", sort=True):
        figure = ecdf_figure(rows, str(problem), reference_seconds=reference_seconds)
        figures.append((f"{file_slug(problem)}_localise_ecdf", figure))
    return figures


def ecdf_figure(runs: pd.DataFrame, problem: str, *, reference_seconds: bool = False) -> Figure:
    """The two ECDF panels of one problem's runs (analysis.sequences.localise_ecdf); reference_seconds: the CPU
    seconds are in units of the machines' calibration (--per-reference-second)."""
    figure = Figure(figsize=ECDF_SIZE_IN, dpi=150, layout="constrained")
    distance_axes, cpu_axes = figure.subplots(1, 2)
    figures = run_figures(runs)
    longest = float(pd.to_numeric(runs.get("travelled_m"), errors="coerce").max()) if "travelled_m" in runs else 0.0
    longest = longest if np.isfinite(longest) and longest > 0 else 20.0
    by_axis = {axis: localise_ecdf(runs, axis) for axis in ECDF_AXES}
    finite_cpu = figures["cpu_to_localise"].to_numpy(dtype=float)
    finite_cpu = finite_cpu[np.isfinite(finite_cpu) & (finite_cpu > 0)]
    cpu_start = float(finite_cpu.min()) / 2.0 if finite_cpu.size else CPU_START_S
    cpu_end = float(pd.to_numeric(runs.get("cpu_s"), errors="coerce").max()) if "cpu_s" in runs else np.nan
    cpu_end = max(cpu_end if np.isfinite(cpu_end) else 0.0, float(finite_cpu.max()) if finite_cpu.size else 0.0)
    cpu_end = max(cpu_end * 1.2, cpu_start * 100.0)
    for order, algorithm in enumerate(algorithm_order(runs["algorithm"])):
        color = line_color(algorithm)
        # equal steps of two methods overlap: the earlier drawn wider and each in its own dash, both stay visible
        style = {"color": color, "ls": LINE_STYLES[order % len(LINE_STYLES)], "lw": max(3.0 - 0.6 * order, 1.2)}
        group = figures[figures["algorithm"] == algorithm]
        n, localised = len(group), int(group["did_localise"].sum())
        label = f"{algorithm} (n={n} runs, {localised / n:.0%} localised)"
        panels = ((distance_axes, "distance", 0.0, longest), (cpu_axes, "cpu", cpu_start, cpu_end))
        for axes, axis, start, end in panels:
            points = by_axis[axis]
            points = points[points["algorithm"] == algorithm].dropna(subset=["x"])
            x = np.concatenate([[start], points["x"].to_numpy(dtype=float), [end]])
            y = np.concatenate([[0.0], points["fraction"].to_numpy(dtype=float), [localised / n]])
            x[1:-1] = np.maximum(x[1:-1], start)
            axes.step(x, y, where="post", label=label if axis == "distance" else None, **style)
    distance_axes.set_xlim(-0.02 * longest, longest * 1.02)
    distance_axes.set_xlabel("distance travelled since the window's first scan (m)")
    cpu_axes.set_xscale("log")
    cpu_axes.set_xlim(cpu_start, cpu_end)
    cpu_axes.xaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))  # 0.01, 0.1, 1, 10
    unit = "reference seconds of CPU" if reference_seconds else "CPU seconds"
    cpu_axes.set_xlabel(f"{unit} of the method since the window's first scan (log scale)")
    for axes in (distance_axes, cpu_axes):
        axes.set_ylim(-0.02, 1.02)
        axes.set_ylabel("fraction of (window x seed) runs localised")
        axes.grid(True, which="both", alpha=0.3)
    maps = runs["map"].nunique()
    windows = runs.groupby("map")["instance"].nunique().sum()
    figure.suptitle(
        f"{problem} problem: how soon each method localises, over {windows} windows of {maps} "
        f"map{'s' if maps != 1 else ''} and every seed\n"
        "a run that never localised (or failed) is never counted, so a line ends at its method's localised share",
        fontsize=10,
    )
    figure.legend(loc="outside lower center", ncols=min(4, runs["algorithm"].nunique()), frameon=False, fontsize=9)
    return figure
