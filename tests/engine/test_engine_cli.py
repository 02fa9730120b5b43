"""`slambench run` and `slambench status` on the command line: exit codes, one-line errors for bad grids (nothing
written), determinism, status."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pandas as pd
import pytest
import yaml
from support.engine import comparable, grid_data, slambench, write_older_layout
from typer.testing import CliRunner

from slambench.cli import app
from slambench.store.folder import ResultsFolder

runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, [str(arg) for arg in args])


def scan_file(room: Path, name: str, text: str) -> dict:
    (room / name).write_text(text)
    return {"maps": [{"name": "room", "map": "room.txt", "scan": name}]}


def map_file(room: Path, name: str, text: str) -> dict:
    (room / name).write_text(text)
    return {"maps": [{"name": "room", "map": name, "scan": "room-scan.txt"}]}


# id -> (grid file text, or a function of the room folder giving overrides), a fragment of the message
BAD_GRIDS = {
    "yaml-syntax": ("name: room\nseeds: [1, 2\ngenerations: 3\n", "grid.yaml:3: YAML syntax error"),
    "duplicate-yaml-key": (lambda room: None, "duplicate key 'seeds'"),
    "not-a-mapping": ("- name\n- seeds\n", "a grid file is a mapping"),
    "empty-file": ("", "found an empty file"),
    "unknown-key": ({"colour": "red"}, "grid.yaml:{line of colour}: colour: unknown key; known keys: name, seeds"),
    "missing-key": ({"generations": None}, "generations: required key missing"),
    "wrong-type": ({"generations": "ten"}, "generations: Input should be a valid integer"),
    "float-population": ({"population": 2.5}, "population: Input should be a valid integer"),
    "unknown-algorithm": ({"algorithms": ["nope"]}, "algorithms.0: unknown algorithm 'nope'"),
    "unknown-param": (
        {"algorithms": [{"name": "engine-walk", "params": {"speed": 1}}]},
        "algorithms.0: bad parameter for 'engine-walk': speed",
    ),
    "unknown-algorithm-key": ({"algorithms": [{"name": "pso", "parms": {}}]}, "algorithms.0.parms: unknown key"),
    "duplicate-labels": (
        {"algorithms": ["engine-walk", {"name": "engine-fail", "label": "engine-walk"}]},
        "algorithms.1.label: label 'engine-walk' is already used",
    ),
    "unknown-map": ({"maps": ["atlantis"]}, "unknown map 'atlantis'"),
    "missing-map-file": ({"maps": [{"name": "room", "map": "nowhere.txt", "scan": "room-scan.txt"}]}, "file not found"),
    "malformed-map-file": (lambda room: map_file(room, "bad.txt", "1, 2\n3, two\n"), "bad.txt:2: not a number"),
    "nan-in-scan": (lambda room: scan_file(room, "nan.txt", "1, 2, 0\n2\n0, 1\nnan, 2\n"), "nan.txt:4: non-finite"),
    "empty-scan": (lambda room: scan_file(room, "empty.txt", "1, 2, 0\n0\n"), "empty.txt:2: empty scan"),
    "duplicate-map-names": (
        {"maps": [{"name": "room", "map": "room.txt", "scan": "room-scan.txt"}] * 2},
        "maps.1.name: map name 'room' is already used",
    ),
    "empty-seeds": ({"seeds": []}, "seeds: List should have at least 1 item"),
    "zero-seeds": ({"seeds": 0}, "seeds: a seed count must be at least 1"),
    "negative-seed": ({"seeds": [0, -1]}, "seeds: seeds must be non-negative integers"),
    "repeated-seed": ({"seeds": [1, 1]}, "seeds: seeds must not repeat"),
    "negative-generations": ({"generations": -5}, "generations: Input should be greater than 0"),
    "zero-population": ({"population": 0}, "population: Input should be greater than 0"),
    "unknown-problem": (
        {"problems": ["regional"]},
        "problems.0: Input should be 'local', 'global', 'tracking' or 'kidnapped'",
    ),
    "algorithm-problem-not-in-grid": (
        {"problems": ["local"], "algorithms": [{"name": "engine-walk", "problems": ["global"]}]},
        "algorithm 'engine-walk': problems ['global'] are not among the grid's ['local']",
    ),
    "missing-population": ({"population": None}, "give 'population' (poses per generation)"),
    "single-scan-and-sequential-problems": (
        {"problems": ["local", "tracking"]},
        "a grid's problems are single-scan (local, global) or sequential (tracking, kidnapped), not both",
    ),
    "sequential-method-on-single-scan-problems": (
        {"algorithms": ["relocalise-track"]},
        "algorithms.0.name: 'relocalise-track' localises from a sequence of scans",
    ),
    "single-scan-method-on-sequential-problems": (
        {"problems": ["tracking"]},
        "algorithms.0.name: 'engine-walk' localises from one scan",
    ),
    "single-scan-map-on-sequential-problems": (
        {"problems": ["kidnapped"], "algorithms": ["relocalise-track"]},
        "maps.0: the problems kidnapped run on windows of a log: give map 'room' 'sequences: N'",
    ),
    "sequences-of-a-file-map": (
        {"maps": [{"name": "room", "map": "room.txt", "scan": "room-scan.txt", "sequences": 2}]},
        "maps.0.sequences: 'sequences:' makes windows of a log's scans",
    ),
    "unknown-objective": ({"objective": "fast"}, "objective: unknown objective 'fast'; known: field, exact"),
    "defaults-written-out": (
        {"algorithms": ["engine-walk", {"name": "engine-walk", "label": "w", "params": {"delay_s": 0.0}}]},
        "algorithms.1: the same algorithm and parameters as algorithms.0",
    ),
    "sweep-too-large": (
        {"algorithms": [{"name": "engine-walk", "sweep": {"delay_s": [i * 1e-4 for i in range(1001)]}}]},
        "algorithms.0.sweep: the sweep has 1001 combinations (1001); at most 1000",
    ),
    "sweep-same-params": (
        {"algorithms": [{"name": "engine-walk", "sweep": {"delay_s": [0, 0.0]}}]},
        "algorithms.0.sweep: the same algorithm and parameters as algorithms.0.sweep",
    ),
    "sweep-label-collision": (
        {"algorithms": ["engine-walk", {"name": "engine-walk", "label": "engine", "sweep": {"walk": [1]}}]},
        "algorithms.1.sweep: bad parameter for 'engine-walk': walk",
    ),
    "sweep-label-taken": (
        {
            "algorithms": [
                {"name": "engine-walk", "label": "w-delay_s0.5"},
                {"name": "engine-walk", "label": "w", "sweep": {"delay_s": [0.5]}},
            ]
        },
        "algorithms.1.sweep: label 'w-delay_s0.5' is already used by algorithms.0",
    ),
    "sweep-and-params": (
        {"algorithms": [{"name": "engine-walk", "params": {"delay_s": 0.1}, "sweep": {"delay_s": [0.2]}}]},
        "algorithms.0.sweep: delay_s is both in params and in sweep",
    ),
    "sweep-empty-list": (
        {"algorithms": [{"name": "engine-walk", "sweep": {"delay_s": []}}]},
        "algorithms.0.sweep.delay_s: List should have at least 1 item",
    ),
    "sweep-bad-value": (
        {"algorithms": [{"name": "engine-walk", "sweep": {"delay_s": [0.1, -1]}}]},
        "algorithms.0.sweep: bad parameter for 'engine-walk': delay_s",
    ),
    "bad-success": ({"success": {"translation_m": -1}}, "success.translation_m: Input should be greater than 0"),
    "bad-name": ({"name": "a/b"}, "name: String should match pattern"),
    "kernel-c-zero": ({"kernels": [{"name": "truncated", "c": 0}]}, "kernels.0.c: kernel 'truncated': c must be"),
    "kernel-unknown": ({"kernels": ["squared", "gaussian"]}, "kernels.1: unknown kernel 'gaussian'; known:"),
    "kernel-sigma-zero": ({"kernels": [{"name": "likelihood", "sigma_hit": 0}]}, "kernels.0.sigma_hit: kernel"),
    "time-budget-zero": (
        {"time_budget_s": 0},
        ":{line of time_budget_s}: time_budget_s: Input should be greater than 0",
    ),
    "time-budget-text": ({"time_budget_s": "soon"}, "time_budget_s: Input should be a valid number"),
}


def write_bad_grid(room: Path, case) -> Path:
    content, _ = BAD_GRIDS[case]
    path = room / "grid.yaml"
    if callable(content):
        overrides = content(room)
        if overrides is None:  # the duplicate key: YAML text
            text = yaml.safe_dump(grid_data(), sort_keys=False) + "seeds: 3\n"
            path.write_text(text)
            return path
        content = overrides
    if isinstance(content, dict):
        data = grid_data(**content)
        data = {key: value for key, value in data.items() if value is not None}
        content = yaml.safe_dump(data, sort_keys=False)
    path.write_text(content)
    return path


def expected_fragment(path: Path, fragment: str) -> str:
    """`fragment` with "{line of KEY}" replaced by the line of the top-level KEY in the file as the dumper wrote it
    (so that the test names the key path, not the dumper's layout)."""
    match = re.search(r"\{line of (\w+)\}", fragment)
    if match is None:
        return fragment
    key = match.group(1)
    lines = path.read_text().splitlines()
    number = next(index for index, text in enumerate(lines, start=1) if text.startswith(f"{key}:"))
    return fragment.replace(match.group(0), str(number))


@pytest.mark.parametrize("case", sorted(BAD_GRIDS))
def test_a_bad_grid_is_one_line_exit_2_and_nothing_written(case, room, doubles):
    path = write_bad_grid(room, case)
    out = room / "results" / "out"
    result = invoke("run", path, "--out", out)
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("slambench: error: "), result.stderr
    assert expected_fragment(path, BAD_GRIDS[case][1]) in lines[0]
    assert "Traceback" not in result.stderr + result.stdout
    assert not (room / "results").exists()


def test_a_bad_grid_leaves_an_existing_results_folder_unchanged(make_grid, room, doubles):
    out = room / "out"
    assert invoke("run", make_grid(), "--out", out, "--workers", "1").exit_code == 0
    before = {path: (path.stat().st_mtime_ns, path.stat().st_size) for path in out.rglob("*")}
    result = invoke("run", write_bad_grid(room, "unknown-param"), "--out", out)
    assert result.exit_code == 2
    assert {path: (path.stat().st_mtime_ns, path.stat().st_size) for path in out.rglob("*")} == before


def test_the_real_entry_point_prints_one_line_without_traceback(room, doubles):
    process = slambench("run", str(write_bad_grid(room, "nan-in-scan")), "--out", str(room / "out"))
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 2 and stdout == ""
    assert stderr.count("\n") == 1 and stderr.startswith("slambench: error: ") and "nan.txt:4" in stderr
    assert not (room / "out").exists()


def test_workers_1_and_2_give_identical_tables(make_grid, room, doubles):
    grid = make_grid(seeds=3, generations=5)
    for workers in ("1", "2"):
        result = invoke("run", grid, "--out", room / f"w{workers}", "--workers", workers)
        assert result.exit_code == 0, result.output
        assert f"w{workers}: 12 runs done, 0 skipped (already stored), 0 failed of 12" in result.stdout
    for table, keys in (("runs", ["run_id"]), ("generations", ["run_id", "generation"])):
        one, two = (pd.read_parquet(room / f"w{w}" / table) for w in ("1", "2"))
        assert len(one) == len(two) > 0
        pd.testing.assert_frame_equal(comparable(one, keys), comparable(two, keys))


def test_a_failing_algorithm_gives_failed_rows_the_rest_complete_exit_1(make_grid, room, doubles):
    out = room / "out"
    result = invoke("run", make_grid(algorithms=["engine-walk", "engine-fail"]), "--out", out, "--workers", "2")
    assert result.exit_code == 1, result.output
    assert "4 runs done, 0 skipped (already stored), 4 failed of 8" in result.stdout
    failed_line = next(line for line in result.stdout.splitlines() if line.startswith("failed: "))
    assert failed_line.count("engine-fail") == 4 and "room/room-scan/global/engine-fail/seed 1" in failed_line
    runs = pd.read_parquet(out / "runs")
    assert (
        runs.groupby("algorithm")["status"].agg(set) == pd.Series({"engine-fail": {"failed"}, "engine-walk": {"ok"}})
    ).all()
    status = invoke("status", out)
    assert status.exit_code == 1  # not complete: some runs failed
    assert "8 runs: 4 done, 4 failed, 0 missing" in status.stdout


def test_status_counts_missing_runs(make_grid, room, doubles):
    out = room / "out"
    invoke("run", make_grid(), "--out", out, "--workers", "1")
    folder = ResultsFolder(out)
    folder.remove_runs(sorted(folder.run_statuses())[:3])
    result = invoke("status", out)
    assert result.exit_code == 1 and "8 runs: 5 done, 0 failed, 3 missing" in result.stdout
    assert invoke("status", room / "nowhere").exit_code == 2


def test_run_defaults_to_results_name(make_grid, room, doubles, monkeypatch):
    monkeypatch.chdir(room)
    result = invoke("run", make_grid(), "--workers", "1")
    assert result.exit_code == 0 and (room / "results" / "room" / "runs").is_dir()


def test_the_real_algorithms_run_through_the_pool(make_grid, room):
    grid = make_grid(algorithms=["icp", "sga", "pso", "qiga", "gaqpr"], generations=6, population=8)
    result = invoke("run", grid, "--out", room / "out")
    assert result.exit_code == 0, result.output
    runs = pd.read_parquet(room / "out" / "runs")
    assert len(runs) == 20 and set(runs["status"]) == {"ok"}
    assert all(math.isfinite(value) for value in runs["exact_best_error"])


def test_out_naming_a_file_is_one_line_exit_2(make_grid, room, doubles):
    (room / "taken").write_text("not a folder")
    result = invoke("run", make_grid(), "--out", room / "taken")
    assert result.exit_code == 2 and "taken: the results folder is a file" in result.stderr
    assert (room / "taken").read_text() == "not a folder"


@pytest.mark.parametrize("content", [b"", b"garbage"], ids=["zero-bytes", "not-parquet"])
def test_a_corrupt_segment_is_set_aside_by_run_and_reported_by_status(make_grid, room, doubles, content):
    out = room / "out"
    assert invoke("run", make_grid(), "--out", out, "--workers", "1").exit_code == 0
    (victim,) = ResultsFolder(out).segment_paths()  # 8 runs: one segment
    victim.write_bytes(content)
    status = invoke("status", out)
    assert status.exit_code == 1, status.output
    assert f"unreadable: {victim} (" in status.stdout and "8 runs: 0 done, 0 failed, 8 missing" in status.stdout
    result = invoke("run", make_grid(), "--out", out, "--workers", "1")
    assert result.exit_code == 0, result.output
    notes = [line for line in result.stdout.splitlines() if line.startswith("set aside ")]
    assert len(notes) == 1 and str(victim) in notes[0] and f".corrupt-{victim.name}" in notes[0]
    assert "8 runs done, 0 skipped" in result.stdout  # the set-aside segment's runs are redone
    assert (out / "runs" / f".corrupt-{victim.name}").read_bytes() == content  # kept for a look
    assert (out / "generations" / f".corrupt-{victim.name}").is_file()  # its pair, out of the readers' way
    assert pd.read_parquet(out / "runs").run_id.nunique() == 8 == len(pd.read_parquet(out / "runs"))
    assert invoke("status", out).exit_code == 0


@pytest.mark.parametrize("content", [b"", b"garbage"], ids=["zero-bytes", "not-parquet"])
def test_a_corrupt_run_file_of_an_older_folder_is_set_aside_alone(make_grid, room, doubles, content):
    out = room / "out"
    assert invoke("run", make_grid(), "--out", out, "--workers", "1").exit_code == 0
    write_older_layout(out)
    victim = sorted((out / "runs").glob("*.parquet"))[0]
    victim.write_bytes(content)
    status = invoke("status", out)
    assert f"unreadable: {victim} (" in status.stdout and "8 runs: 7 done, 0 failed, 1 missing" in status.stdout
    result = invoke("run", make_grid(), "--out", out, "--workers", "1")
    assert result.exit_code == 0, result.output
    assert "1 runs done, 7 skipped" in result.stdout  # only the set-aside run is redone
    assert (out / "runs" / f".corrupt-{victim.name}").read_bytes() == content
    assert pd.read_parquet(out / "runs").run_id.nunique() == 8 == len(pd.read_parquet(out / "runs"))


def test_progress_goes_to_stderr_and_the_summary_to_stdout(make_grid, room):
    process = slambench("run", str(make_grid()), "--out", str(room / "out"), "--workers", "2")
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 0, stderr
    assert stdout == f"{room / 'out'}: 8 runs done, 0 skipped (already stored), 0 failed of 8\n"
    lines = stderr.splitlines()
    assert lines[0] == "8 runs to do, 0 already stored"
    assert sorted(int(line[1 : line.index("/")]) for line in lines[1:]) == list(range(1, 9))
    assert all(line.endswith(" s") and ": ok in " in line for line in lines[1:])


def test_quiet_prints_only_the_summary(make_grid, room):
    grid = make_grid(algorithms=["engine-walk", "engine-fail"])
    process = slambench("run", str(grid), "--out", str(room / "out"), "--workers", "2", "--quiet")
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 1 and stderr == ""
    summary, failed = stdout.splitlines()
    assert summary == f"{room / 'out'}: 4 runs done, 0 skipped (already stored), 4 failed of 8"
    assert failed.startswith("failed: ") and failed.count("engine-fail") == 4
