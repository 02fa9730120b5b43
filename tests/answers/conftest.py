"""Fixtures of the answer-key tests: the engine tests' room, grid files and test-double plugin (tests/engine).

The answer key is checked through runs too (E* and the truth offsets in the run rows), on the engine tests' small
room and doubles: their helpers module is put on the path, and its fixtures are the engine tests' own.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import yaml

ENGINE_TESTS = Path(__file__).resolve().parents[1] / "engine"
sys.path.insert(0, str(ENGINE_TESTS))
from engine_support import DOUBLES, HERE, PLUGIN, grid_data, write_room  # noqa: E402


@pytest.fixture
def room(tmp_path: Path) -> Path:
    """tmp_path with the room's map and scan in it."""
    write_room(tmp_path)
    return tmp_path


@pytest.fixture
def make_grid(room: Path):
    """make_grid(**overrides) -> path of a grid file beside the room's files."""

    def make(filename: str = "grid.yaml", **overrides) -> Path:
        path = room / filename
        path.write_text(yaml.safe_dump(grid_data(**overrides), sort_keys=False))
        return path

    return make


@pytest.fixture
def doubles(monkeypatch: pytest.MonkeyPatch):
    """The engine tests' doubles registered here and, through SLAMBENCH_PLUGINS, in every worker; removed after."""
    from slambench.algorithms import base

    monkeypatch.setenv("SLAMBENCH_PLUGINS", PLUGIN)
    monkeypatch.syspath_prepend(str(HERE))
    yield
    for name in DOUBLES:
        base.unregister(name)
    sys.modules.pop(PLUGIN, None)
