"""`slambench status` of a folder whose grid's runs cannot be listed here (its log moved away): an estimate from
the grid's axes, said to be one, that counts every kernel and each algorithm entry's own seeds."""

from __future__ import annotations

import yaml

from slambench.engine.status import folder_status
from slambench.store.folder import ResultsFolder


def test_a_grid_that_cannot_be_expanded_is_counted_from_its_axes_and_says_so(tmp_path):
    grid = {
        "name": "moved",
        "maps": [{"name": "ring", "log": str(tmp_path / "gone.log"), "scan": 3}],
        "problems": ["local", "global"],
        "kernels": ["squared", {"name": "truncated", "c": 0.3}],
        "algorithms": ["pso", {"name": "bnb", "seeds": [0]}],
        "seeds": [0, 1, 2],
        "generations": 2,
        "population": 4,
    }
    ResultsFolder(tmp_path).write_grid(yaml.safe_dump(grid, sort_keys=False))
    status = folder_status(tmp_path)
    assert status.total == 1 * 2 * 2 * (3 + 1)  # map entries x problems x kernels x each entry's seeds
    assert status.missing == status.total and status.done == 0
    assert status.note.startswith("counts against the grid's axes only") and "gone.log" in status.note
