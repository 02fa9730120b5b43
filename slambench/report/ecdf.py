"""Runtime ECDFs (`slambench plot --kind ecdf`): the fraction of (instance, seed, target) triples hit against
evaluations (or, `--x seconds`, CPU seconds of the search), log x axis, one line per algorithm; one figure per
(map, problem) and one over all cells."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from slambench.report.style import algorithm_color, algorithm_order
from slambench.store.legacy import require_cpu_s

ECDF_SIZE_IN = (11.0, 5.0)  # the legend right of the axes: up to twenty methods, none hidden


@dataclass(frozen=True)
class EcdfAxis:
    """What an ECDF's x axis counts: targets.hitting_times' columns of the hit and of the run's end."""

    hitting: str
    end: str
    start: float  # where each line starts (at 0), unless a hit comes earlier
    label: str


ECDF_AXES = {
    "evaluations": EcdfAxis("hitting_evaluations", "end_evaluations", 1.0, "evaluations of E (cumulative, log scale)"),
    "seconds": EcdfAxis("hitting_cpu_s", "end_cpu_s", 1e-3, "CPU seconds of the search (cumulative, log scale)"),
}


def ecdf_points(hits: pd.DataFrame, end: float, x: str = "evaluations") -> tuple[np.ndarray, np.ndarray]:
    """x (evaluations, or CPU seconds for x "seconds") and y (fraction of the triples hit by then) of a step
    ECDF from the axis' start (1 evaluation, 1 ms; earlier if a hit is earlier) to `end`."""
    axis = ECDF_AXES[x]
    times = np.sort(hits.loc[hits["hit"], axis.hitting].to_numpy(dtype=float))
    fraction = np.arange(1, times.size + 1) / max(len(hits), 1)
    start = min(axis.start, times[0]) if times.size else axis.start
    x_values = np.concatenate([[start], times, [max(end, times[-1] if times.size else start)]])
    y = np.concatenate([[0.0], fraction, [fraction[-1] if fraction.size else 0.0]])
    return x_values, y


def ecdf_figure(hits: pd.DataFrame, title: str, target_names: list[str], x: str = "evaluations") -> Figure:
    """One ECDF line per algorithm of `hits` (targets.hitting_times rows), n triples in the legend, the targets
    in the caption below the axes."""
    axis = ECDF_AXES[x]
    figure = Figure(figsize=ECDF_SIZE_IN, dpi=150, layout="constrained")
    axes = figure.add_subplot()
    end = float(hits[axis.end].max()) if len(hits) else axis.start
    first = axis.start
    for algorithm in algorithm_order(hits["algorithm"]):
        rows = hits[hits["algorithm"] == algorithm]
        x_values, y = ecdf_points(rows, float(rows[axis.end].max()), x)  # each line ends where its runs ended
        first = min(first, x_values[0])
        label = f"{algorithm} (n={len(rows)} triples, {rows['hit'].mean():.0%} hit)"
        axes.step(x_values, y, where="post", color=algorithm_color(algorithm), lw=1.8, label=label)
        # a dot where the line ends: a method done in one evaluation (karto) is otherwise a line of no length
        axes.plot(x_values[-1:], y[-1:], "o", color=algorithm_color(algorithm), ms=4)
    axes.set_xscale("log")
    axes.set_xlim(first, max(end, 10.0 * first))
    axes.set_ylim(-0.02, 1.02)
    axes.set_xlabel(axis.label)
    axes.set_ylabel("fraction of (instance, seed, target)\ntriples hit")
    axes.set_title(title)
    axes.grid(True, which="both", alpha=0.3)
    figure.legend(loc="outside right upper", frameon=False, fontsize=9)
    figure.supxlabel("targets: " + "; ".join(target_names), fontsize=8, wrap=True)
    return figure


def ecdf_figures(hits: pd.DataFrame, target_names: list[str], x: str = "evaluations") -> list[tuple[str, Figure]]:
    """(file stem, figure) per (map, problem) cell and one over all cells; x "seconds": CPU seconds, which every
    ok run must have (store.legacy.require_cpu_s: a ResultsError otherwise)."""
    if x == "seconds":  # a failed run never hits: only the ok runs' seconds draw the lines
        ok = hits[~hits["failed"].astype(bool)] if "failed" in hits.columns else hits
        require_cpu_s(ok[ECDF_AXES[x].end] if ECDF_AXES[x].end in hits.columns else None)
    suffix = "_ecdf" if x == "evaluations" else f"_ecdf_{x}"
    figures = []
    for (map_name, problem), cell in hits.groupby(["map", "problem"], sort=True):
        names = [name for name in target_names if name in set(cell["target"])]
        title = f"{map_name} map, {problem} problem: runtime ECDF over instances, seeds and targets"
        figures.append((f"{map_name}_{problem}{suffix}", ecdf_figure(cell, title, names, x)))
    names = [name for name in target_names if name in set(hits["target"])]
    cells = hits.groupby(["map", "problem"]).ngroups
    figures.append((f"all{suffix}", ecdf_figure(hits, f"all {cells} (map, problem) cells: runtime ECDF", names, x)))
    return figures
