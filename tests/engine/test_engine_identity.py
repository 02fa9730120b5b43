"""Honest run identities: a run id changes whenever the run's result could; the random streams never move."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
import yaml

from slambench import maps
from slambench.algorithms import registered
from slambench.algorithms.base import Algorithm
from slambench.engine.grid_file import load_grid
from slambench.engine.grid_maps import map_contents, map_identity
from slambench.engine.identity import expand
from slambench.maps import base as map_base
from slambench.store.folder import ResultsFolder

HERE = Path(__file__).resolve().parent
PROJECT = HERE.parents[1]


def test_the_paper_grid_keeps_the_random_streams_of_c40cfd2():
    # A regression contract: the paper's reproduction was verified on these exact streams (computed at
    # commit c40cfd2, before versions and canonical parameters were part of the identity).
    pinned = json.loads((HERE / "paper_stream_keys.json").read_text())["runs"]
    specs = expand(load_grid(PROJECT / "configs" / "paper.yaml"))
    assert len(pinned) == len(specs) == 200
    cells = [(s.map_label, s.instance, s.problem, s.label, s.seed, str(s.stream_key)) for s in specs]
    assert cells == [
        (r["map"], r["instance"], r["problem"], r["algorithm"], r["seed"], r["stream_key"]) for r in pinned
    ]


def test_a_key_at_its_default_is_left_out_of_a_runs_identity():
    from slambench.engine.identity import LEFT_OUT_AT_DEFAULT, without_defaults

    assert without_defaults({"seed": 1, **LEFT_OUT_AT_DEFAULT}) == {"seed": 1}
    changed = {"budget": 100, "time_budget_s": 2.0, "optimum": False, "kernel": {"name": "truncated", "c": 0.3}}
    assert without_defaults(changed) == changed


def test_every_registered_method_declares_its_own_version():
    algorithms = registered()
    assert {"icp", "sga", "pso", "qiga", "gaqpr"} <= set(algorithms)
    for name, cls in algorithms.items():
        declared = next((klass.__dict__["version"] for klass in cls.__mro__ if "version" in klass.__dict__), None)
        assert "version" in cls.__dict__, f"{name} inherits its version instead of declaring it"
        assert isinstance(declared, str) and declared, name
    assert "version" not in Algorithm.__dict__  # no default a method could forget to override


def test_an_entry_restricted_to_some_problems_keeps_the_ids_of_its_runs_on_them(make_grid, doubles):
    everywhere = expand(load_grid(make_grid()))
    restricted = {"name": "engine-walk", "label": "walk-slow", "params": {"delay_s": 0.0001}, "problems": ["local"]}
    grid = load_grid(make_grid(algorithms=["engine-walk", restricted]))
    kept = expand(grid)
    dropped = [s for s in everywhere if s.label == "walk-slow" and s.problem == "global"]
    assert len(dropped) == 2 and [s.run_id for s in kept] == [s.run_id for s in everywhere if s not in dropped]
    assert "problems" not in load_grid(make_grid()).resolved()["algorithms"][0]  # grid.yaml as it was
    assert grid.resolved()["algorithms"][1]["problems"] == ["local"]


def test_an_algorithm_version_changes_the_ids_not_the_streams(make_grid, doubles, monkeypatch):
    from support.engine_doubles import RandomWalk

    before = expand(load_grid(make_grid()))
    monkeypatch.setattr(RandomWalk, "version", "2")
    after = expand(load_grid(make_grid()))
    assert len(after) == 8 and [s.algorithm_version for s in after] == ["2"] * len(after)
    assert all(a.run_id != b.run_id for a, b in zip(after, before, strict=True))
    assert [s.stream_key for s in after] == [s.stream_key for s in before]


def test_a_map_generator_version_is_in_the_id_of_built_in_maps_only(monkeypatch, room):
    from slambench.maps import scene

    artificial = {"name": "artificial"}
    assert map_identity(artificial)["source_version"] == scene.GENERATOR_VERSION
    assert "source_version" not in map_contents(artificial)  # the stream's view: no versions
    before = map_identity(artificial)
    source = maps._SOURCES["artificial"]
    monkeypatch.setitem(maps._SOURCES, "artificial", map_base._Source(source.build, source.description, "scene-next"))
    assert map_identity(artificial) != before and map_contents(artificial) == map_contents({"name": "artificial"})
    files = {"name": "room", "map": str(room / "room.txt"), "scan": str(room / "room-scan.txt")}
    assert "source_version" not in map_identity(files) and map_identity(files)["map"].startswith("sha256:")


@pytest.mark.parametrize("label", [None, "walk"])
def test_a_sweep_expands_into_labelled_plain_entries(make_grid, doubles, label):
    swept = {"name": "engine-walk", "sweep": {"delay_s": [0.0, 0.001, 0.002]}, "params": {}}
    if label:
        swept["label"] = label
    grid = load_grid(make_grid(algorithms=[swept]))
    prefix = label or "engine-walk"
    assert [a.label for a in grid.algorithms] == [f"{prefix}-delay_s{v}" for v in (0.0, 0.001, 0.002)]
    assert [a.params for a in grid.algorithms] == [{"delay_s": v} for v in (0.0, 0.001, 0.002)]
    written = yaml.safe_load(grid.to_yaml())["algorithms"]  # grid.yaml holds the expansion
    assert [entry["label"] for entry in written] == [a.label for a in grid.algorithms]
    assert all("sweep" not in entry for entry in written)
    specs = expand(grid)
    assert len(specs) == 3 * 2 * 2 and len({s.run_id for s in specs}) == len(specs)


def test_a_two_parameter_sweep_is_the_product_in_order():
    from slambench.engine.sweeps import expand_entry

    entry = {"params": {"w": 0.7}, "seeds": [3]}
    expanded = expand_entry(entry, "pso", "pso", {"vmax": [0.5, 1.0, 2.0], "c1": [1.5, 2.0]})
    assert [e["label"] for e in expanded] == [f"pso-vmax{v}-c1{c}" for v in (0.5, 1.0, 2.0) for c in (1.5, 2.0)]
    assert expanded[1] == {
        "name": "pso",
        "label": "pso-vmax0.5-c12.0",
        "params": {"w": 0.7, "vmax": 0.5, "c1": 2.0},
        "seeds": [3],
    }


def test_runs_of_another_algorithm_version_are_refused_in_one_line_and_replaced_by_force(
    make_grid, room, doubles, monkeypatch
):
    from support.engine_doubles import RandomWalk
    from typer.testing import CliRunner

    from slambench.cli import app

    def invoke(*args):
        return CliRunner().invoke(app, [str(arg) for arg in args])

    out, grid = room / "out", make_grid()
    assert invoke("run", grid, "--out", out, "--workers", "1").exit_code == 0
    old_ids = set(ResultsFolder(out).run_statuses())
    monkeypatch.setattr(RandomWalk, "version", "2")  # the method's behaviour changed since
    refused = invoke("run", grid, "--out", out, "--workers", "1")
    assert refused.exit_code == 2 and len(refused.stderr.splitlines()) == 1, refused.output
    assert "8 stored runs were made by other versions (engine-walk version 1, now 2)" in refused.stderr
    assert set(ResultsFolder(out).run_statuses()) == old_ids  # nothing changed
    status = invoke("status", out, "--json")
    assert status.exit_code == 1, status.output
    state = json.loads(status.stdout)
    assert (state["total"], state["done"], state["missing"], state["stale"], state["complete"]) == (8, 0, 8, 8, False)
    versions = {(v["algorithm"], v["version"]): v["runs"] for v in state["versions"]}
    assert versions == {("engine-walk", "1"): 4, ("walk-slow", "1"): 4}
    replaced = invoke("run", grid, "--out", out, "--workers", "1", "--force")
    assert replaced.exit_code == 0, replaced.output
    runs = pd.read_parquet(out / "runs")
    assert len(runs) == 8 and set(runs.algorithm_version) == {"2"} and not set(runs.run_id) & old_ids
    final = invoke("status", out)
    assert final.exit_code == 0 and "8 runs: 8 done, 0 failed, 0 missing" in final.stdout
    assert "engine-walk version 2: 4 runs" in final.stdout


def test_a_sweep_runs_as_one_algorithm_per_combination(make_grid, room, doubles):
    from slambench.engine.runner import run_grid

    swept = {"name": "engine-walk", "label": "walk", "sweep": {"delay_s": [0.0, 0.001]}}
    grid = load_grid(make_grid(algorithms=[swept], problems=["local"]))
    outcome = run_grid(grid, room / "out", workers=1)
    assert outcome.exit_code == 0
    runs = pd.read_parquet(room / "out" / "runs")
    assert sorted(runs.algorithm.unique()) == ["walk-delay_s0.0", "walk-delay_s0.001"]
    assert set(runs.params) == {'{"delay_s":0.0}', '{"delay_s":0.001}'}
    stored = yaml.safe_load((room / "out" / "grid.yaml").read_text())
    assert [entry["label"] for entry in stored["algorithms"]] == ["walk-delay_s0.0", "walk-delay_s0.001"]
