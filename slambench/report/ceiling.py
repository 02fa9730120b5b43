"""The ceiling figure: per (map, problem), the ceiling of each kernel (a bar: the share of instances
whose certified optimum is the truth, with its Wilson 95% interval) and each method's success under that kernel
(a marker with its interval, in the method's colour), so that a method's distance to the bar is how far it is
from what its objective allows, and the bars across kernels say which objective is best posed.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from slambench.report.style import algorithm_color, algorithm_order

CELL_SIZE_IN = (5.2, 3.6)
BAR_COLOR = "#e4e4e4"
BAND_COLOR = "#a0a0a0"
COLUMNS = 2  # cells per row of the figure
FIRST_KERNEL = "squared"  # the paper's E first, then the robust kernels by label


def ceiling_figures(ceiling: pd.DataFrame, within_reach: pd.DataFrame) -> list[tuple[str, Figure]]:
    """[("ceiling", figure)] from analysis.ceiling's tables; [] where no certified optimum is known."""
    if ceiling.empty:
        return []
    return [("ceiling", ceiling_figure(ceiling, within_reach))]


def kernel_order(kernels) -> list[str]:
    kernels = set(kernels)
    return [FIRST_KERNEL] * (FIRST_KERNEL in kernels) + sorted(kernels - {FIRST_KERNEL})


def ceiling_figure(ceiling: pd.DataFrame, within_reach: pd.DataFrame) -> Figure:
    cells = sorted(ceiling.groupby(["map", "problem"]).groups)
    kernels = kernel_order(ceiling["kernel"])
    algorithms = algorithm_order(within_reach["algorithm"])
    columns = min(COLUMNS, len(cells))
    rows = -(-len(cells) // columns)
    figure = Figure(figsize=(CELL_SIZE_IN[0] * columns + 0.6, CELL_SIZE_IN[1] * rows + 1.4), layout="constrained")
    grid = figure.subplots(rows, columns, squeeze=False)
    width = 0.8
    step = width / (len(algorithms) + 1)
    for index, (map_name, problem) in enumerate(cells):
        axes = grid.flat[index]
        cell = ceiling[(ceiling["map"] == map_name) & (ceiling["problem"] == problem)].set_index("kernel")
        methods = within_reach[(within_reach["map"] == map_name) & (within_reach["problem"] == problem)]
        for x, kernel in enumerate(kernels):
            if kernel not in cell.index:
                continue
            entry = cell.loc[kernel]
            left, right = x - width / 2, x + width / 2
            axes.bar(x, entry["ceiling"], width=width, color=BAR_COLOR, zorder=1)
            # the ceiling's interval as a band across the bar, its value as a line: the markers stay readable
            axes.fill_between([left, right], entry["low"], entry["high"], facecolor="none", edgecolor=BAND_COLOR,
                              hatch="///", lw=0, zorder=1.5, label="ceiling: 95% Wilson interval")  # fmt: skip
            axes.hlines(entry["ceiling"], left, right, color="#404040", lw=2, zorder=2,
                        label="ceiling: share of instances with E* at the truth")  # fmt: skip
            axes.text(x, 1.02, f"{entry['reachable']}/{entry['instances']} instances", ha="center", va="bottom",
                      fontsize=8)  # fmt: skip
            under = methods[methods["kernel"] == kernel].set_index("algorithm")
            for number, algorithm in enumerate(algorithms):
                if algorithm not in under.index:
                    continue
                method = under.loc[algorithm]
                axes.errorbar(left + step * (number + 1), method["success"], yerr=_yerr(method, "success"), fmt="o",
                              ms=6, capsize=2, lw=1, color=algorithm_color(algorithm), markeredgecolor="white",
                              zorder=3, label=f"{algorithm}: success (95% Wilson)")  # fmt: skip
        axes.set_xticks(range(len(kernels)), kernels)
        axes.set_xlim(-0.6, len(kernels) - 0.4)
        axes.set_ylim(0.0, 1.12)
        axes.set_yticks(np.linspace(0.0, 1.0, 6))
        axes.grid(True, axis="y", alpha=0.3)
        axes.set_title(f"{map_name} map, {problem} problem", fontsize=10)
        axes.set_ylabel("share of instances / of runs")
    for axes in list(grid.flat)[len(cells) :]:
        axes.set_visible(False)
    handles, labels = [], []
    for axes in grid.flat:
        for handle, label in zip(*axes.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    figure.legend(handles, labels, loc="outside lower center", ncols=3, frameon=False, fontsize=9)
    figure.suptitle(
        "ceiling of each kernel: the share of instances whose certified optimum E* is within the success\n"
        "thresholds of the truth (bars), and each method's success under that kernel (markers)",
        fontsize=10,
    )
    return figure


def _yerr(entry: pd.Series, column: str) -> np.ndarray:
    value = entry[column]
    return np.array([[max(value - entry["low"], 0.0)], [max(entry["high"] - value, 0.0)]])
