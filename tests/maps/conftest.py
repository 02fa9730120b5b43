"""Fixtures of the maps tests: the standard datasets' files, outside the project (SLAMBENCH_CARMEN names them)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[2]
CARMEN = Path(os.environ.get("SLAMBENCH_CARMEN", PROJECT_ROOT.parent / "shared" / "carmen"))


@pytest.fixture(autouse=True)
def _no_user_data_folders(tmp_path_factory, monkeypatch):
    # No test reads the user's SLAMBENCH_DATA or downloads into the user's cache folder.
    from slambench.maps import datasets

    monkeypatch.delenv(datasets.DATA_ENV, raising=False)
    downloads = tmp_path_factory.mktemp("downloads")
    monkeypatch.setattr(datasets, "download_folder", lambda: downloads)


@pytest.fixture
def carmen(monkeypatch) -> Path:
    """SLAMBENCH_DATA set to the folder of the nine corrected logs as distributed; skipped when it is absent."""
    if not (CARMEN / "SHA256SUMS").is_file():
        pytest.skip(f"the corrected CARMEN logs are not at {CARMEN} (they live in ../shared, outside the project)")
    monkeypatch.setenv("SLAMBENCH_DATA", str(CARMEN))
    return CARMEN
