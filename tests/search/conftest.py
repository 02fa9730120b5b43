"""Fixtures of the objective tests: the four maps of the issue and a small synthetic room."""

from __future__ import annotations

import pytest

import slambench
from slambench.search.problem import Problem

EMBEDDED_MAPS = ("artificial", "real")
PAPER_MAPS = ("paper-artificial", "paper-real")


@pytest.fixture(scope="session", params=EMBEDDED_MAPS + PAPER_MAPS)
def field_problem(request: pytest.FixtureRequest) -> Problem:
    """The global problem of each of the four maps with the field objective (paper maps skip when absent)."""
    paper = request.param in PAPER_MAPS
    entry = request.getfixturevalue("paper_entries")[request.param] if paper else request.param
    return slambench.load_problem(entry, "global", objective="field")
