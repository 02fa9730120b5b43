"""The IOHprofiler export read back by iohinspector, the ECDF and poses figures, and the CLI's one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.image import imread

from slambench.report.ioh import export_ioh
from slambench.report.plots import plot_folder


def test_ioh_export_round_trips_through_iohinspector(suite_folder, tmp_path):
    import iohinspector

    out = tmp_path / "ioh"
    export_ioh(suite_folder, out)
    manager = iohinspector.DataManager()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a file iohinspector cannot read is only a warning there
        manager.add_folder(str(out))
    data = manager.load(monotonic=False, include_meta_data=True).to_pandas()
    generations = pd.read_parquet(suite_folder / "generations")
    runs = pd.read_parquet(suite_folder / "runs").set_index("run_id")
    assert manager.n_runs == generations["run_id"].nunique()
    overview = manager.overview.to_pandas()
    # iohinspector keeps no run attributes: the seed of a run is in its JSON entry (run_id is its 1-based position).
    seeds = {}
    for path in out.glob("*/IOHprofiler_f*.json"):
        document = json.loads(path.read_text())
        for position, run in enumerate(document["scenarios"][0]["runs"], 1):
            seeds[(document["algorithm"]["name"], document["function_name"], position)] = run["seed"]
    for _, meta in overview.iterrows():
        seed = seeds[(meta["algorithm_name"], meta["function_name"], meta["run_id"])]
        mapping = dict(pair.split("=") for pair in meta["slambench_instances"].split())
        instance = mapping[str(meta["instance"])]
        matches = runs[
            (runs["map"] == meta["slambench_map"]) & (runs["problem"] == meta["slambench_problem"])
            & (runs["algorithm"] == meta["algorithm_name"]) & (runs["instance"] == instance)
            & (runs["seed"] == seed)
        ]  # fmt: skip
        assert len(matches) == 1 and meta["dimension"] == 3
        expected = generations[generations["run_id"] == matches.index[0]].sort_values("evaluations")
        actual = data[data["data_id"] == meta["data_id"]].sort_values("evaluations")
        assert actual["evaluations"].tolist() == expected["evaluations"].tolist()
        assert actual["raw_y"].tolist() == expected["best_so_far_error"].tolist()  # exactly: floats written by repr
        assert actual["translation_error_m"].tolist() == expected["translation_error_m"].tolist()
        assert meta["best_y"] == expected["best_so_far_error"].min()
    meta_files = sorted(out.glob("*/IOHprofiler_f*.json"))
    assert {json.loads(p.read_text())["function_name"] for p in meta_files} == {"artificial-global", "real-local"}


def _png(path: Path) -> np.ndarray:
    image = imread(path)
    assert image.shape[0] > 500 and image.shape[1] > 1000
    return image


def test_ecdf_figures_per_cell_and_over_all(suite_folder):
    paths = plot_folder(suite_folder, kind="ecdf")
    assert sorted(p.name for p in paths) == ["all_ecdf.png", "artificial_global_ecdf.png", "real_local_ecdf.png"]
    for path in paths:
        assert _png(path).std() > 0.01  # not blank


def test_poses_figures_per_map_instance_and_problem(results_folder):
    # One instance per map entry (the older folders): the built-in artificial map is drawn under the poses.
    (results_folder / "grid.yaml").write_text("name: fixture\nmaps:\n- {name: artificial}\n")
    paths = plot_folder(results_folder, kind="poses")
    assert sorted(p.name for p in paths) == ["artificial_global_poses.png", "real_local_poses.png"]
    assert all(_png(p).std() > 0.01 for p in paths)


def test_default_plot_keeps_curves_and_box_plots(results_folder):
    default = sorted(p.name for p in plot_folder(results_folder))
    curves = [p.name for p in plot_folder(results_folder, kind="curves")]
    boxes = [p.name for p in plot_folder(results_folder, kind="boxplot")]
    assert default == sorted(curves + boxes) and all(name.endswith("_final_boxplot.png") for name in boxes)


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "slambench.cli", *args], capture_output=True, text=True,
                          cwd=Path(__file__).parents[2], check=False)  # fmt: skip


def test_cli_export_bad_inputs_are_one_line_exit_2(results_folder, tmp_path):
    missing = _cli("export", str(tmp_path / "nowhere"), "--out", str(tmp_path / "o"))
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    unwritable = _cli("export", str(results_folder), "--out", str(blocker / "sub"))
    bad_kind = _cli("plot", str(results_folder), "--kind", "pie")
    for result, words in ((missing, "no such results folder"), (unwritable, "cannot write the export"),
                          (bad_kind, "--kind")):  # fmt: skip
        assert result.returncode == 2 and result.stderr.count("\n") == 1 and words in result.stderr, result.stderr
    assert not (tmp_path / "o").exists()
