"""Grids of suites: instance and degeneracy in every row, resume after a kill, bad suite entries through the CLI."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import pandas as pd
import pytest
import yaml
from support.engine import comparable, slambench, wait_for
from typer.testing import CliRunner

from slambench.cli import app
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.store.folder import ResultsFolder

SUITES = [{"name": "artificial", "queries": 5, "query_seed": 0}, {"name": "real", "queries": 5, "query_seed": 0}]
SUITE_GRID = {
    "maps": SUITES,
    "seeds": 2,
    "generations": 3,
    "population": 6,
    "algorithms": [{"name": "engine-walk", "params": {"delay_s": 0.02}}, "pso"],
}
TOTAL = 2 * 5 * 2 * 2 * 2  # maps x instances x problems x algorithms x seeds


def stored_count(folder: Path) -> int:
    return len(ResultsFolder(folder).run_statuses())


def test_a_grid_expands_each_suite_into_its_instances(make_grid, doubles):
    specs = expand(load_grid(make_grid(**SUITE_GRID)))
    assert len(specs) == TOTAL and len({spec.run_id for spec in specs}) == TOTAL
    instances = {(spec.map_label, spec.instance) for spec in specs}
    assert len(instances) == 10
    assert {instance for label, instance in instances if label == "artificial"} == {f"q0{n}" for n in range(5)}
    assert all(instance.startswith("scan-") for label, instance in instances if label == "real")


@pytest.mark.slow
def test_a_grid_of_two_suites_runs_resumes_after_a_kill_and_records_instance_and_degeneracy(make_grid, room):
    grid = str(make_grid(**SUITE_GRID))
    killed, clean = room / "killed", room / "clean"
    process = slambench("run", grid, "--out", str(killed), "--workers", "2")
    wait_for(lambda: stored_count(killed) >= 3 or process.poll() is not None, timeout=120)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    interrupted = stored_count(killed)
    assert 3 <= interrupted < TOTAL, "the run finished before it could be killed"
    resumed = slambench("run", grid, "--out", str(killed), "--workers", "2")
    stdout, stderr = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, stderr
    assert f"{TOTAL - interrupted} runs done, {interrupted} skipped" in stdout
    reference = slambench("run", grid, "--out", str(clean), "--workers", "1")
    assert reference.wait(timeout=300) == 0

    runs, generations = pd.read_parquet(killed / "runs"), pd.read_parquet(killed / "generations")
    assert len(runs) == TOTAL and runs["run_id"].is_unique and (runs["status"] == "ok").all()
    assert runs["instance"].notna().all() and runs["degeneracy"].notna().all()
    assert generations["instance"].notna().all()
    assert runs.groupby("map")["instance"].nunique().to_dict() == {"artificial": 5, "real": 5}
    # The degeneracy belongs to the instance: the same in all its runs, different between instances.
    per_instance = runs.groupby(["map", "instance"])["degeneracy"]
    assert (per_instance.nunique() == 1).all() and per_instance.first().nunique() == 10
    clean_runs = pd.read_parquet(clean / "runs")
    pd.testing.assert_frame_equal(comparable(runs, ["run_id"]), comparable(clean_runs, ["run_id"]))


def write_ros_map(room: Path, **meta) -> None:
    (room / "m.yaml").write_text(yaml.safe_dump({"image": "m.pgm", "resolution": 0.1, "origin": [0, 0, 0], **meta}))


BAD_SUITES = {
    "zero-queries": ({"name": "real", "queries": 0}, "grid.yaml:7: maps.0.queries: 'queries' must be a positive"),
    "too-many-queries": ({"name": "real", "queries": 5000}, "maps.0.queries: asked for 5000 queries"),
    "queries-on-a-file-map": (
        {"name": "room", "map": "room.txt", "scan": "room-scan.txt", "queries": 3},
        "maps.0.queries: 'queries:' makes a suite",
    ),
    "missing-scan-file": (
        {"name": "room", "map": "room.txt", "scans": ["room-scan.txt", "nope.txt"]},
        "nope.txt: maps.room.scan: file not found",
    ),
    "missing-log": ({"name": "mylog", "log": "intel.log", "queries": 3}, "intel.log: maps.mylog.log: file not found"),
    "log-without-lasers": ({"name": "mylog", "log": "empty.log", "queries": 3}, "empty.log: no laser scans"),
    "missing-pgm": ({"name": "ros", "map": "m.yaml", "scan": "room-scan.txt"}, "m.yaml: image: image file not found"),
    "yaml-without-resolution": (
        {"name": "ros", "map": "bad.yaml", "scan": "room-scan.txt"},
        "bad.yaml: resolution: required key missing",
    ),
}


@pytest.mark.parametrize("entry, message", BAD_SUITES.values(), ids=BAD_SUITES.keys())
def test_bad_suite_entries_exit_2_with_one_line_and_write_nothing(make_grid, room, doubles, entry, message):
    write_ros_map(room)
    (room / "bad.yaml").write_text("image: m.pgm\norigin: [0, 0, 0]\n")
    (room / "empty.log").write_text("PARAM a 1\n")
    grid = make_grid(maps=[entry])
    out = room / "out"
    result = CliRunner().invoke(app, ["run", str(grid), "--out", str(out)])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], lines
    assert not out.exists()
