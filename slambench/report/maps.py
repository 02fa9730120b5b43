"""Pictures of map entries: one map (points, the query scan at its ground-truth pose, the pose and the search
boxes), or a suite's contact sheet (each instance's scan on its map, titled with its id and degeneracy)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Rectangle  # noqa: E402

from slambench.geometry import transform_points  # noqa: E402
from slambench.maps import load_map  # noqa: E402
from slambench.search.problem import search_box  # noqa: E402


def draw_map(entry: str | Mapping[str, Any], out_path: Path, base_dir: str | Path = ".") -> Path:
    """Write a PNG of the map entry to `out_path` and return the path."""
    data = load_map(entry, base_dir)
    world_scan = transform_points(data.truth, data.scan_points)[0]
    figure, axes = plt.subplots(figsize=(9, 8), dpi=120)
    axes.scatter(*data.map_points.T, s=0.6, c="0.25", linewidths=0, label=f"map ({len(data.map_points)} points)")
    axes.scatter(*world_scan.T, s=1.5, c="tab:red", linewidths=0, label=f"scan at truth ({len(world_scan)} points)")
    for kind, colour in (("global", "tab:blue"), ("local", "tab:green")):
        lower, upper = search_box(data, kind)
        axes.add_patch(
            Rectangle(
                (lower[0], lower[1]),
                upper[0] - lower[0],
                upper[1] - lower[1],
                fill=False,
                edgecolor=colour,
                linewidth=1.0,
                linestyle="--",
                label=f"{kind} box, alpha in [{lower[2]:.2f}, {upper[2]:.2f}]",
            )
        )
    x, y, alpha = data.truth
    arrow = 0.04 * float(np.ptp(data.map_points[:, 0]))
    axes.arrow(x, y, arrow * np.cos(alpha), arrow * np.sin(alpha), width=arrow / 8, color="tab:orange", zorder=5)
    axes.plot([x], [y], "o", color="tab:orange", markersize=4, label=f"truth ({x:.2f}, {y:.2f}, {alpha:.2f})")
    axes.set_aspect("equal")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.set_title(f"{data.name}: {data.description}", fontsize=9)
    # Below the axes, so that it never hides part of the map.
    legend = axes.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=7, frameon=False)
    for handle in legend.legend_handles:
        if hasattr(handle, "set_sizes"):  # the point clouds: tiny dots on the map, readable in the legend
            handle.set_sizes([12.0])
    axes.grid(True, linewidth=0.3, alpha=0.5)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out_path, bbox_inches="tight")
    plt.close(figure)
    return out_path


def draw_suite(entry: Mapping[str, Any], out_path: Path, base_dir: str | Path = ".") -> Path:
    """Write a contact sheet of the suite `entry` to `out_path`: one panel per instance, around its scan."""
    from slambench.answers.truth import CheckedTruth
    from slambench.maps.suites import instances
    from slambench.search.degeneracy import degeneracy

    suite = instances(entry, base_dir, CheckedTruth())
    columns = min(4, len(suite))
    rows = -(-len(suite) // columns)
    figure, grid = plt.subplots(rows, columns, figsize=(3.4 * columns, 3.4 * rows), dpi=90, squeeze=False)
    for axes in grid.flat[len(suite) :]:
        axes.set_visible(False)
    for axes, instance in zip(grid.flat, suite, strict=False):
        data = load_map(instance.entry, base_dir)
        world_scan = transform_points(data.truth, data.scan_points)[0]
        # The panel frames the scan (and the pose) with 2 m around: the part of the map the instance is about.
        low = np.minimum(world_scan.min(axis=0), data.truth[:2]) - 2.0
        high = np.maximum(world_scan.max(axis=0), data.truth[:2]) + 2.0
        near = np.all((data.map_points >= low) & (data.map_points <= high), axis=1)
        axes.scatter(*data.map_points[near].T, s=0.6, c="0.3", linewidths=0)
        axes.scatter(*world_scan.T, s=2.5, c="tab:red", linewidths=0)
        x, y, alpha = data.truth
        arrow = 0.06 * float(max(high - low))
        axes.arrow(x, y, arrow * np.cos(alpha), arrow * np.sin(alpha), width=arrow / 6, color="tab:orange", zorder=5)
        axes.set_xlim(low[0], high[0])
        axes.set_ylim(low[1], high[1])
        axes.set_aspect("equal")
        axes.tick_params(labelsize=6)
        value = degeneracy(data.map_points, data.scan_points, data.truth)
        axes.set_title(f"{instance.id}   degeneracy {value:.3f}", fontsize=9)
    name = str(entry["name"])
    seed = entry.get("query_seed", 0)
    figure.suptitle(
        f"{name}: {len(suite)} instances (query_seed {seed}); grey map, red scan at the truth, orange pose", fontsize=10
    )
    figure.tight_layout(rect=(0, 0, 1, 0.97))
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out_path)
    plt.close(figure)
    return out_path
