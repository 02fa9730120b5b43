"""The tuning tests' file writer (support.tuning's small tuning file, with section keys replaced)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from support.tuning import tuning_data


@pytest.fixture
def write_tuning(tmp_path: Path):
    def write(data: dict | None = None, **section) -> Path:
        path = tmp_path / "tuning.yaml"
        path.write_text(yaml.safe_dump(data if data is not None else tuning_data(**section), sort_keys=False))
        return path

    return write
