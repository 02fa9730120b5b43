"""A sequential grid end to end: one generation row per scan, the run row's figures from those rows, the same runs
for the same seed, a rerun that skips what is stored, and `slambench status` on the folder."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import yaml
from support.engine import comparable
from typer.testing import CliRunner

from slambench.answers.trajectory import tracking_figures
from slambench.cli import app
from slambench.maps import load_sequence

runner = CliRunner()
WINDOW = {"name": "real", "sequence": 58, "length_m": 8.0}  # a window the rule accepts (tests/maps/test_sequences.py)


def grid_file(folder, **overrides):
    grid = {
        "name": "walk",
        "seeds": 1,
        "maps": [WINDOW],
        "problems": ["tracking", "kidnapped"],
        "algorithms": [
            {
                "name": "relocalise-track",
                "label": "pso-icp",
                "params": {"global": "pso", "local": "icp", "global_budget": 600},
            }
        ],
        **overrides,
    }
    path = folder / "grid.yaml"
    path.write_text(yaml.safe_dump(grid, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def walked(tmp_path_factory):
    folder = tmp_path_factory.mktemp("walk")
    path = grid_file(folder)
    result = runner.invoke(app, ["run", str(path), "--out", str(folder / "out"), "--quiet"])
    assert result.exit_code == 0, result.output
    return folder, pd.read_parquet(folder / "out" / "runs"), pd.read_parquet(folder / "out" / "generations")


def test_each_scan_is_one_generation_row_against_its_truth(walked):
    _, runs, generations = walked
    data = load_sequence(WINDOW, ".")
    assert set(runs.problem) == {"tracking", "kidnapped"} and (runs.status == "ok").all()
    for run_id, rows in generations.groupby("run_id"):
        rows = rows.sort_values("generation")
        assert list(rows.generation) == list(range(1, len(data.scans) + 1))
        estimates = rows[["best_x", "best_y", "best_alpha"]].to_numpy()
        assert np.allclose(rows.translation_error_m, np.hypot(*(estimates[:, :2] - data.truth[:, :2]).T))
        assert (np.diff(rows.evaluations) >= 0).all() and (np.diff(rows.cpu_s) >= 0).all()
        run = runs.set_index("run_id").loc[run_id]
        assert run.sequence_scans == len(data.scans) and run.generations_run == len(data.scans)
        assert run.evaluations == rows.evaluations.iloc[-1]


def test_the_run_row_carries_the_figures_of_its_rows(walked):
    _, runs, generations = walked
    data = load_sequence(WINDOW, ".")
    for _, run in runs.iterrows():
        rows = generations[generations.run_id == run.run_id].sort_values("generation")
        figures = tracking_figures(
            data.truth,
            rows[["best_x", "best_y", "best_alpha"]].to_numpy(),
            data.travelled(),
            rows.cpu_s.to_numpy(),
            0.2,
            math.radians(2.0),
        )
        assert run.success == figures.success and run.localised == figures.localised
        assert run.localised_fraction == pytest.approx(figures.localised_fraction)
        assert run.lost_events == figures.lost_events
        assert run.travelled_m == pytest.approx(data.travelled()[-1])
        if figures.localised:
            assert run.localise_scans == figures.localise_scans and run.ate_m == pytest.approx(figures.ate_m)
        else:
            assert pd.isna(run.localise_distance_m) and pd.isna(run.ate_m)


def test_the_same_seed_gives_the_same_runs_and_a_rerun_skips_them(walked, tmp_path):
    folder, runs, generations = walked
    path = grid_file(tmp_path)
    assert runner.invoke(app, ["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]).exit_code == 0
    again = pd.read_parquet(tmp_path / "out" / "runs")
    volatile = ["created_at", "localise_cpu_s", "cpu_s", "elapsed_s", "setup_s"]
    assert comparable(again.drop(columns=volatile), ["run_id"]).equals(
        comparable(runs.drop(columns=volatile), ["run_id"])
    )
    rerun = runner.invoke(app, ["run", str(grid_file(folder)), "--out", str(folder / "out")])
    assert rerun.exit_code == 0 and "0 runs to do" in rerun.output + rerun.stderr
    status = runner.invoke(app, ["status", str(folder / "out")])
    assert status.exit_code == 0, status.output


def test_a_new_window_rule_gives_new_run_ids(tmp_path, monkeypatch):
    from slambench.engine.grid_file import load_grid
    from slambench.engine.identity import run_ids
    from slambench.maps import sequences

    path = grid_file(tmp_path)
    before = run_ids(load_grid(path))
    monkeypatch.setattr(sequences, "SEQUENCE_VERSION", "sequences-test")
    after = run_ids(load_grid(path))
    assert len(before) == len(after) == 2 and not set(before) & set(after)
