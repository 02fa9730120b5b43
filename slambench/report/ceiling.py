"""The ceiling figure (issue 19): per (map, problem), the ceiling of each kernel (a bar: the share of instances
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
BAR_COLOR = "#d0d0d0"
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
    maps = sorted(ceiling["map"].unique())
    problems = sorted(ceiling["problem"].unique())
    kernels = kernel_order(ceiling["kernel"])
    algorithms = algorithm_order(within_reach["algorithm"])
    figure = Figure(figsize=(CELL_SIZE_IN[0] * len(problems) + 1.8, CELL_SIZE_IN[1] * len(maps) + 0.6),
                    layout="constrained")  # fmt: skip
    grid = np.atleast_2d(figure.subplots(len(maps), len(problems), sharey=True, squeeze=False))
    width = 0.8
    step = width / (len(algorithms) + 1)
    for row, map_name in enumerate(maps):
        for column, problem in enumerate(problems):
            axes = grid[row, column]
            cell = ceiling[(ceiling["map"] == map_name) & (ceiling["problem"] == problem)].set_index("kernel")
            methods = within_reach[(within_reach["map"] == map_name) & (within_reach["problem"] == problem)]
            for x, kernel in enumerate(kernels):
                if kernel not in cell.index:
                    continue
                entry = cell.loc[kernel]
                axes.bar(x, entry["ceiling"], width=width, color=BAR_COLOR, edgecolor="#808080", zorder=1,
                         label="ceiling (E* at the truth)" if x == 0 else None)  # fmt: skip
                axes.errorbar(x, entry["ceiling"], yerr=_yerr(entry), color="#404040", capsize=6, lw=1.2, zorder=2)
                axes.text(x, 1.02, f"{entry['reachable']}/{entry['instances']}", ha="center", va="bottom", fontsize=8)
                rows = methods[methods["kernel"] == kernel].set_index("algorithm")
                for index, algorithm in enumerate(algorithms):
                    if algorithm not in rows.index:
                        continue
                    method = rows.loc[algorithm]
                    offset = x - width / 2 + step * (index + 1)
                    axes.errorbar(offset, method["success"], yerr=_yerr(method), fmt="o", ms=6, capsize=2, lw=1,
                                  color=algorithm_color(algorithm), markeredgecolor="white", zorder=3,
                                  label=algorithm if x == 0 else None)  # fmt: skip
            axes.set_xticks(range(len(kernels)), kernels)
            axes.set_xlim(-0.6, len(kernels) - 0.4)
            axes.set_ylim(0.0, 1.12)
            axes.set_yticks(np.linspace(0.0, 1.0, 6))
            axes.grid(True, axis="y", alpha=0.3)
            axes.set_title(f"{map_name} map, {problem} problem", fontsize=10)
            if column == 0:
                axes.set_ylabel("share of instances / runs")
    handles, labels = [], []
    for axes in grid.flat:
        for handle, label in zip(*axes.get_legend_handles_labels(), strict=True):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    figure.legend(handles, labels, loc="outside right upper", frameon=False, fontsize=9)
    figure.suptitle(
        "ceiling of each kernel: share of instances whose certified optimum E* is within the success thresholds\n"
        "of the truth (bars, Wilson 95%; n/N above), and each method's success under that kernel (markers)",
        fontsize=10,
    )
    return figure


def _yerr(entry: pd.Series) -> np.ndarray:
    value = entry["ceiling"] if "ceiling" in entry.index else entry["success"]
    return np.array([[max(value - entry["low"], 0.0)], [max(entry["high"] - value, 0.0)]])
