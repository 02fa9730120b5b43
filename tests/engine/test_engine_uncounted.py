"""A method that never evaluates E (Algorithm.counts_evaluations = False): its rows store evaluations as null."""

from __future__ import annotations

import pytest

from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.one_run import run_one

open3d = pytest.importorskip("open3d", exc_type=ImportError)


def test_evaluations_are_null_for_open3d_and_counted_for_the_others(make_grid):
    specs = expand(load_grid(make_grid(seeds=1, problems=["global"], algorithms=["open3d-ransac", "random"])))
    rows = {spec.algorithm: run_one(spec) for spec in specs}
    uncounted, counted = rows["open3d-ransac"], rows["random"]
    assert uncounted.ok, uncounted.run["message"]
    assert uncounted.run["evaluations"] is None
    assert uncounted.generations.to_pandas()["evaluations"].isna().all()
    assert uncounted.run["best_error"] == pytest.approx(uncounted.run["exact_best_error"])  # E at its final pose
    assert counted.run["evaluations"] == 4 * 6  # generations x population, as before
    assert counted.generations.to_pandas()["evaluations"].tolist() == [6, 12, 18, 24]
