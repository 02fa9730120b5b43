"""A small synthetic results folder with the exact stored schema (slambench.store), for the analysis and report
tests, and its fixtures: the folder written once a session, and a private copy per test.

Two (map, problem) cells, four algorithm labels (ICP stops early and spends one evaluation per generation; the
others spend a population per generation; "pso-fast" is a label of pso, to exercise the fallback colour), a few
seeds, one failed run (status failed, NaN numbers, no generation rows) as the engine stores it, and one diverging
seed so that ranking by median and by mean disagree.
"""

from __future__ import annotations

import json
import shutil
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from slambench.store.schema import GENERATION_SCHEMA, GENERATIONS_DIR, GRID_FILE, RUN_SCHEMA, RUNS_DIR

CELLS = (("artificial", "global"), ("real", "local"))
# label -> (registry name, final error level, evaluations per generation, stops early)
ALGORITHMS = {
    "icp": ("icp", 40.0, 1, True),
    "pso": ("pso", 2.6, 30, False),  # overlaps qiga: A12 below 1, p-values that differ
    "qiga": ("qiga", 2.0, 30, False),
    "pso-fast": ("pso", 8.0, 30, False),
}
FAILED_RUN = ("artificial", "global", "qiga", 1)  # (map, problem, algorithm, seed) of the one failed run
# A seed that stalls 20 times higher: its algorithm is 2nd by median but 3rd by mean in its cell.
DIVERGING_RUN = ("real", "local", "pso", 0)
TRUTH_ERROR = {"artificial": 1.5, "real": 3.25}
POPULATION = 30


def write_fixture_results(
    folder: Path, *, seeds: int = 5, generations: int = 20, cells=CELLS, suite: bool = False, grid_extra: str = ""
) -> Path:
    """Write the folder (grid.yaml, runs/, generations/: one Parquet file per run in each) and return it.

    suite=True: the second wave's columns too (see with_suite_columns), as a suite of SUITE_INSTANCES per map.
    """
    folder = Path(folder)
    (folder / RUNS_DIR).mkdir(parents=True, exist_ok=True)
    (folder / GENERATIONS_DIR).mkdir(parents=True, exist_ok=True)
    (folder / GRID_FILE).write_text(f"name: fixture\nseeds: {seeds}\ngenerations: {generations}\n{grid_extra}")
    stored = []
    for cell_index, (map_name, problem) in enumerate(cells):
        for algo_index, (label, spec) in enumerate(ALGORITHMS.items()):
            for seed in range(seeds):
                rng = np.random.default_rng([cell_index, algo_index, seed])
                run_id = f"{map_name}-{problem}-{label}-{seed}"
                failed = (map_name, problem, label, seed) == FAILED_RUN
                generation_rows = (
                    [] if failed else _generations(run_id, map_name, problem, label, seed, spec, generations, rng)
                )
                run = _run_row(run_id, map_name, problem, label, seed, spec, generations, generation_rows, failed)
                stored.append((run, generation_rows))
    if suite:
        stored = with_suite_columns(stored)
    for run, generation_rows in stored:
        pq.write_table(pa.Table.from_pylist([run], schema=RUN_SCHEMA), folder / RUNS_DIR / f"{run['run_id']}.parquet")
        if generation_rows:
            table = pa.Table.from_pylist(generation_rows, schema=GENERATION_SCHEMA)
            pq.write_table(table, folder / GENERATIONS_DIR / f"{run['run_id']}.parquet")
    return folder


SUITE_INSTANCES = ("q0", "q1", "q2")  # seed s runs on instance s % 3
KNOWN_OPTIMUM = ("q0", "q1")  # E* is certified for these instances only
DEGENERACY = {"q0": 0.8, "q1": 0.3, "q2": 0.05}


def with_suite_columns(stored: list[tuple[dict, list[dict]]]) -> list[tuple[dict, list[dict]]]:
    """Instances, degeneracy, budget, and for KNOWN_OPTIMUM instances E* with its pose and each run's outcome.

    E* of an (instance, problem) is 0.995 times the lowest final E of its unsuccessful ok runs, so that run
    reached E* within 1% away from the truth (optimum-elsewhere); E*'s pose is then put 3 m off the truth.
    Successful runs are solved, the others not-converged.
    """
    for run, generation_rows in stored:
        run["instance"] = SUITE_INSTANCES[run["seed"] % len(SUITE_INSTANCES)]
        run["degeneracy"] = DEGENERACY[run["instance"]]
        run["budget"] = run["generations"] * POPULATION
        for row in generation_rows:
            row["instance"] = run["instance"]
    optimum = {}
    for run, _ in stored:
        if run["status"] == "ok" and not run["success"] and run["instance"] in KNOWN_OPTIMUM:
            key = (run["map"], run["problem"], run["instance"])
            optimum[key] = min(optimum.get(key, np.inf), 0.995 * run["best_error"])
    for run, _ in stored:
        key = (run["map"], run["problem"], run["instance"])
        if key not in optimum:
            continue
        run |= {
            "optimum_error": optimum[key], "optimum_gap": 0.01, "optimum_x": 4.0, "optimum_y": 2.0,
            "optimum_alpha": 0.5, "optimum_translation_m": 3.0, "optimum_rotation_rad": 0.0,
        }  # fmt: skip
        if run["status"] == "ok":
            elsewhere = run["best_error"] <= 1.01 * optimum[key]
            run["outcome"] = "solved" if run["success"] else "optimum-elsewhere" if elsewhere else "not-converged"
    return stored


def _generations(run_id, map_name, problem, label, seed, spec, generations, rng) -> list[dict]:
    _, final_level, evaluations_per_generation, stops_early = spec
    count = int(rng.integers(generations // 3, generations // 2 + 1)) if stops_early else generations
    generation = np.arange(1, count + 1)
    best = final_level * (1.0 + rng.uniform(0.0, 0.6)) + 500.0 * np.exp(-generation / 3.0) * rng.uniform(
        0.5, 1.5, count
    )
    if (map_name, problem, label, seed) == DIVERGING_RUN:
        best *= 20.0
    best_so_far = np.minimum.accumulate(best)
    translation = rng.uniform(0.02, 0.4) + 5.0 * np.exp(-generation / 4.0) * rng.uniform(0.8, 1.2)
    elapsed = np.cumsum(rng.uniform(0.002, 0.004, count) * evaluations_per_generation)
    return [
        {
            "run_id": run_id,
            "map": map_name,
            "problem": problem,
            "algorithm": label,
            "seed": seed,
            "generation": int(g),
            "evaluations": int(g * evaluations_per_generation),
            "best_error": float(best[i]),
            "best_so_far_error": float(best_so_far[i]),
            "mean_error": float(best[i] * 3.0),
            "translation_error_m": float(translation[i]),
            "rotation_error_rad": float(translation[i] / 20.0),
            "elapsed_s": float(elapsed[i]),
            "best_x": 1.0,
            "best_y": 2.0,
            "best_alpha": 0.5,
        }
        for i, g in enumerate(generation)
    ]


def _run_row(run_id, map_name, problem, label, seed, spec, generations, generation_rows, failed) -> dict:
    name, _, _, _ = spec
    row = {
        "run_id": run_id,
        "name": "fixture",
        "map": map_name,
        "problem": problem,
        "algorithm": label,
        "algorithm_name": name,
        "seed": seed,
        "params": json.dumps({}),
        "objective": "field",
        "population": 1 if name == "icp" else POPULATION,
        "generations": generations,
        "slambench_version": "0.1.0",
        "python_version": "3.12",
        "numpy_version": np.__version__,
        "created_at": datetime(2025, 1, 1, tzinfo=UTC),
    }
    if failed:
        nan = float("nan")
        return row | {
            "generations_run": 0,
            "status": "failed",
            "message": "ValueError: synthetic failure",
            **dict.fromkeys(("best_error", "exact_best_error", "x", "y", "alpha"), nan),
            **dict.fromkeys(("translation_error_m", "rotation_error_rad", "elapsed_s"), nan),
            "truth_error": TRUTH_ERROR[map_name],
            "success": None,
            "evaluations": None,
        }
    last = generation_rows[-1]
    translation = last["translation_error_m"]
    return row | {
        "generations_run": len(generation_rows),
        "status": "ok",
        "message": "",
        "best_error": last["best_so_far_error"],
        "exact_best_error": last["best_so_far_error"] * 1.01,
        "truth_error": TRUTH_ERROR[map_name],
        "x": 1.0,
        "y": 2.0,
        "alpha": 0.5,
        "translation_error_m": translation,
        "rotation_error_rad": last["rotation_error_rad"],
        "success": bool(translation < 0.2 and last["rotation_error_rad"] < np.radians(2.0)),
        "evaluations": last["evaluations"],
        "elapsed_s": last["elapsed_s"],
    }


@pytest.fixture(scope="session")
def pristine_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_fixture_results(tmp_path_factory.mktemp("analysis") / "fixture")


@pytest.fixture
def results_folder(pristine_results: Path, tmp_path: Path) -> Path:
    # Report and plot write into the folder; each test gets its own copy so tests stay independent.
    return Path(shutil.copytree(pristine_results, tmp_path / "fixture"))


@pytest.fixture(scope="session")
def pristine_suite(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The fixture as a suite (instance, E*, outcome columns): three instances per map, E* known for two."""
    return write_fixture_results(tmp_path_factory.mktemp("analysis") / "suite", seeds=6, suite=True)


@pytest.fixture
def suite_folder(pristine_suite: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(pristine_suite, tmp_path / "suite"))


def set_run_columns(folder: Path, values) -> Path:
    """Rewrite each run file of a fixture folder with the columns `values(run_id)` gives ({column: value})."""
    for path in (folder / RUNS_DIR).glob("*.parquet"):
        table = pq.read_table(path)
        for column, value in values(path.stem).items():
            index = table.schema.get_field_index(column)
            field = table.schema.field(index)
            table = table.set_column(index, field, pa.array([value], field.type))
        pq.write_table(table, path)
    return folder
