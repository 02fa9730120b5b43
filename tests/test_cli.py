"""The command line's own behaviour (slambench/cli.py): help and version, bad options, the commands that act on
every results folder under results/, and one-line errors; what the run and status commands do is the engine's
(tests/engine/test_engine_cli.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from support.engine import slambench
from typer.testing import CliRunner

from slambench.cli import app

runner = CliRunner()


def invoke(*args: str):
    return runner.invoke(app, [str(arg) for arg in args])


def test_plot_and_report_without_results_exit_2(room, monkeypatch):
    monkeypatch.chdir(room)
    for command in ("plot", "report"):
        result = invoke(command)
        assert result.exit_code == 2 and result.stderr.startswith("slambench: error: no results under results/")


def test_report_and_plot_act_on_every_results_folder(make_grid, room, doubles, monkeypatch):
    monkeypatch.chdir(room)
    invoke("run", make_grid(), "--workers", "1")
    invoke("run", make_grid("second.yaml", name="second"), "--workers", "1")
    report = invoke("report")
    assert report.exit_code == 0, report.output
    assert "== results/room" in report.stdout and "== results/second" in report.stdout
    assert (room / "results" / "room" / "summary.md").is_file()
    plot = invoke("plot", "results/room", "--format", "svg")
    assert plot.exit_code == 0, plot.output
    figures = plot.stdout.splitlines()[1:]
    assert figures and all(Path(line.strip()).suffix == ".svg" for line in figures)
    assert invoke("plot", "--x", "minutes").exit_code == 2


@pytest.mark.parametrize(
    "args", [[], ["run"], ["status"], ["plot"], ["report"], ["maps"], ["maps", "show"]], ids=lambda a: " ".join(a)
)
def test_help_everywhere(args):
    result = invoke(*args, "--help")
    assert result.exit_code == 0 and "Usage" in result.stdout


def test_version():
    from slambench import __version__

    result = invoke("--version")
    assert result.exit_code == 0 and result.stdout.strip() == f"slambench {__version__}"


def test_maps_lists_and_refuses_unknown_names(tmp_path):
    listed = invoke("maps")
    assert listed.exit_code == 0 and "artificial" in listed.stdout
    result = invoke("maps", "show", "atlantis", "--out", tmp_path / "x.png")
    assert result.exit_code == 2 and len(result.stderr.splitlines()) == 1 and "atlantis" in result.stderr


def test_report_claims_writes_the_claims_table(make_grid, room, doubles, monkeypatch):
    monkeypatch.chdir(room)
    invoke("run", make_grid(), "--workers", "1")
    result = invoke("report", "results/room", "--claims")
    assert result.exit_code == 0, result.output
    assert "# The paper's claims against results/room" in result.stdout
    assert (room / "results" / "room" / "claims.md").read_text() in result.stdout


@pytest.mark.parametrize(
    "args",
    [
        ["run", "grid.yaml", "--workers", "0"],
        ["plot", "--format", "jpg"],
        ["plot", "--x", "minutes"],
        ["run"],
        ["nope"],
    ],
    ids=" ".join,
)
def test_a_bad_option_is_one_line_exit_2(args, room):
    process = slambench(*args, cwd=room)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 2 and stdout == ""
    assert stderr.count("\n") == 1 and stderr.startswith("slambench: error: "), stderr
