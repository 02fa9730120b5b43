"""Final poses on the map (`slambench plot --kind poses`): per (map, instance, problem), where every run ended
(one colour per algorithm), the ground truth and, where known, the certified optimum E*'s pose. Left the whole
map, right a close-up around the truth, so that both the failures far away and the near misses are visible."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from slambench.errors import SlambenchError
from slambench.report.style import algorithm_color, algorithm_order

POSES_SIZE_IN = (13.0, 6.0)
CLOSE_UP_M = 1.5  # half-width of the close-up around the truth
HEADING_M = 0.6  # length of a heading tick in the whole-map panel (scaled in the close-up)


def instance_maps(grid: dict | None, folder: Path) -> dict[tuple[str, str], object]:
    """(map entry name, instance id) -> its MapData, for every instance of the grid's map entries that loads;
    an entry that cannot be loaded here (a file moved, say) is left out and its figures are drawn without map."""
    from slambench.answers.truth import CheckedTruth
    from slambench.maps import load_map, parse_entry
    from slambench.maps.suites import instances

    maps = {}
    for entry in (grid or {}).get("maps") or []:
        try:
            entry = parse_entry(entry)
            for instance in instances(entry, folder, CheckedTruth()):  # a checked suite's own instances
                maps[(entry.name, instance.id)] = load_map(instance.entry, folder)
        except (SlambenchError, OSError, ValueError):
            continue
    return maps


def poses_figure(runs: pd.DataFrame, map_data, title: str) -> Figure:
    """`runs`: the ok runs of one (map, instance, problem); map_data: its MapData or None."""
    figure = Figure(figsize=POSES_SIZE_IN, dpi=150, layout="constrained")
    whole, close = figure.subplots(1, 2, gridspec_kw={"width_ratios": [1.6, 1.0]})
    truth = None if map_data is None else np.asarray(map_data.truth, dtype=float)
    for axes, tick in ((whole, HEADING_M), (close, CLOSE_UP_M / 6.0)):
        if map_data is not None:
            points = map_data.map_points
            axes.scatter(points[:, 0], points[:, 1], s=0.3, color="#b0b0b0", rasterized=True, zorder=1)
        for algorithm in algorithm_order(runs["algorithm"]):
            rows = runs[runs["algorithm"] == algorithm]
            color = algorithm_color(algorithm)
            x, y, alpha = (rows[c].to_numpy(dtype=float) for c in ("x", "y", "alpha"))
            label = f"{algorithm} (n={len(rows)}, successes {int(rows['success'].astype(bool).sum())})"
            axes.scatter(x, y, s=22, color=color, edgecolor="white", linewidth=0.4, zorder=3, label=label)
            # one collection of heading ticks, not a line per run: 10,000 runs' lines took 27 s to draw
            ticks = np.stack(
                [np.stack([x, y], axis=1), np.stack([x + tick * np.cos(alpha), y + tick * np.sin(alpha)], axis=1)],
                axis=1,
            )
            axes.add_collection(LineCollection(ticks, colors=color, linewidths=1.0, zorder=3))
        if truth is not None:
            # Hollow, under the runs, so that the successful runs' poses stay visible on it.
            axes.scatter(*truth[:2], marker="*", s=320, facecolor="none", edgecolor="black", linewidth=1.3, zorder=2,
                         label="ground truth")  # fmt: skip
            axes.plot([truth[0], truth[0] + 2 * tick * np.cos(truth[2])],
                      [truth[1], truth[1] + 2 * tick * np.sin(truth[2])], color="black", lw=1.5, zorder=2)  # fmt: skip
        optimum = runs[["optimum_x", "optimum_y"]].dropna()
        if not optimum.empty:
            axes.scatter(optimum["optimum_x"].iloc[0], optimum["optimum_y"].iloc[0], marker="X", s=160,
                         color="#e6007e", edgecolor="white", zorder=6, label="E* pose (certified optimum)")  # fmt: skip
        axes.set_aspect("equal", adjustable="box")
        axes.grid(True, alpha=0.25)
        axes.set_xlabel("x (m)")
        axes.set_ylabel("y (m)")
    if truth is not None:
        close.set_xlim(truth[0] - CLOSE_UP_M, truth[0] + CLOSE_UP_M)
        close.set_ylim(truth[1] - CLOSE_UP_M, truth[1] + CLOSE_UP_M)
        close.set_title(f"close-up: {CLOSE_UP_M:g} m around the truth", fontsize=10)
    whole.set_title("whole map" + ("" if map_data is not None else " (map not available: poses only)"), fontsize=10)
    close.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, fontsize=8)
    figure.suptitle(title + "\nfinal best-so-far pose of every run (ticks: heading)")
    return figure


def poses_figures(ok_runs: pd.DataFrame, grid: dict | None, folder: Path) -> list[tuple[str, Figure]]:
    """(file stem, figure) per (map, instance, problem) of the ok runs."""
    maps = instance_maps(grid, folder)
    figures = []
    for (map_name, instance, problem), rows in ok_runs.groupby(["map", "instance", "problem"], sort=True):
        map_data = maps.get((map_name, instance))
        label = f"{map_name} map" + (f", instance {instance}" if instance != map_name else "")
        stem = f"{map_name}_{instance}_{problem}_poses" if instance != map_name else f"{map_name}_{problem}_poses"
        figures.append((stem, poses_figure(rows, map_data, f"{label}, {problem} problem")))
    return figures
