"""Shared fixtures. The paper's original data lives outside the project, in ../shared/paper-data.

The fixtures of the engine's room and doubles and of the synthetic results folders come from the support
package (pytest_plugins below), so that every test folder has them whatever order the folders are collected in.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import yaml

pytest.register_assert_rewrite("support")  # the helpers' asserts explain their failures as a test's do
pytest_plugins = ["support.engine", "support.results"]

PROJECT_ROOT = Path(__file__).resolve().parents[1]
PAPER_DATA = Path(os.environ.get("SLAMBENCH_PAPER_DATA", PROJECT_ROOT.parent / "shared" / "paper-data"))


def _paper_entries() -> dict[str, dict]:
    """The authors' maps and boxes as map entries, from the one place they are written: configs/paper-original.yaml.

    The grid names the files relative to itself; here they are found in PAPER_DATA (SLAMBENCH_PAPER_DATA overrides).
    """
    grid = yaml.safe_load((PROJECT_ROOT / "configs" / "paper-original.yaml").read_text())
    return {
        entry["name"]: {
            **entry,
            "map": str(PAPER_DATA / Path(entry["map"]).name),
            "scan": str(PAPER_DATA / Path(entry["scan"]).name),
        }
        for entry in grid["maps"]
    }


PAPER_ENTRIES = _paper_entries()


@pytest.fixture(autouse=True, scope="session")
def _isolated_cache(tmp_path_factory: pytest.TempPathFactory):
    # Tests never read or write the user's cache of distance fields and maps: a user's SLAMBENCH_CACHE is
    # replaced (not kept, as setdefault would) for the session and given back afterwards.
    # Under pytest-xdist the workers share one (their session's base folder's parent): a suite or a bound grid
    # built by one is read by the others, as on a user's machine; every cache file is written atomically.
    previous = os.environ.get("SLAMBENCH_CACHE")
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = tmp_path_factory.getbasetemp().parent / "slambench-cache"
        shared.mkdir(exist_ok=True)
        os.environ["SLAMBENCH_CACHE"] = str(shared)
    else:
        os.environ["SLAMBENCH_CACHE"] = str(tmp_path_factory.mktemp("slambench-cache"))
    yield
    if previous is None:
        os.environ.pop("SLAMBENCH_CACHE", None)
    else:
        os.environ["SLAMBENCH_CACHE"] = previous


@pytest.fixture(scope="session")
def paper_data() -> Path:
    if not (PAPER_DATA / "roboMap.txt").is_file():
        pytest.skip(f"the paper's original data is not at {PAPER_DATA} (it lives in ../shared, outside the project)")
    return PAPER_DATA


@pytest.fixture(scope="session")
def paper_entries(paper_data: Path) -> dict[str, dict]:
    return PAPER_ENTRIES
