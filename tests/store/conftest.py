"""Fixtures of the store tests: the engine tests' room, grid files and test-double plugin, whose runs fill folders."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ENGINE_TESTS = Path(__file__).resolve().parents[1] / "engine"
sys.path.insert(0, str(ENGINE_TESTS))  # engine_support and engine_doubles, which the tests here import too

_spec = importlib.util.spec_from_file_location("engine_test_fixtures", ENGINE_TESTS / "conftest.py")
_fixtures = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_fixtures)
room, make_grid, doubles = _fixtures.room, _fixtures.make_grid, _fixtures.doubles
