"""The sensitivity figure of a tuned method (`slambench plot OUT/LABEL --kind sensitivity`): which parameters
matter, and success against the two that matter most.

It reads the files `slambench tune` writes in a method's folder (the names are defined here, once):
trials.csv (each trial's state, success rate and parameters), importances.csv (fANOVA), interactions.csv (H^2 of
the top pairs), sweep.csv (each of the two most important parameters moved alone, on every training instance), and
space.csv (each parameter's range, default and tuned value). Left: the importances. Then one panel per swept
parameter: the sweep's success rate with its Wilson 95% band, each completed trial's success rate as a grey dot,
the default and the tuned value as vertical lines. Last, where interactions were computed, the pair with the
largest H^2: each completed trial at its two values, coloured by its score. Given a tuning folder (OUT, which holds
one folder per method), one figure per method.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from slambench.analysis.stats import wilson_interval
from slambench.errors import ResultsError
from slambench.report.style import DPI, algorithm_color

TRIALS_FILE = "trials.csv"
IMPORTANCES_FILE = "importances.csv"
SWEEP_FILE = "sweep.csv"
SPACE_FILE = "space.csv"
INTERACTIONS_FILE = "interactions.csv"
FIGURE_STEM = "sensitivity"
PANEL_SIZE_IN = (4.2, 3.6)


def method_folders(folder: Path) -> list[Path]:
    """`folder` itself if it is a tuned method's, else its method subfolders; ResultsError if neither."""
    folder = Path(folder)
    if (folder / TRIALS_FILE).is_file():
        return [folder]
    found = sorted(path for path in folder.glob("*") if (path / TRIALS_FILE).is_file())
    if not found:
        raise ResultsError(f"no tuned method here (no {TRIALS_FILE}): run `slambench tune` first", source=folder)
    return found


def sensitivity_figures(folder: Path) -> list[tuple[Path, Figure]]:
    """(plots folder, figure) per tuned method under `folder`."""
    return [(method / "plots", sensitivity_figure(method)) for method in method_folders(folder)]


def _read(path: Path) -> pd.DataFrame | None:
    try:
        return pd.read_csv(path)
    except FileNotFoundError:
        return None
    except (OSError, ValueError, pd.errors.ParserError) as error:
        raise ResultsError(f"cannot read it ({type(error).__name__})", source=path) from None


def sensitivity_figure(method: Path) -> Figure:
    label = method.name
    trials = _read(method / TRIALS_FILE)
    importances = _read(method / IMPORTANCES_FILE)
    sweep = _read(method / SWEEP_FILE)
    space = _read(method / SPACE_FILE)
    pairs = _read(method / INTERACTIONS_FILE)
    swept = [] if sweep is None else list(dict.fromkeys(sweep["parameter"]))
    panels = 1 + len(swept) + (pairs is not None and not pairs.empty)
    figure = Figure(figsize=(PANEL_SIZE_IN[0] * panels, PANEL_SIZE_IN[1]), dpi=DPI, layout="constrained")
    axes = figure.subplots(1, panels, squeeze=False)[0]
    _importance_panel(axes[0], importances, label)
    space_rows = {} if space is None else {row["parameter"]: row for _, row in space.iterrows()}
    complete = trials[trials["state"] == "COMPLETE"] if trials is not None else pd.DataFrame()
    for axis, name in zip(axes[1 : 1 + len(swept)], swept, strict=True):
        _sweep_panel(axis, sweep[sweep["parameter"] == name], complete, name, space_rows.get(name), label)
    if pairs is not None and not pairs.empty:
        _interaction_panel(axes[-1], pairs.iloc[0], complete, figure)
    if swept:  # one legend for the sweep panels, below them: the panels keep their data in view
        handles, labels = axes[1].get_legend_handles_labels()
        figure.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize="small")
    completed = len(complete)
    pruned = int((trials["state"] == "PRUNED").sum()) if trials is not None else 0
    figure.suptitle(f"{label}: sensitivity on the training instances ({completed} trials completed, {pruned} pruned)")
    return figure


def _importance_panel(axis, importances: pd.DataFrame | None, label: str) -> None:
    axis.set_title("parameter importance (fANOVA)")
    if importances is None or importances.empty:
        message = "not computed: too few completed trials\nper parameter, or no variation in their scores"
        axis.text(0.5, 0.5, message, ha="center", va="center", transform=axis.transAxes)
        axis.set_axis_off()
        return
    ordered = importances.iloc[::-1]
    color = algorithm_color(label)
    if {"importance_low", "importance_high", "null_95"} <= set(ordered.columns):
        # The bootstrap interval as an error bar; the shuffled-score null's 95th percentile as a tick: a bar that
        # does not pass its tick is what noise alone gives.
        errors = np.vstack([ordered["importance"] - ordered["importance_low"],
                            ordered["importance_high"] - ordered["importance"]]).clip(min=0)  # fmt: skip
        axis.barh(ordered["parameter"], ordered["importance"], color=color, xerr=errors, capsize=3)
        axis.scatter(ordered["null_95"], ordered["parameter"], marker="|", s=200, color="black", zorder=3,
                     label="95% of shuffled scores")  # fmt: skip
        axis.legend(loc="lower right", fontsize="small")
    else:
        axis.barh(ordered["parameter"], ordered["importance"], color=color)
    axis.set_xlim(0, 1)
    axis.set_xlabel("share of the score's variance (bootstrap 95%)")


def _interaction_panel(axis, pair: pd.Series, trials: pd.DataFrame, figure: Figure) -> None:
    a, b = str(pair["parameter_a"]), str(pair["parameter_b"])
    verdict = "above" if bool(pair["above_null"]) else "not above"
    axis.set_title(f"{a} with {b}: H² {pair['h2']:.2f} ({verdict} shuffled {pair['null_95']:.2f})", fontsize="small")
    columns = [f"param_{a}", f"param_{b}"]
    if not set(columns) <= set(trials.columns) or trials.empty:
        axis.set_axis_off()
        return
    xs, ys = (_as_positions(trials[column]) for column in columns)
    points = axis.scatter(xs, ys, c=trials["score"], cmap="viridis", vmin=0, vmax=max(1e-9, trials["score"].max()),
                          edgecolors="black", linewidths=0.3)  # fmt: skip
    figure.colorbar(points, ax=axis, label="trial score")
    axis.set_xlabel(a)
    axis.set_ylabel(b)


def _as_positions(values: pd.Series) -> np.ndarray:
    if all(_is_number(value) for value in values):
        return values.astype(float).to_numpy()
    order = {text: index for index, text in enumerate(sorted(set(values.astype(str))))}
    return values.astype(str).map(order).to_numpy(dtype=float)


def _sweep_panel(axis, sweep: pd.DataFrame, trials: pd.DataFrame, name: str, space, label: str) -> None:
    values = sweep["value"].tolist()
    numeric = all(_is_number(value) for value in values)
    positions = np.asarray(values, dtype=float) if numeric else np.arange(len(values), dtype=float)
    bands = [wilson_interval(int(k), int(n)) for k, n in zip(sweep["successes"], sweep["runs"], strict=True)]
    low, high = [band[0] for band in bands], [band[1] for band in bands]
    color = algorithm_color(label)
    axis.fill_between(positions, low, high, color=color, alpha=0.2, linewidth=0, label="sweep, Wilson 95%")
    axis.plot(positions, sweep["success_rate"], "o-", color=color, label="sweep (others at tuned values)")
    column = f"param_{name}"
    if column in trials and len(trials):
        xs = trials[column]
        if not numeric:
            index = {str(value): i for i, value in enumerate(values)}
            xs = xs.astype(str).map(index)
        axis.plot(xs.astype(float), trials["success_rate"], ".", color="0.45", alpha=0.7, label="trials")
    if space is not None:
        for key, style in (("default", "--"), ("tuned", ":")):
            value = space.get(key)
            if value is None or (isinstance(value, float) and np.isnan(value)):
                continue
            where = float(value) if numeric and _is_number(value) else _position(values, value)
            if where is not None:
                axis.axvline(where, color="black", linestyle=style, linewidth=1.5 if key == "tuned" else 1, label=key)
        if numeric and bool(space.get("log", False)):
            axis.set_xscale("log")
    if not numeric:
        axis.set_xticks(positions, [str(value) for value in values])
        axis.set_xlim(-0.5, len(values) - 0.5)
    axis.set_ylim(-0.02, 1.02)
    axis.set_xlabel(name)
    axis.set_ylabel("success rate on the training instances")
    axis.set_title(f"success against {name}")


def _is_number(value) -> bool:
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return not isinstance(value, bool)


def _position(values: list, value) -> float | None:
    texts = [str(item) for item in values]
    return float(texts.index(str(value))) if str(value) in texts else None
