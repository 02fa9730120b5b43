"""The IOHprofiler export read back by iohinspector, the ECDF and poses figures, and the CLI's one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from matplotlib.image import imread

from slambench.errors import ResultsError
from slambench.report.ecdf import ecdf_points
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


def test_the_ecdf_in_seconds_steps_at_the_cpu_seconds_of_the_hits():
    # Four (run, target) triples: hits at 0.3 s, 0.05 s and 2 s of CPU, one miss (ended at 0.5 s).
    hits = pd.DataFrame(
        {"hit": [True, False, True, True], "hitting_cpu_s": [0.3, np.nan, 0.05, 2.0], "end_cpu_s": [0.4, 0.5, 0.1, 2.5]}
    )
    x, y = ecdf_points(hits, 2.5, x="seconds")
    assert x.tolist() == [1e-3, 0.05, 0.3, 2.0, 2.5] and y.tolist() == [0.0, 0.25, 0.5, 0.75, 0.75]
    early = hits.assign(hitting_cpu_s=[0.3, np.nan, 1e-4, 2.0])
    assert ecdf_points(early, 2.5, x="seconds")[0].tolist() == [1e-4, 1e-4, 0.3, 2.0, 2.5]  # starts at the hit


def test_ecdf_figures_in_seconds(suite_folder):
    with pytest.raises(ResultsError, match="cpu_s"):  # stored before CPU time was recorded
        plot_folder(suite_folder, kind="ecdf", x="seconds")
    for path in sorted((suite_folder / "generations").glob("*.parquet")):
        table = pq.read_table(path)  # cpu_s null, as the schema has it for rows written without one
        index = table.schema.get_field_index("cpu_s")
        pq.write_table(table.set_column(index, "cpu_s", table.column("elapsed_s")), path)
    paths = plot_folder(suite_folder, kind="ecdf", x="seconds")
    names = ["all_ecdf_seconds.png", "artificial_global_ecdf_seconds.png", "real_local_ecdf_seconds.png"]
    assert sorted(p.name for p in paths) == names
    assert all(_png(path).std() > 0.01 for path in paths)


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
