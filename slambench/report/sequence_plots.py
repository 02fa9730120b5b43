"""The figures of a sequential results folder (its grid's problems tracking, kidnapped), written under its plots/:
the localisation ECDFs (report.sequence_ecdf) and the track figures (report.tracks).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from matplotlib.figure import Figure

from slambench.analysis.load import load_results
from slambench.errors import SlambenchError
from slambench.report.sequence_ecdf import ecdf_figures
from slambench.report.style import file_slug, save_figure
from slambench.report.tracks import GENERATION_COLUMNS, PLOTS_DIR, ReplaySource, track_figures, track_panels
from slambench.store.folder import ResultsFolder

SEQUENCE_KINDS = ("ecdf", "tracks")  # the `plot --kind` values of a sequential folder


def load_sequence_runs(folder: Path, *, per_reference_second: bool = False) -> tuple[pd.DataFrame, dict | None]:
    """Every stored run of the folder (analysis.load) and its stored grid; per_reference_second: the CPU seconds
    (the search's and those to localise) in units of each run's machine calibration (analysis.machines)."""
    results = load_results(Path(folder), generations=False)
    runs = results.runs
    if per_reference_second:
        from slambench.analysis.machines import per_reference_seconds

        calibration = runs["machine_calibration_s"].astype(float)
        runs = per_reference_seconds(runs, source=folder)
        runs["localise_cpu_s"] = pd.to_numeric(runs["localise_cpu_s"], errors="coerce") / calibration
    return runs, ResultsFolder(Path(folder)).read_grid()


def _generations(folder: Path, run_ids: list[str]) -> pd.DataFrame:
    table = ResultsFolder(Path(folder)).read_generations(GENERATION_COLUMNS).to_pandas()
    return table[table["run_id"].isin(run_ids)]


def sequence_figures(
    folder: Path, kinds: tuple[str, ...] = SEQUENCE_KINDS, replays: ReplaySource | None = None, runs=None, grid=None
) -> list[tuple[str, Figure]]:
    """(file stem, figure) of the sequential folder's figures of `kinds` (ecdf, tracks)."""
    if runs is None:
        runs, grid = load_sequence_runs(folder)
    figures = []
    if "ecdf" in kinds:
        figures += ecdf_figures(runs)
    if "tracks" in kinds:
        generations = _generations(folder, list(track_panels(runs)["run_id"]))
        figures += track_figures(runs, generations, grid, Path(folder), replays)
    return figures


def plot_sequences(
    folder: Path, *, kind: str | None = None, fmt: str = "png", replays: ReplaySource | None = None
) -> list[Path]:
    """Write the figures of a sequential folder under folder/plots/ (kind None: both kinds) and return the paths."""
    if kind is not None and kind not in SEQUENCE_KINDS:
        raise SlambenchError(
            f"{kind!r} is a figure of single-scan runs; a sequential folder (problems tracking, kidnapped) has "
            f"{' and '.join(SEQUENCE_KINDS)}",
            key="--kind",
        )
    kinds = SEQUENCE_KINDS if kind is None else (kind,)
    plots = Path(folder) / PLOTS_DIR
    figures = sequence_figures(folder, kinds, replays)
    plots.mkdir(exist_ok=True)
    return [save_figure(figure, plots / f"{file_slug(stem)}.{fmt}") for stem, figure in figures]
