"""The certified optimum in the run rows: E* of each (instance, problem), its pose, and each run's outcome."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.runner import run_grid
from slambench.geometry import pose_errors
from slambench.store.schema import OUTCOMES

OPTIMUM_COLUMNS = ["optimum_error", "optimum_gap", "optimum_x", "optimum_y", "optimum_alpha"]
OPTIMUM_COLUMNS += ["optimum_translation_m", "optimum_rotation_rad", "outcome"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> pd.DataFrame:
    import yaml
    from support.engine import grid_data, write_room

    room = tmp_path_factory.mktemp("optimum-room")
    _, scan_path = write_room(room)
    # A scan with 2 cm of noise: E* > 0, so the certificate's relative gap means something. The room is
    # symmetric under a half turn, so E has a second minimum of about the same value there.
    lines = scan_path.read_text().splitlines()
    noise = np.random.default_rng(5).normal(0.0, 0.02, size=(len(lines) - 2, 2))
    points = [[float(v) for v in line.split(",")] for line in lines[2:]] + noise
    scan_path.write_text("\n".join(lines[:2] + [f"{x!r}, {y!r}" for x, y in points.tolist()]) + "\n")
    grid_file = room / "grid.yaml"
    algorithms = ["pso", "random", {"name": "bnb", "seeds": [0]}]
    grid_file.write_text(yaml.safe_dump(grid_data(algorithms=algorithms, seeds=3, generations=20, population=10)))
    outcome = run_grid(load_grid(grid_file), room / "out", workers=2)
    assert outcome.exit_code == 0
    return pd.read_parquet(room / "out" / "runs")


def test_every_run_of_a_problem_carries_the_same_certified_optimum(runs):
    assert not runs.empty and runs[OPTIMUM_COLUMNS].notna().all().all()
    per_problem = runs.groupby(["instance", "problem"])[OPTIMUM_COLUMNS[:5]].nunique()
    assert (per_problem == 1).all().all()  # computed once per (instance, problem), the same for every run
    assert (runs["optimum_gap"] <= 0.01 + 1e-12).all()


def test_the_optimum_is_no_worse_than_any_run_nor_the_truth(runs):
    assert (runs["optimum_error"] <= runs["exact_best_error"] * (1 + 1e-9)).all()
    assert (runs["optimum_error"] <= runs["truth_error"] * (1 + 1e-9) + 1e-12).all()


def test_the_optimum_pose_columns_are_its_distance_from_the_truth(runs):
    from support.engine import TRUTH

    poses = runs[["optimum_x", "optimum_y", "optimum_alpha"]].to_numpy()
    translation, rotation = pose_errors(poses, TRUTH)
    np.testing.assert_allclose(runs["optimum_translation_m"], translation, atol=1e-12)
    np.testing.assert_allclose(runs["optimum_rotation_rad"], rotation, atol=1e-12)


def test_outcomes_follow_their_definition(runs):
    assert set(runs["outcome"]) <= set(OUTCOMES)
    solved = (runs["translation_error_m"] <= 0.2) & (runs["rotation_error_rad"] <= math.radians(2.0))
    assert (runs.loc[solved, "outcome"] == "solved").all() and solved.any()
    reached = runs["exact_best_error"] <= runs["optimum_error"] * 1.01
    elsewhere = ~solved & reached
    assert (runs.loc[elsewhere, "outcome"] == "optimum-elsewhere").all()
    assert (runs.loc[~solved & ~reached, "outcome"] == "not-converged").all()
    assert (runs.loc[runs["algorithm"] == "bnb", "outcome"] != "not-converged").all()  # bnb finds E*


def test_optimum_false_leaves_the_columns_null_and_changes_the_run_ids(make_grid, doubles, room):
    with_optimum = load_grid(make_grid(seeds=1))
    without = load_grid(make_grid(seeds=1, optimum=False))
    assert {s.run_id for s in expand(with_optimum)}.isdisjoint(s.run_id for s in expand(without))
    assert [s.stream_key for s in expand(with_optimum)] == [s.stream_key for s in expand(without)]
    run_grid(without, room / "plain", workers=1)
    stored = pd.read_parquet(room / "plain" / "runs")
    assert len(stored) and stored[OPTIMUM_COLUMNS].isna().all().all()
