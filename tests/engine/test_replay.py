"""engine.replay: a stored sequential run rerun from its RunSpec gives the stored estimates back (a method whose
budgets are evaluations is deterministic by its seed), and the candidates after the last scan; the folder's specs
by run id; the replays `slambench plot --kind tracks` hands to the report. Real data: the Intel log, from
SLAMBENCH_DATA (skipped when it is not set)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from typer.testing import CliRunner

from slambench.cli import app
from slambench.engine.replay import final_candidates, folder_specs, replay, replay_candidates
from slambench.errors import SlambenchError

runner = CliRunner()
DETERMINISTIC = {"name": "relocalise-track", "label": "pso-icp", "params": {"global": "pso", "local": "icp"}}
TIME_LIMITED = {
    "name": "relocalise-track",
    "label": "csm-csm",
    "params": {
        "global": "csm",
        "local": "csm",
        "global_budget": None,
        "global_time_s": 0.5,
        "local_budget": None,
        "local_time_s": 0.05,
    },  # fmt: skip
}


def _data_folder() -> Path:
    folder = os.environ.get("SLAMBENCH_DATA")
    if not folder or not any(Path(folder).glob("intel-corrected.log*")):
        pytest.skip("SLAMBENCH_DATA does not name a folder holding the Intel log (intel-corrected.log.gz)")
    return Path(folder)


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    _data_folder()
    folder = tmp_path_factory.mktemp("replay")
    grid = {
        "name": "replay",
        "seeds": 1,
        "maps": [{"name": "intel", "sequences": 1}],
        "problems": ["tracking", "kidnapped"],
        "algorithms": [DETERMINISTIC, TIME_LIMITED],
    }
    path = folder / "grid.yaml"
    path.write_text(yaml.safe_dump(grid, sort_keys=False))
    out = folder / "out"
    result = runner.invoke(app, ["run", str(path), "--out", str(out), "--workers", "1", "--quiet"])
    assert result.exit_code == 0, result.output
    return out, pd.read_parquet(out / "runs"), pd.read_parquet(out / "generations")


@pytest.mark.slow
def test_a_replay_gives_back_the_stored_estimates_and_the_candidates_after_the_last_scan(stored):
    out, runs, generations = stored
    specs = folder_specs(out)
    assert set(runs["run_id"]) <= set(specs)
    for row in runs[runs["algorithm"] == "pso-icp"].itertuples():
        spec = specs[row.run_id]
        replayed = replay(spec)
        rows = generations[generations["run_id"] == row.run_id].sort_values("generation")
        stored_estimates = rows[["best_x", "best_y", "best_alpha"]].to_numpy(dtype=float)
        np.testing.assert_array_equal(replayed.estimates, stored_estimates)  # bit for bit
        # relocalise-track's candidate is its estimate: the stored last pose
        np.testing.assert_array_equal(replayed.candidates, stored_estimates[-1:])
        np.testing.assert_array_equal(final_candidates(spec), replayed.candidates)
    for row in runs[runs["algorithm"] == "csm-csm"].itertuples():  # CPU-time limits: replayable, not identical
        replayed = replay(specs[row.run_id])
        assert replayed.estimates.shape == (row.sequence_scans, 3) and replayed.candidates.shape == (1, 3)


@pytest.mark.slow
def test_replays_for_the_report_name_what_they_cannot_replay_and_plot_tracks_uses_them(stored):
    out, runs, _ = stored
    heard = []
    replays = replay_candidates(out, log=heard.append)
    assert replays("0000000000000000") is None and "not in the stored grid" in heard[-1]
    run_id = runs.loc[runs["algorithm"] == "pso-icp", "run_id"].iloc[0]
    assert replays(run_id).candidates.shape == (1, 3) and heard[-1].startswith("replaying intel/")
    result = runner.invoke(app, ["plot", str(out), "--kind", "tracks"])
    assert result.exit_code == 0, result.output
    assert result.stderr.count("replaying ") == 4  # one replay per panel: 2 problems x 2 methods
    assert sorted(path.name for path in (out / "plots").glob("*_tracks.png")) == [
        "intel_kidnapped_tracks.png", "intel_tracking_tracks.png"
    ]  # fmt: skip


def test_a_single_scan_spec_is_not_replayed(tmp_path):
    from slambench.engine.grid import Grid
    from slambench.engine.identity import expand

    grid = Grid.model_validate(
        {
            "name": "one",
            "seeds": 1,
            "generations": 2,
            "population": 4,
            "maps": ["artificial"],
            "problems": ["local"],
            "algorithms": ["pso"],
            "optimum": False,
        }  # fmt: skip
    )
    with pytest.raises(SlambenchError, match="single-scan"):
        replay(expand(grid)[0])


def test_a_folder_without_a_grid_has_no_specs(tmp_path):
    with pytest.raises(SlambenchError, match="no grid.yaml"):
        folder_specs(tmp_path)
