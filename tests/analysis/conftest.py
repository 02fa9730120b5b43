"""Fixtures of the analysis tests: a synthetic results folder written once, and a private copy per test."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from fixture_results import write_fixture_results


@pytest.fixture(scope="session")
def pristine_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_fixture_results(tmp_path_factory.mktemp("analysis") / "fixture")


@pytest.fixture
def results_folder(pristine_results: Path, tmp_path: Path) -> Path:
    # Report and plot write into the folder; each test gets its own copy so tests stay independent.
    return Path(shutil.copytree(pristine_results, tmp_path / "fixture"))


@pytest.fixture(scope="session")
def pristine_suite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The fixture with the second wave's columns: three instances per map, E* known for two, all outcomes."""
    return write_fixture_results(tmp_path_factory.mktemp("analysis") / "suite", seeds=6, suite=True)


@pytest.fixture
def suite_folder(pristine_suite: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(pristine_suite, tmp_path / "suite"))
