"""The report and figures of a sequential folder (report.sequences, report.tracks) on a synthetic folder in the stored
schema: the files written and read back (summary.csv equals analysis.sequences' numbers), the HTML page, the
`plot` kinds of a sequential folder, the track figures' choice of runs, their lost markers against
answers.trajectory's count, and the candidates a replay hands in. Single-scan folders keep their own report
(tests/report's other files)."""

from __future__ import annotations

import json
import math
import os
from datetime import UTC, datetime
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from slambench.analysis.load import load_results
from slambench.analysis.sequences import summary_table
from slambench.answers.trajectory import tracking_figures
from slambench.cli import app
from slambench.report.summary import report_folder
from slambench.report.tracks import lost_indices, replay_gap, track_figure, track_panels
from slambench.store.schema import GENERATION_SCHEMA, GENERATIONS_DIR, GRID_FILE, RUN_SCHEMA, RUNS_DIR

runner = CliRunner()
SCANS = 12
GRID = """\
name: sequences-fixture
seeds: [0, 1]
maps:
- {name: nowhere-log, sequences: 2}
- {name: elsewhere-log, sequences: 1}
problems: [tracking, kidnapped]
algorithms:
- {name: relocalise-track, label: pso-icp, params: {global: pso, local: icp}}
- {name: relocalise-track, label: de-plicp, params: {global: de, local: plicp}}
success: {translation_m: 0.2, rotation_deg: 2.0}
"""


def truth_track() -> np.ndarray:
    """A quarter circle of SCANS poses, 1 m apart."""
    angle = np.linspace(0.0, math.pi / 2, SCANS)
    return np.column_stack([10 * np.cos(angle), 10 * np.sin(angle), angle + math.pi / 2])


def estimates_for(kind: str, seed: int) -> np.ndarray:
    """good: on the truth; late: off for 4 scans, then on; lost: on, then 3 m off from scan 6; never: always off."""
    truth = truth_track()
    offset = np.zeros((SCANS, 3))
    if kind == "late":
        offset[:4, 0] = 2.0 + seed
    elif kind == "lost":
        offset[6:, 1] = 3.0
    elif kind == "never":
        offset[:, 0] = 5.0
    return truth + offset


PLAN = {  # (map, instance, problem, label) -> the kind of each seed's run
    ("nowhere-log", "seq-5", "tracking", "pso-icp"): ("good", "good"),
    ("nowhere-log", "seq-5", "tracking", "de-plicp"): ("late", "good"),
    ("nowhere-log", "seq-40", "tracking", "pso-icp"): ("lost", "good"),
    ("nowhere-log", "seq-40", "tracking", "de-plicp"): ("failed", "never"),
    ("nowhere-log", "seq-5", "kidnapped", "pso-icp"): ("never", "late"),
    ("nowhere-log", "seq-5", "kidnapped", "de-plicp"): ("late", "late"),
    ("nowhere-log", "seq-40", "kidnapped", "pso-icp"): ("never", "never"),
    ("nowhere-log", "seq-40", "kidnapped", "de-plicp"): ("good", "lost"),
    ("elsewhere-log", "seq-3", "tracking", "pso-icp"): ("good", "lost"),
    ("elsewhere-log", "seq-3", "tracking", "de-plicp"): ("good", "good"),
    ("elsewhere-log", "seq-3", "kidnapped", "pso-icp"): ("never", "late"),
    ("elsewhere-log", "seq-3", "kidnapped", "de-plicp"): ("late", "failed"),
}


def write_sequence_folder(folder: Path) -> Path:
    """A sequential results folder as the engine stores one: run rows with the tracking figures of
    answers.trajectory, one generation row per scan (the estimate, its errors, cumulative CPU seconds)."""
    (folder / RUNS_DIR).mkdir(parents=True)
    (folder / GENERATIONS_DIR).mkdir()
    (folder / GRID_FILE).write_text(GRID)
    truth = truth_track()
    travelled = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(truth[:, :2], axis=0).T))])
    for (map_name, instance, problem, label), kinds in PLAN.items():
        for seed, kind in enumerate(kinds):
            run_id = f"{map_name}-{instance}-{problem}-{label}-{seed}"
            row = {
                "run_id": run_id, "name": "sequences-fixture", "map": map_name, "instance": instance,
                "problem": problem, "algorithm": label, "algorithm_name": "relocalise-track", "seed": seed,
                "params": json.dumps({}), "objective": "field", "population": 1, "truth_error": 1.0,
                "slambench_version": "0.1.0", "python_version": "3.12", "numpy_version": np.__version__,
                "created_at": datetime(2025, 1, 1, tzinfo=UTC),
            }  # fmt: skip
            if kind == "failed":
                row |= {"status": "failed", "message": "ValueError: synthetic", "success": None}
                pq.write_table(pa.Table.from_pylist([row], schema=RUN_SCHEMA), folder / RUNS_DIR / f"{run_id}.parquet")
                continue
            estimates = estimates_for(kind, seed)
            cpu = np.cumsum(np.full(SCANS, 0.01 * (1 + seed) * (2 if label == "de-plicp" else 1)))
            figures = tracking_figures(truth, estimates, travelled, cpu, 0.2, math.radians(2.0))
            translation, rotation = _errors(estimates, truth)
            row |= {
                "status": "ok", "message": "", "generations_run": SCANS, "best_error": 1.0,
                "x": estimates[-1, 0], "y": estimates[-1, 1], "alpha": estimates[-1, 2],
                "translation_error_m": translation[-1], "rotation_error_rad": rotation[-1],
                "success": figures.success, "evaluations": 100 * SCANS, "elapsed_s": float(cpu[-1]),
                "cpu_s": float(cpu[-1]), "travelled_m": figures.travelled_m, "sequence_scans": SCANS,
                "localised": figures.localised, "localise_distance_m": figures.localise_distance_m,
                "localise_scans": figures.localise_scans, "localise_cpu_s": figures.localise_cpu_s,
                "localised_fraction": figures.localised_fraction, "lost_events": figures.lost_events,
                "ate_m": figures.ate_m, "rpe_m": figures.rpe_m,
            }  # fmt: skip
            generations = [
                {
                    "run_id": run_id,
                    "map": map_name,
                    "instance": instance,
                    "problem": problem,
                    "algorithm": label,
                    "seed": seed,
                    "generation": i + 1,
                    "evaluations": 100 * (i + 1),
                    "best_error": 1.0,
                    "best_so_far_error": 1.0,
                    "mean_error": 1.0,
                    "translation_error_m": float(translation[i]),
                    "rotation_error_rad": float(rotation[i]),
                    "elapsed_s": float(cpu[i]),
                    "cpu_s": float(cpu[i]),
                    "best_x": float(estimates[i, 0]),
                    "best_y": float(estimates[i, 1]),
                    "best_alpha": float(estimates[i, 2]),
                }  # fmt: skip
                for i in range(SCANS)
            ]
            pq.write_table(pa.Table.from_pylist([row], schema=RUN_SCHEMA), folder / RUNS_DIR / f"{run_id}.parquet")
            table = pa.Table.from_pylist(generations, schema=GENERATION_SCHEMA)
            pq.write_table(table, folder / GENERATIONS_DIR / f"{run_id}.parquet")
    return folder


def _errors(estimates: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    translation = np.hypot(estimates[:, 0] - truth[:, 0], estimates[:, 1] - truth[:, 1])
    rotation = np.abs((estimates[:, 2] - truth[:, 2] + math.pi) % (2 * math.pi) - math.pi)
    return translation, rotation


@pytest.fixture(scope="module")
def pristine_sequences(tmp_path_factory) -> Path:
    return write_sequence_folder(tmp_path_factory.mktemp("sequences") / "fixture")


@pytest.fixture
def sequence_folder(pristine_sequences, tmp_path) -> Path:
    import shutil

    return Path(shutil.copytree(pristine_sequences, tmp_path / "sequences"))


def test_summary_csv_read_back_equals_the_analysis_numbers(sequence_folder):
    text = report_folder(sequence_folder)
    assert text == (sequence_folder / "summary.md").read_text()
    written = pd.read_csv(sequence_folder / "summary.csv")
    expected = summary_table(load_results(sequence_folder, generations=False).runs)
    assert list(written.columns) == list(expected.columns)
    pd.testing.assert_frame_equal(written, expected.reset_index(drop=True), check_dtype=False)
    assert np.isinf(written["localise_cpu_median_s"]).any()  # "inf" in the file, a float once read back
    pooled = written[written["scope"] == "pooled"]
    assert set(pooled["map"]) == {"all"} and len(pooled) == 4
    assert pooled.groupby("problem")["runs"].sum().to_dict() == {"kidnapped": 12, "tracking": 12}
    assert not (sequence_folder / "pairwise.csv").exists()  # none of the single-scan report's files


def test_summary_md_has_a_section_per_cell_and_per_problem_with_infinity_shown(sequence_folder):
    text = report_folder(sequence_folder, "md")
    for heading in ("## elsewhere-log map, kidnapped problem", "## nowhere-log map, tracking problem",
                    "## kidnapped problem, all maps pooled (elsewhere-log, nowhere-log)",
                    "## tracking problem, all maps pooled"):  # fmt: skip
        assert heading in text
    assert "| rank | method | success k/n [Wilson 95% CI] | localised | median distance to localise (m) |" in text
    assert "∞" in text and "(1 failed)" in text
    # nowhere-log, kidnapped, pso-icp: seq-5 (never, late) and seq-40 (never, never): 1 of 4 localised (and
    # successful) -> inf
    row = next(
        line for line in text.split("## nowhere-log map, kidnapped problem")[1].splitlines() if "pso-icp" in line
    )
    assert "| 1/4 [0.05, 0.70] | 1/4 | ∞ | ∞ |" in row
    for problem in ("tracking", "kidnapped"):
        assert f"(plots/{problem}_localise_ecdf.png)" in text
        assert (sequence_folder / "plots" / f"{problem}_localise_ecdf.png").is_file()
    assert report_folder(sequence_folder, "csv") == (sequence_folder / "summary.csv").read_text()


def test_html_page_holds_the_tables_the_ecdfs_and_the_track_figures(sequence_folder):
    asked = []

    def replays(run_id):
        asked.append(run_id)
        return None

    page = report_folder(sequence_folder, "html", replays=replays)
    assert page == (sequence_folder / "report.html").read_text()
    assert page.count("<table>") == 4 + 2 and "∞" in page
    assert page.count("data:image/png;base64,") == 4 + 2  # a track figure per cell, an ECDF per problem
    assert "http://" not in page and "https://" not in page
    assert len(asked) == len(set(asked)) <= 4 * 2  # one replay per panel at most (a failed run gets none)


def test_html_page_reuses_the_track_figures_plot_drew_since_the_last_run(sequence_folder):
    result = runner.invoke(app, ["plot", str(sequence_folder), "--kind", "tracks"])
    assert result.exit_code == 0, result.output
    asked = []
    page = report_folder(sequence_folder, "html", replays=lambda run_id: asked.append(run_id))
    assert asked == [] and page.count("data:image/png;base64,") == 4 + 2
    stale = sequence_folder / "plots" / "nowhere-log_tracking_tracks.png"
    os.utime(stale, (0, 0))  # older than the runs: drawn again, its runs replayed
    page = report_folder(sequence_folder, "html", replays=lambda run_id: asked.append(run_id))
    assert page.count("data:image/png;base64,") == 4 + 2
    assert asked and all(run_id.startswith("nowhere-log-seq-40-tracking-") for run_id in asked)


def test_side_by_side_is_refused_on_a_sequential_folder(sequence_folder):
    from slambench.errors import SlambenchError

    with pytest.raises(SlambenchError, match="sequential"):
        report_folder(sequence_folder, "md", [("pso-icp", "de-plicp")])


def test_plot_kinds_of_a_sequential_folder(sequence_folder, results_folder):
    result = runner.invoke(app, ["plot", str(sequence_folder), "--kind", "ecdf"])
    assert result.exit_code == 0, result.output
    assert sorted(Path(line.strip()).name for line in result.stdout.splitlines()[1:]) == [
        "kidnapped_localise_ecdf.png", "tracking_localise_ecdf.png"
    ]  # fmt: skip
    result = runner.invoke(app, ["plot", str(sequence_folder), "--kind", "tracks", "--format", "svg"])
    assert result.exit_code == 0, result.output
    names = sorted(Path(line.strip()).name for line in result.stdout.splitlines()[1:])
    assert names == sorted(
        f"{m}_{p}_tracks.svg" for m in ("nowhere-log", "elsewhere-log") for p in ("tracking", "kidnapped")
    )
    # the stored grid does not expand here (no such logs): drawn without candidates, and said so
    assert (
        "no replays: the stored grid does not expand here" in result.stderr and result.stderr.count("no replays") == 1
    )
    result = runner.invoke(app, ["plot", str(sequence_folder), "--kind", "curves"])
    assert result.exit_code == 2 and "a sequential folder" in result.stderr
    result = runner.invoke(app, ["plot", str(results_folder), "--kind", "tracks"])
    assert result.exit_code == 2 and "sequential" in result.stderr
    result = runner.invoke(app, ["report", str(sequence_folder), "--format", "csv"])
    assert result.exit_code == 0 and result.stdout.startswith("scope,map,problem,algorithm,rank")


def test_track_panels_take_the_worst_window_and_the_smallest_seed_of_each_method(sequence_folder):
    runs = load_results(sequence_folder, generations=False).runs
    panels = track_panels(runs)
    chosen = panels.set_index(["map", "problem", "algorithm"])
    # nowhere-log tracking: seq-5 succeeds in 4 of 4 runs, seq-40 in 1 (good) of 4
    assert set(chosen.loc[("nowhere-log", "tracking")]["instance"]) == {"seq-40"}
    assert chosen.loc[("nowhere-log", "tracking", "de-plicp"), "seed"] == 0  # the failed run: still the smallest
    assert (panels["seed"] == 0).all() and len(panels) == 8


def test_lost_markers_are_answers_trajectorys_lost_events():
    rng = np.random.default_rng(3)
    truth = truth_track()
    for _ in range(50):
        estimates = truth + rng.choice([0.0, 0.05, 0.5, 2.0], size=(SCANS, 1)) * np.array([1.0, 0.0, 0.0])
        estimates[rng.random(SCANS) < 0.1] = np.nan
        travelled = np.arange(SCANS, dtype=float)
        figures = tracking_figures(truth, estimates, travelled, travelled, 0.2, math.radians(2.0))
        translation, rotation = _errors(estimates, truth)
        finite = np.all(np.isfinite(estimates), axis=1)
        assert len(lost_indices(translation, rotation, finite, 0.2, math.radians(2.0))) == figures.lost_events


def test_replay_gap_tells_a_replay_that_is_not_the_stored_run():
    stored = truth_track()
    assert replay_gap(stored.copy(), stored) == 0.0
    moved = stored.copy()
    moved[4, 1] += 0.5
    assert replay_gap(moved, stored) == pytest.approx(0.5)
    assert replay_gap(stored[:-1], stored) == math.inf
    with_nan = stored.copy()
    with_nan[2] = np.nan
    assert replay_gap(with_nan, with_nan.copy()) == 0.0 and replay_gap(with_nan, stored) == math.inf


def test_a_track_figure_draws_the_map_the_tracks_and_the_replayed_candidates(sequence_folder, tmp_path):
    from slambench.analysis.sequences import run_figures
    from slambench.report.style import save_figure
    from slambench.store.folder import ResultsFolder

    runs = load_results(sequence_folder, generations=False).runs
    panels = track_panels(runs)
    cell = panels[(panels["map"] == "nowhere-log") & (panels["problem"] == "kidnapped")]
    generations = ResultsFolder(sequence_folder).read_generations().to_pandas()
    truth = truth_track()
    side = np.linspace(-2.0, 14.0, 400)
    walls = np.vstack(
        [np.column_stack([side, np.full_like(side, -2.0)]), np.column_stack([np.full_like(side, -2.0), side])]
    )
    odometry = truth + np.column_stack([np.zeros(SCANS), np.zeros(SCANS), np.linspace(0, 0.3, SCANS)])
    data = SimpleNamespace(map_points=walls, truth=truth, odometry=odometry, description="a synthetic window")
    rng = np.random.default_rng(0)
    particles = truth[-1] + rng.normal(0.0, [0.8, 0.8, 0.2], size=(500, 3))
    stored = {rid: rows.sort_values("generation")[["best_x", "best_y", "best_alpha"]].to_numpy()
              for rid, rows in generations.groupby("run_id")}  # fmt: skip

    def replays(run_id):  # pso-icp's replay is the stored run with a particle cloud; de-plicp's departs from it
        estimates = stored[run_id].copy()
        if "de-plicp" in run_id:
            estimates[:, 1] += 1.0
            return SimpleNamespace(estimates=estimates, candidates=truth[-1:] + [0.3, 0.0, 0.1])
        return SimpleNamespace(estimates=estimates, candidates=particles)

    figure = track_figure(
        cell, run_figures(runs).set_index("run_id"), generations, data, (0.2, math.radians(2)), replays
    )
    axes = [a for a in figure.axes if a.get_visible()]
    assert len(axes) == 2 and "the worst-solved window" in figure.get_suptitle()
    for panel in axes:
        low, high = panel.get_xlim()
        assert low <= truth[:, 0].min() and truth[:, 0].max() <= high  # zoomed to the tracks, truth inside
        assert high - low < 30.0
    notes = [panel.get_title() for panel in axes]  # the notes are the titles' last lines
    assert any("replay departs" in note for note in notes)  # de-plicp's: told, and its track drawn dotted
    path = save_figure(figure, tmp_path / "tracks.png")
    assert path.stat().st_size > 10_000
