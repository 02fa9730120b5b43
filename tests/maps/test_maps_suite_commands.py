"""`slambench maps` lists the suites' sizes; `slambench maps show` draws a suite's contact sheet."""

from __future__ import annotations

import re

import pytest
from PIL import Image
from typer.testing import CliRunner

from slambench.cli import app
from slambench.errors import InputError
from slambench.maps.suites import capacity, instances

runner = CliRunner()


@pytest.mark.slow
def test_maps_lists_the_suite_sizes_of_the_built_in_maps():
    result = runner.invoke(app, ["maps"])
    assert result.exit_code == 0, result.output
    largest = capacity({"name": "real"})
    assert f"suite {{name: real, queries: N, query_seed: S}}: N up to {largest}" in result.output
    assert "suite {name: artificial, queries: N, query_seed: S}: any N" in result.output
    # The capacity is exact: that many instances can be drawn, one more cannot.
    assert len(instances({"name": "real", "queries": largest})) == largest
    with pytest.raises(InputError, match=f"asked for {largest + 1} queries, but the rule finds only {largest}"):
        instances({"name": "real", "queries": largest + 1})


def test_maps_show_draws_one_panel_per_instance(tmp_path):
    out = tmp_path / "sheet.png"
    result = runner.invoke(app, ["maps", "show", "real", "--queries", "3", "--query-seed", "2", "--out", str(out)])
    assert result.exit_code == 0, result.output
    with Image.open(out) as image:
        assert image.width > 3 * 250 and image.height > 250
    entry = runner.invoke(app, ["maps", "show", "{name: artificial, queries: 2}", "--out", str(tmp_path / "a.png")])
    assert entry.exit_code == 0 and (tmp_path / "a.png").is_file()


def test_maps_show_refuses_a_bad_suite_with_one_line():
    result = runner.invoke(app, ["maps", "show", "real", "--queries", "0", "--out", "/nonexistent/x.png"])
    assert result.exit_code == 2
    expected = r"slambench: error: maps\.real\.queries: 'queries' must be a positive integer, not 0\n"
    assert re.fullmatch(expected, result.stderr)
