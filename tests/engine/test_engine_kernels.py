"""`kernels:` in the grid: an axis like `problems:`, in the run id unless squared, out of the random
streams, in the run and generation rows; every E column under the run's kernel; E* per (instance, problem,
kernel)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import yaml
from support.engine import grid_data, write_room

from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.engine.runner import run_grid
from slambench.errors import InputError
from slambench.search.kernels import Kernel, parse_kernel
from slambench.search.problem import load_problem

TRUNCATED = {"name": "truncated", "c": 0.3}


def ids(specs) -> list[str]:
    return [spec.run_id for spec in specs]


def test_the_grid_parses_each_kernel_once_and_its_runs_carry_that_value(make_grid, doubles):
    grid = load_grid(make_grid(kernels=["squared", TRUNCATED]))
    assert all(isinstance(kernel, Kernel) for kernel in grid.kernels)
    assert {id(spec.kernel) for spec in expand(grid)} == {id(kernel) for kernel in grid.kernels}


def test_a_grid_without_kernels_and_one_with_squared_are_the_same_runs(make_grid, doubles):
    today = expand(load_grid(make_grid()))
    squared = expand(load_grid(make_grid(kernels=["squared"])))
    spelled_out = expand(load_grid(make_grid(kernels=[{"name": "squared"}])))
    assert ids(today) == ids(squared) == ids(spelled_out)
    assert [s.stream_key for s in today] == [s.stream_key for s in squared]
    assert {spec.kernel_label for spec in today} == {"squared"}
    assert "kernels" not in load_grid(make_grid(kernels=["squared"])).resolved()  # grid.yaml as without kernels


def test_kernels_are_an_axis_between_problems_and_algorithms(make_grid, doubles):
    grid = load_grid(make_grid(kernels=["squared", TRUNCATED, "likelihood"]))
    specs = expand(grid)
    today = expand(load_grid(make_grid()))
    assert len(specs) == 3 * len(today)
    squared = [s for s in specs if s.kernel_label == "squared"]
    assert ids(squared) == ids(today)  # the squared runs of a grid with kernels are the runs without
    labels = [s.kernel_label for s in specs if s.problem == "local" and s.seed == 0 and s.label == "engine-walk"]
    assert labels == ["squared", "truncated-0.3", "likelihood"]
    assert len(set(ids(specs))) == len(specs)  # the id covers the kernel
    # the streams leave it out: the runs of one seed draw the same numbers under every kernel (paired)
    by_cell = {}
    for spec in specs:
        by_cell.setdefault((spec.instance, spec.problem, spec.label, spec.seed), set()).add(spec.stream_key)
    assert all(len(keys) == 1 for keys in by_cell.values())
    assert any("/truncated-0.3/" in s.cell for s in specs) and not any("/squared/" in s.cell for s in specs)


def test_a_sweep_over_a_kernels_parameter_is_one_kernel_per_value(make_grid, doubles):
    grid = load_grid(make_grid(kernels=[{"name": "truncated", "sweep": {"c": [0.1, 0.2, 0.3]}}, "cauchy"]))
    assert [kernel.spec() for kernel in grid.kernels] == [{"name": "truncated", "c": c} for c in (0.1, 0.2, 0.3)] + [
        {"name": "cauchy", "c": 0.3}
    ]
    assert grid.resolved()["kernels"][0] == {"name": "truncated", "c": 0.1}  # grid.yaml holds the canonical dicts
    labels = sorted({spec.kernel_label for spec in expand(grid)})
    assert labels == ["cauchy-0.3", "truncated-0.1", "truncated-0.2", "truncated-0.3"]


@pytest.mark.parametrize(
    ("kernels", "key", "message"),
    [
        ([{"name": "truncated", "c": 0}], "kernels.0.c", "c must be greater than 0 (found 0)"),
        (["squared", {"name": "huber", "delta": -1}], "kernels.1.delta", "delta must be greater than 0"),
        (["gaussian"], "kernels.0", "unknown kernel 'gaussian'; known: squared, truncated"),
        ([{"name": "likelihood", "sigma_hit": 0}], "kernels.0.sigma_hit", "sigma_hit must be greater than 0"),
        (["truncated", {"name": "truncated", "c": 0.3}], "kernels.1", "kernel 'truncated-0.3' is already given"),
        ([{"name": "truncated", "sweep": {"c": []}}], "kernels.0.sweep", "a kernel's sweep is a mapping"),
        ([{"name": "truncated", "sweep": {"c": [0.1, -0.1]}}], "kernels.0.c", "c must be greater than 0"),
    ],
)
def test_bad_kernels_name_the_file_and_the_key(make_grid, doubles, kernels, key, message):
    path = make_grid(kernels=kernels)
    with pytest.raises(InputError) as caught:
        load_grid(path)
    error = caught.value
    assert error.key == key and message in error.message and str(error.source) == str(path)
    assert error.line is not None


@pytest.fixture(scope="module")
def kernel_runs(tmp_path_factory) -> tuple[pd.DataFrame, pd.DataFrame, object]:
    room = tmp_path_factory.mktemp("kernel-room")
    _, scan_path = write_room(room)
    # 2 cm of noise and a few outliers (things the map lacks): the kernels' optima differ
    lines = scan_path.read_text().splitlines()
    rng = np.random.default_rng(7)
    points = np.array([[float(v) for v in line.split(",")] for line in lines[2:]])
    points = points + rng.normal(0.0, 0.02, size=points.shape)
    points[::9] += rng.uniform(0.3, 0.8, size=points[::9].shape)
    scan_path.write_text("\n".join(lines[:2] + [f"{x!r}, {y!r}" for x, y in points.tolist()]) + "\n")
    data = grid_data(
        algorithms=["icp", "pso", {"name": "bnb", "seeds": [0]}],
        seeds=2,
        generations=15,
        population=10,
        problems=["local"],
        kernels=["squared", TRUNCATED],
    )
    (room / "grid.yaml").write_text(yaml.safe_dump(data))
    outcome = run_grid(load_grid(room / "grid.yaml"), room / "out", workers=1)
    assert outcome.exit_code == 0
    return pd.read_parquet(room / "out" / "runs"), pd.read_parquet(room / "out" / "generations"), room


def test_rows_carry_the_kernel_and_every_e_column_is_under_it(kernel_runs):
    runs, generations, room = kernel_runs
    assert set(runs["kernel"]) == {"squared", "truncated-0.3"}
    assert set(generations["kernel"]) == {"squared", "truncated-0.3"}
    assert (generations.groupby("run_id")["kernel"].first() == runs.set_index("run_id")["kernel"]).all()
    entry = {"name": "room", "map": str(room / "room.txt"), "scan": str(room / "room-scan.txt")}
    for kernel, rows in runs.groupby("kernel"):
        spec = TRUNCATED if kernel != "squared" else "squared"
        problem = load_problem(entry, "local", objective="exact", base_dir=room, kernel=parse_kernel(spec))
        assert problem.kernel.label == parse_kernel(spec).label
        for row in rows.itertuples():
            pose = np.array([row.x, row.y, row.alpha])
            assert row.exact_best_error == pytest.approx(problem.exact_error(pose)[0], rel=1e-12)
            assert row.truth_error == pytest.approx(problem.truth_error, rel=1e-12)
            assert row.optimum_error <= row.exact_best_error * (1 + 1e-9)
            assert row.optimum_error <= row.truth_error * (1 + 1e-9)


def test_the_certified_optimum_is_per_kernel(kernel_runs):
    runs, _, _ = kernel_runs
    optima = runs.groupby("kernel")["optimum_error"].agg(["min", "max"])
    assert (optima["min"] == optima["max"]).all()  # one E* per (instance, problem, kernel)
    assert optima.loc["truncated-0.3", "min"] < optima.loc["squared", "min"]  # min(d, c)^2 <= d^2, outliers capped
    assert math.isfinite(optima.loc["truncated-0.3", "min"])


def test_the_squared_runs_are_those_of_the_grid_without_kernels(kernel_runs, tmp_path):
    runs, _, room = kernel_runs
    data = yaml.safe_load((room / "grid.yaml").read_text())
    del data["kernels"]
    (room / "plain.yaml").write_text(yaml.safe_dump(data))
    plain = run_grid(load_grid(room / "plain.yaml"), tmp_path / "plain", workers=1)
    assert plain.exit_code == 0
    today = pd.read_parquet(tmp_path / "plain" / "runs").set_index("run_id").sort_index()
    squared = runs[runs["kernel"] == "squared"].set_index("run_id").sort_index()
    assert list(today.index) == list(squared.index)
    for column in ("best_error", "exact_best_error", "x", "y", "alpha", "evaluations", "optimum_error"):
        assert today[column].equals(squared[column]), column
