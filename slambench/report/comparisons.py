"""Figures that compare the methods of a cell at a glance: the matrix of pairwise p-values, and Demšar's
critical-difference diagram over instances."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from slambench.analysis.critical_difference import CriticalDifference
from slambench.report.style import algorithm_color

SIGNIFICANCE = 0.05
P_FLOOR = 1e-6  # the colour scale saturates here: -log10 p = 6
MATRIX_CELL_IN = 0.62


def pairwise_matrix_figure(pairs: pd.DataFrame, order: list[str], title: str) -> Figure:
    """Holm-corrected p-values of one cell's pairs: below the diagonal Fisher's test of the success counts, above it
    the log-rank test of the hitting times; colour -log10 p, the p-value written in each cell, a bold frame where
    p < SIGNIFICANCE. `pairs`: ranking.pairwise_tests rows of the cell; `order`: the cell's methods by rank."""
    k = len(order)
    index = {name: i for i, name in enumerate(order)}
    values = np.full((k, k), np.nan)
    for _, pair in pairs.iterrows():
        i, j = sorted((index[pair["algorithm_a"]], index[pair["algorithm_b"]]))
        values[j, i] = pair["p_success_holm"]  # below the diagonal: successes
        values[i, j] = pair["p_hitting_holm"]  # above it: hitting times
    size = max(4.5, MATRIX_CELL_IN * k + 2.4)
    figure = Figure(figsize=(size + 1.0, size), dpi=110, layout="constrained")
    axes = figure.add_subplot()
    strength = -np.log10(np.clip(values, P_FLOOR, 1.0))
    image = axes.imshow(
        np.ma.masked_invalid(strength), cmap="viridis", norm=Normalize(0.0, -np.log10(P_FLOOR)), origin="upper"
    )
    for i in range(k):
        for j in range(k):
            if i == j or np.isnan(values[i, j]):
                continue
            p = values[i, j]
            bright = strength[i, j] > 0.6 * -np.log10(P_FLOOR)
            axes.text(j, i, _p_text(p), ha="center", va="center", fontsize=7, color="black" if bright else "white",
                      fontweight="bold" if p < SIGNIFICANCE else "normal")  # fmt: skip
            if p < SIGNIFICANCE:
                axes.add_patch(_frame(j, i))
    axes.set_xticks(range(k), order, rotation=45, ha="right", fontsize=8)
    axes.set_yticks(range(k), order, fontsize=8)
    axes.set_title(title, fontsize=9)
    axes.set_xlabel("above the diagonal: hitting times (log-rank); below: successes (Fisher); Holm-corrected;\n"
                    f"framed: p < {SIGNIFICANCE:g}; rows and columns in rank order", fontsize=8)  # fmt: skip
    figure.colorbar(image, ax=axes, shrink=0.8, label="-log10 p (Holm)")
    return figure


def _p_text(p: float) -> str:
    return "1" if p >= 0.995 else f"{p:.2f}" if p >= 0.01 else f"{p:.0e}".replace("e-0", "e-")


def _frame(x: int, y: int):
    from matplotlib.patches import Rectangle

    return Rectangle((x - 0.5, y - 0.5), 1.0, 1.0, fill=False, edgecolor="red", lw=1.5)


def critical_difference_figure(result: CriticalDifference) -> Figure:
    """Demšar's diagram: the rank axis (1 = best, on the left), each method at its average rank with its name on
    the nearer side, and a thick bar joining the methods whose ranks differ by less than the Nemenyi critical
    difference (drawn to scale above the axis)."""
    k = len(result.algorithms)
    half = (k + 1) // 2
    height = 1.5 + 0.3 * half
    figure = Figure(figsize=(8.0, height), dpi=110, layout="constrained")
    axes = figure.add_subplot()
    axes.set_xlim(0.4, k + 0.6)
    axes.set_ylim(-(half * 0.55 + 0.4), 1.6)
    axes.axis("off")
    axes.hlines(0.0, 1.0, k, color="black", lw=1.0)
    for tick in range(1, k + 1):
        axes.vlines(tick, 0.0, 0.12, color="black", lw=1.0)
        axes.text(tick, 0.22, str(tick), ha="center", va="bottom", fontsize=8)
    for position, (name, rank) in enumerate(zip(result.algorithms, result.average_ranks, strict=True)):
        left = position < half
        row = position if left else k - 1 - position
        y = -(row + 1) * 0.55
        x_label = 0.5 if left else k + 0.5
        axes.plot([rank, rank, x_label], [0.0, y, y], color=algorithm_color(name), lw=1.2)
        axes.text(x_label + (-0.05 if left else 0.05), y, f"{name} ({rank:.2f})", ha="right" if left else "left",
                  va="center", fontsize=8)  # fmt: skip
    for bar, (i, j) in enumerate(result.groups()):
        y = -0.18 - 0.12 * bar
        axes.hlines(y, result.average_ranks[i] - 0.03, result.average_ranks[j] + 0.03, color="black", lw=3.0)
    axes.hlines(1.15, 1.0, 1.0 + result.critical_difference, color="black", lw=1.5)
    axes.text(1.0 + result.critical_difference / 2, 1.25, f"CD = {result.critical_difference:.2f}", ha="center",
              va="bottom", fontsize=8)  # fmt: skip
    axes.set_title(
        f"{result.map} map, {result.problem} problem: average ranks over {result.instances} instances "
        f"(Friedman p = {result.friedman_p:.2g}; Nemenyi, alpha {SIGNIFICANCE:g})",
        fontsize=9,
    )
    return figure


# ------------------------------------------------------------------------------- the report's comparison figures


@dataclass(frozen=True)
class CellComparisons:
    """A cell's comparison figures (each a file stem under plots/ and its figure) and its critical difference."""

    figures: list[tuple[str, str, Figure]]  # (file stem, caption, figure)
    critical: CriticalDifference | None


def comparison_figures(report) -> dict[tuple[str, str], CellComparisons]:
    """Per (map, problem) cell of an analysis.tables.Report: the p-value matrix of its pairwise tests (cells of
    two methods or more) and the critical-difference diagram (cells of 3 methods or more and 2 instances or
    more: analysis.critical_difference). Stems <map>_<problem>_pairwise and <map>_<problem>_critical_difference."""
    from slambench.analysis.critical_difference import critical_differences
    from slambench.report.style import file_slug

    criticals = {(result.map, result.problem): result for result in critical_differences(report.results.runs)}
    cells = {}
    for (map_name, problem), cell in report.ranking.groupby(["map", "problem"], sort=True):
        stem = f"{file_slug(map_name)}_{file_slug(problem)}"
        pairs = report.pairwise[(report.pairwise["map"] == map_name) & (report.pairwise["problem"] == problem)]
        figures = []
        if len(pairs):
            title = f"{map_name} map, {problem} problem: pairwise tests of the success target"
            figure = pairwise_matrix_figure(pairs, list(cell["algorithm"]), title)
            figures.append((f"{stem}_pairwise", "Pairwise tests (p-values, Holm-corrected)", figure))
        critical = criticals.get((str(map_name), str(problem)))
        if critical is not None:
            caption = "Critical-difference diagram over instances (Friedman, Nemenyi)"
            figures.append((f"{stem}_critical_difference", caption, critical_difference_figure(critical)))
        cells[(map_name, problem)] = CellComparisons(figures, critical)
    return cells


def significant_pairs(pairs: pd.DataFrame) -> pd.DataFrame:
    """The pairs whose Fisher or log-rank p-value (Holm-corrected) is below SIGNIFICANCE."""
    if pairs.empty:
        return pairs
    return pairs[(pairs["p_success_holm"] < SIGNIFICANCE) | (pairs["p_hitting_holm"] < SIGNIFICANCE)]
