"""The track figures of a sequential results folder (`slambench plot --kind tracks`; report.sequence_plots writes
them).

Tracks (<map>_<problem>_tracks): per (map, problem), the worst-solved window (analysis.sequences.worst_windows)
drawn once per method, from the run of its smallest seed. Each panel shows the window's map (light grey), the
truth track, the method's estimate after each scan (the generation rows' best_x, best_y), the odometry
dead-reckoned from the first truth pose (its deltas composed, as a method sees them: search.sequence), where the
run localised (the estimate at its localise_scans) and where it was lost (the truth at each scan where the
estimate, having been within the success thresholds, went more than LOST_M out: answers.trajectory's rule), and
the method's candidates after the last scan (its particles, its global candidates), which the results do not
store: a replay of the run gives them (engine.replay, which the caller passes in as `replays`: the report layer
does not import the engine). A replay that departs from the stored run (a method limited by CPU seconds per scan)
is drawn too, dotted, so that its candidates are not read as the stored run's. The view is zoomed to the tracks
and candidates with a margin, not to the whole map.
"""

from __future__ import annotations

import colorsys
import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.colors import to_hex, to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from slambench.analysis.sequences import run_figures, worst_windows
from slambench.errors import SlambenchError
from slambench.report.style import KNOWN_COLORS, algorithm_color, algorithm_order, file_slug

LOST_M = 1.0  # answers.trajectory.tracking_figures' lost_m, the engine's default
MARGIN_M = 2.0  # around the tracks and candidates
MIN_VIEW_M = 8.0  # the smallest side of a panel's view
PANEL_IN = 5.2  # a panel's width and height (inches)
COLUMNS = 3  # panels per row
TRUTH_COLOR = "#000000"
ODOMETRY_COLOR = "#8c564b"
LOST_COLOR = "#d62728"
LOCALISED_COLOR = "#2ca02c"
MAP_COLOR = "#c8c8c8"
PLOTS_DIR = "plots"
REPLAY_TOLERANCE_M = 0.01  # a replay whose estimates are farther from the stored ones is not the stored run
GENERATION_COLUMNS = ["run_id", "generation", "best_x", "best_y", "best_alpha", "translation_error_m",
                      "rotation_error_rad"]  # fmt: skip


class Replayed(Protocol):
    """What a replay gives (engine.replay.Replay): the estimate after each scan and the candidates after the last."""

    estimates: np.ndarray
    candidates: np.ndarray | None


ReplaySource = Callable[[str], Replayed | None]  # run id -> its replay, or None


def line_color(label: str) -> str:
    """The label's colour (report.style), deepened where it is one of the pale fallback colours: a light line on a
    light grey map is unreadable. A function of the label alone, so every sequential figure agrees."""
    color = algorithm_color(label)
    if label in KNOWN_COLORS:
        return color
    hue, lightness, saturation = colorsys.rgb_to_hls(*to_rgb(color))
    return to_hex(colorsys.hls_to_rgb(hue, min(lightness, 0.42), max(saturation, 0.6)))


def track_panels(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs the track figures draw: per (map, problem) its worst-solved window, and in it per method the run of
    the smallest seed (failed or not). Columns map, problem, instance, algorithm, seed, run_id, plus the window's
    success_share and localised_fraction_mean."""
    worst = worst_windows(runs)
    chosen = runs.merge(worst, on=["map", "problem", "instance"], how="inner")
    chosen = chosen.sort_values(["map", "problem", "algorithm", "seed"], kind="stable")
    chosen = chosen.groupby(["map", "problem", "algorithm"], sort=True).head(1)
    keep = ["map", "problem", "instance", "algorithm", "seed", "run_id", "success_share", "localised_fraction_mean"]
    return chosen[keep].reset_index(drop=True)


def lost_indices(
    translation: np.ndarray, rotation: np.ndarray, finite: np.ndarray, translation_m: float, rotation_rad: float
) -> list[int]:
    """The scans at which a lost event of answers.trajectory counts: the estimate, within the thresholds at an
    earlier scan (and back within since the last loss), goes more than LOST_M out (or becomes NaN)."""
    translation, rotation = np.asarray(translation, dtype=float), np.asarray(rotation, dtype=float)
    finite = np.asarray(finite, dtype=bool) & np.isfinite(translation)
    within = finite & (translation <= translation_m) & (rotation <= rotation_rad)
    beyond = ~finite | (translation > LOST_M)
    found, armed = [], False
    for index, (is_within, is_beyond) in enumerate(zip(within, beyond, strict=True)):
        if is_within:
            armed = True
        elif armed and is_beyond:
            found.append(index)
            armed = False
    return found


def window_data(grid: dict | None, folder: Path) -> dict[tuple[str, str], Any]:
    """(map entry name, window id) -> a loader of its SequenceData (maps.sequences.load_sequence), for every window
    of the grid's sequence entries; an entry that cannot be listed here is left out (drawn without a map)."""
    from slambench.answers.truth import CheckedTruth
    from slambench.maps import load_sequence, parse_entry
    from slambench.maps.suites import instances

    loaders: dict[tuple[str, str], Any] = {}
    for entry in (grid or {}).get("maps") or []:
        try:
            parsed = parse_entry(entry)
            for instance in instances(parsed, folder, CheckedTruth()):
                loaders[(parsed.name, instance.id)] = lambda entry=instance.entry: load_sequence(entry, folder)
        except (SlambenchError, OSError, ValueError):
            continue
    return loaders


def rebuilt_window(grid: dict | None, folder: Path, map_name: str, instance: str) -> Any:
    """The SequenceData of window `seq-<start>` of the grid's entry `map_name` built from its id, for runs of a
    window this slambench no longer lists (the suite's rule changed since they ran); None when it cannot be."""
    from slambench.maps import load_sequence

    match = re.fullmatch(r"seq-(\d+)", str(instance))
    entries = [e for e in (grid or {}).get("maps") or [] if isinstance(e, dict) and e.get("name") == map_name]
    if match is None or len(entries) != 1 or "sequences" not in entries[0]:
        return None
    entry = {k: v for k, v in entries[0].items() if k not in ("sequences", "query_seed")}
    entry.setdefault("length_m", 20.0)
    try:
        return load_sequence({**entry, "sequence": int(match.group(1))}, folder)
    except (SlambenchError, OSError, ValueError):
        return None


def track_figures(
    runs: pd.DataFrame,
    generations: pd.DataFrame,
    grid: dict | None,
    folder: Path,
    replays: ReplaySource | None = None,
) -> list[tuple[str, Figure]]:
    """(file stem, figure) per (map, problem): <map>_<problem>_tracks. `runs`: every stored run; `generations`:
    at least the GENERATION_COLUMNS of the chosen runs; `replays`: run id -> replay (None: no candidates)."""
    panels = track_panels(runs)
    if panels.empty:
        return []
    loaders = window_data(grid, Path(folder))
    success = (grid or {}).get("success") or {}
    thresholds = (float(success.get("translation_m", 0.2)), math.radians(float(success.get("rotation_deg", 2.0))))
    rows = run_figures(runs).set_index("run_id")
    figures = []
    for (map_name, problem), cell in panels.groupby(["map", "problem"], sort=True):
        instance = cell["instance"].iloc[0]
        loader = loaders.get((map_name, instance))
        try:
            data = loader() if loader is not None else None
        except (SlambenchError, OSError, ValueError):
            data = None
        rebuilt = loader is None and data is None
        if rebuilt:
            data = rebuilt_window(grid, Path(folder), map_name, instance)
        figure = track_figure(cell, rows, generations, data, thresholds, replays, rebuilt=rebuilt and data is not None)
        figures.append((f"{file_slug(map_name)}_{file_slug(problem)}_tracks", figure))
    return figures


def track_figure(
    cell: pd.DataFrame,
    rows: pd.DataFrame,
    generations: pd.DataFrame,
    data: Any,
    thresholds: tuple[float, float],
    replays: ReplaySource | None,
    *,
    rebuilt: bool = False,
) -> Figure:
    """One (map, problem): a panel per method of `cell` (track_panels rows); `rows`: run_figures by run id; `data`:
    the window's SequenceData, or None (drawn without map, truth and odometry); rebuilt: `data` was built from the
    window's id, the grid's suite no longer listing it (the figure says so)."""
    from slambench.search.sequence import predicted_poses, relative_motion

    order = [label for label in algorithm_order(cell["algorithm"])]
    columns = min(COLUMNS, len(order))
    lines = math.ceil(len(order) / columns)
    figure = Figure(figsize=(PANEL_IN * columns + 0.4, PANEL_IN * lines + 1.6), dpi=150, layout="constrained")
    grid_axes = np.atleast_1d(figure.subplots(lines, columns, squeeze=False)).ravel()
    truth = odometry = None
    if data is not None:
        truth = np.asarray(data.truth, dtype=float)
        deltas = np.array([np.zeros(3)] + [relative_motion(a, b) for a, b in zip(data.odometry[:-1], data.odometry[1:],
                                                                                   strict=True)])  # fmt: skip
        odometry = predicted_poses(truth[0], deltas)
    for axes, algorithm in zip(grid_axes, order, strict=False):
        panel = cell[cell["algorithm"] == algorithm].iloc[0]
        run = rows.loc[panel["run_id"]]
        steps = generations[generations["run_id"] == panel["run_id"]].sort_values("generation")
        replay = replays(panel["run_id"]) if replays is not None and run["ok"] else None
        _panel(axes, algorithm, int(panel["seed"]), run, steps, data, truth, odometry, thresholds, replay)
    for axes in grid_axes[len(order) :]:
        axes.set_visible(False)
    map_name, problem, instance = (cell[c].iloc[0] for c in ("map", "problem", "instance"))
    what = data.description if data is not None else "window data not available here: estimates only"
    if rebuilt:
        what += "; not a window of the grid as this slambench lists them: map rebuilt by today's rule"
    figure.suptitle(
        f"{map_name} map, {problem} problem: the worst-solved window {instance} ({what})\n"
        f"success in {cell['success_share'].iloc[0]:.0%} of its runs over all methods and seeds; "
        f"each panel one method's run of its smallest seed",
        fontsize=11,
    )
    figure.legend(handles=_legend_handles(replays is not None, data is not None), loc="outside lower center",
                  ncols=4 if columns > 1 else 2, frameon=False, fontsize=9)  # fmt: skip
    return figure


def _panel(axes, algorithm, seed, run, steps, data, truth, odometry, thresholds, replay) -> None:  # type: ignore[no-untyped-def]
    color = line_color(algorithm)
    shown = []  # (n, 2) point sets the view is zoomed to
    if data is not None:
        points = np.asarray(data.map_points, dtype=float)
        axes.scatter(points[:, 0], points[:, 1], s=0.6, color=MAP_COLOR, linewidths=0, rasterized=True, zorder=1)
        axes.plot(odometry[:, 0], odometry[:, 1], color=ODOMETRY_COLOR, lw=1.2, ls="--", zorder=2)
        # wider than the estimate drawn over it: where the two agree, the truth shows as its outline
        axes.plot(truth[:, 0], truth[:, 1], color=TRUTH_COLOR, lw=3.6, solid_capstyle="round", zorder=3)
        axes.plot(*truth[0, :2], marker="^", ms=10, color=TRUTH_COLOR, zorder=6)
        axes.plot(*truth[-1, :2], marker="s", ms=9, mfc="white", mec=TRUTH_COLOR, mew=2.0, zorder=4.5)
        shown.append(truth[:, :2])
    estimates = steps[["best_x", "best_y", "best_alpha"]].to_numpy(dtype=float)
    finite = np.all(np.isfinite(estimates), axis=1)
    if len(estimates):
        axes.plot(estimates[:, 0], estimates[:, 1], color=color, lw=1.4, marker="o", ms=3, zorder=4)
        shown.append(estimates[finite, :2])
    notes = []
    if run["did_localise"] and len(estimates):
        index = int(run["localise_scans"]) - 1
        axes.plot(*estimates[index, :2], marker="o", ms=13, mfc="none", mec=LOCALISED_COLOR, mew=2.4, zorder=7)
    lost = []
    if len(steps):
        lost = lost_indices(steps["translation_error_m"].to_numpy(dtype=float),
                            steps["rotation_error_rad"].to_numpy(dtype=float), finite, *thresholds)  # fmt: skip
    if lost:  # where the robot was when the estimate was lost; on the estimate without the window's truth
        where = truth if truth is not None else estimates
        axes.plot(where[lost, 0], where[lost, 1], ls="none", marker="X", ms=11, color=LOST_COLOR, mec="white",
                  zorder=8)  # fmt: skip
    if replay is not None and replay.candidates is not None and len(replay.candidates):
        candidates = np.asarray(replay.candidates, dtype=float)
        _draw_candidates(axes, candidates, color)
        shown.append(candidates[np.all(np.isfinite(candidates), axis=1), :2])
        replayed = np.asarray(replay.estimates, dtype=float) if replay.estimates is not None else np.zeros((0, 3))
        gap = replay_gap(replayed, estimates)
        if not gap <= REPLAY_TOLERANCE_M:
            # the candidates are the replay's: its track is drawn too, so that they are not read as this run's
            axes.plot(replayed[:, 0], replayed[:, 1], color=color, lw=1.0, ls=":", zorder=4)
            shown.append(replayed[np.all(np.isfinite(replayed), axis=1), :2])
            notes.append(
                f"the replay departs from this run by up to {gap:.2g} m (dotted: its track, whose candidates\n"
                "these are): CPU-time limits per scan, or a window or method changed since the run"
            )
    elif run["ok"]:
        notes.append("no candidates: no replay" if replay is None else "no candidates: the method names none")
    if not run["ok"]:
        message = str(run.get("message") or "")
        axes.text(0.5, 0.5, "run failed\n" + message[:80], transform=axes.transAxes, ha="center", va="center",
                  fontsize=9, color=LOST_COLOR, wrap=True, zorder=9)  # fmt: skip
    _zoom(axes, shown)
    axes.set_aspect("equal", adjustable="box")
    if any(len(points) for points in shown):
        axes.grid(True, alpha=0.25)
        axes.set_xlabel("x (m)")
        axes.set_ylabel("y (m)")
        axes.tick_params(labelsize=8)
    else:  # nothing to place (a failed run, no window data): no axes of made-up metres
        axes.set_xticks([])
        axes.set_yticks([])
    title = f"{algorithm}, seed {seed}: " + ("success" if run["succeeded"] else "no success")
    if run["did_localise"]:
        title += f"\nlocalised after {run['distance_to_localise']:.1f} m, {run['cpu_to_localise']:.2g} CPU s"
    elif run["ok"]:
        title += "\nnever localised"
    if run["ok"]:
        title += f"; {int(run['lost'])} lost; {run['fraction']:.0%} of scans within"
    else:
        title = f"{algorithm}, seed {seed}: run failed\n(an unsuccessful run that never localised)"
    # The notes go in the title, not under the panel: with equal aspects, constrained layout leaves an x label's
    # extra lines over the next row's titles.
    axes.set_title("\n".join([title, *notes]), fontsize=9, color=color if run["ok"] else LOST_COLOR)


def replay_gap(replayed: np.ndarray, stored: np.ndarray) -> float:
    """The largest distance between the replay's estimates and the stored ones (inf when their counts differ, 0
    for two NaN estimates, inf for a NaN against a pose)."""
    if replayed.shape != stored.shape:
        return math.inf
    if not len(stored):
        return 0.0
    both_nan = np.isnan(replayed[:, 0]) & np.isnan(stored[:, 0])
    distance = np.hypot(replayed[:, 0] - stored[:, 0], replayed[:, 1] - stored[:, 1])
    return float(np.max(np.where(both_nan, 0.0, np.nan_to_num(distance, nan=math.inf))))


def _draw_candidates(axes, candidates: np.ndarray, color: str) -> None:  # type: ignore[no-untyped-def]
    """The candidates: diamonds with heading ticks when few, small translucent dots when many (a particle cloud)."""
    finite = candidates[np.all(np.isfinite(candidates), axis=1)]
    if len(finite) > 50:
        axes.scatter(finite[:, 0], finite[:, 1], s=4, color=color, alpha=0.35, linewidths=0, zorder=7)
        return
    axes.scatter(finite[:, 0], finite[:, 1], s=90, marker="D", facecolor="none", edgecolor=color, linewidth=2.0,
                 zorder=7)  # fmt: skip
    tick = 0.8
    ends = finite[:, :2] + tick * np.column_stack([np.cos(finite[:, 2]), np.sin(finite[:, 2])])
    axes.add_collection(LineCollection(np.stack([finite[:, :2], ends], axis=1), colors=color, linewidths=2.0,
                                       zorder=7))  # fmt: skip


def _zoom(axes, shown: list[np.ndarray]) -> None:  # type: ignore[no-untyped-def]
    points = np.vstack([p for p in shown if len(p)]) if any(len(p) for p in shown) else np.zeros((0, 2))
    if not len(points):
        return
    low, high = points.min(axis=0) - MARGIN_M, points.max(axis=0) + MARGIN_M
    centre, half = (low + high) / 2.0, max(float(np.max(high - low)) / 2.0, MIN_VIEW_M / 2.0)
    axes.set_xlim(centre[0] - half, centre[0] + half)  # square: the panels are square and the aspect equal
    axes.set_ylim(centre[1] - half, centre[1] + half)


def _legend_handles(with_candidates: bool, with_window: bool = True) -> list[Line2D]:
    """The shared legend: the window's entries only where its data was drawn, the candidates where replayed."""

    def entry(label: str, **style) -> Line2D:  # type: ignore[no-untyped-def]
        return Line2D([], [], label=label, **style)

    lost = f"lost (error > {LOST_M:g} m), on the " + ("truth" if with_window else "estimate")
    handles = [
        entry("the window's map", color=MAP_COLOR, marker="o", ls="none", ms=4),
        entry("truth (triangle: its start)", color=TRUTH_COLOR, lw=3.6, marker="^", ms=7),
        entry("truth at the last scan", color=TRUTH_COLOR, marker="s", mfc="white", mew=2.0, ms=8, ls="none"),
        entry("odometry, dead-reckoned", color=ODOMETRY_COLOR, lw=1.2, ls="--"),
    ]
    if not with_window:
        handles = []
    handles += [
        entry("estimate after each scan", color="#555555", lw=1.4, marker="o", ms=3),
        entry(
            "localised (within for 1 m on)", color=LOCALISED_COLOR, marker="o", mfc="none", mew=2.4, ms=11, ls="none"
        ),
        entry(lost, color=LOST_COLOR, marker="X", mec="white", ms=10, ls="none"),
    ]
    if with_candidates:
        handles.append(entry("candidates at the last scan (replay)", color="#555555", marker="D", mfc="none", mew=2.0,
                             ms=8, ls="none"))  # fmt: skip
    return handles
