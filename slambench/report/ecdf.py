"""Runtime ECDFs (`slambench plot --kind ecdf`): the fraction of (instance, seed, target) triples hit against
evaluations, log x axis, one line per algorithm; one figure per (map, problem) and one over all cells."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from slambench.report.style import algorithm_color, algorithm_order

ECDF_SIZE_IN = (8.5, 5.0)


def ecdf_points(hits: pd.DataFrame, end: float) -> tuple[np.ndarray, np.ndarray]:
    """x (evaluations) and y (fraction of the triples hit by then) of a step ECDF from 1 evaluation to `end`."""
    times = np.sort(hits.loc[hits["hit"], "hitting_evaluations"].to_numpy(dtype=float))
    fraction = np.arange(1, times.size + 1) / max(len(hits), 1)
    x = np.concatenate([[1.0], times, [max(end, times[-1] if times.size else 1.0)]])
    y = np.concatenate([[0.0], fraction, [fraction[-1] if fraction.size else 0.0]])
    return x, y


def ecdf_figure(hits: pd.DataFrame, title: str, target_names: list[str]) -> Figure:
    """One ECDF line per algorithm of `hits` (targets.hitting_times rows), n triples in the legend, the targets
    in the caption below the axes."""
    figure = Figure(figsize=ECDF_SIZE_IN, dpi=150, layout="constrained")
    axes = figure.add_subplot()
    end = float(hits["end_evaluations"].max()) if len(hits) else 1.0
    for algorithm in algorithm_order(hits["algorithm"]):
        rows = hits[hits["algorithm"] == algorithm]
        x, y = ecdf_points(rows, float(rows["end_evaluations"].max()))  # each line ends where its runs ended
        label = f"{algorithm} (n={len(rows)} triples, {rows['hit'].mean():.0%} hit)"
        axes.step(x, y, where="post", color=algorithm_color(algorithm), lw=1.8, label=label)
    axes.set_xscale("log")
    axes.set_xlim(1.0, max(end, 10.0))
    axes.set_ylim(-0.02, 1.02)
    axes.set_xlabel("evaluations of E (cumulative, log scale)")
    axes.set_ylabel("fraction of (instance, seed, target)\ntriples hit")
    axes.set_title(title)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(loc="upper left", frameon=False, fontsize=9)
    figure.supxlabel("targets: " + "; ".join(target_names), fontsize=8, wrap=True)
    return figure


def ecdf_figures(hits: pd.DataFrame, target_names: list[str]) -> list[tuple[str, Figure]]:
    """(file stem, figure) per (map, problem) cell and one over all cells."""
    figures = []
    for (map_name, problem), cell in hits.groupby(["map", "problem"], sort=True):
        names = [name for name in target_names if name in set(cell["target"])]
        title = f"{map_name} map, {problem} problem: runtime ECDF over instances, seeds and targets"
        figures.append((f"{map_name}_{problem}_ecdf", ecdf_figure(cell, title, names)))
    names = [name for name in target_names if name in set(hits["target"])]
    cells = hits.groupby(["map", "problem"]).ngroups
    figures.append(("all_ecdf", ecdf_figure(hits, f"all {cells} (map, problem) cells: runtime ECDF", names)))
    return figures
