"""Rewrite a results folder's run rows with or without the target columns (store.targets), so that the same runs
can be analysed both ways: with the columns the worker stores, and with those the store computes for runs stored
without them (store.legacy); and the check that both give the same report tables."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa

from slambench.engine.one_run import Generation
from slambench.store.folder import ResultsFolder
from slambench.store.hitting import target_columns
from slambench.store.schema import GENERATIONS_DIR, RUNS_DIR, TARGET_COLUMNS
from slambench.store.targets import PoseTarget


def rewritten(folder: Path, out: Path, *, success: PoseTarget | None) -> Path:
    """A copy of `folder` as one segment whose run rows carry the target columns computed by the worker's own
    function from the stored generations (success given), or none of them (success None: an older folder)."""
    shutil.copytree(folder, out)
    folder = ResultsFolder(out)
    runs = folder.read_runs().to_pylist()
    generations = folder.read_generations()
    by_run = generations.to_pandas().sort_values(["run_id", "generation"]).groupby("run_id")
    for row in runs:
        row.update(dict.fromkeys(TARGET_COLUMNS))
        if success is None or row["status"] != "ok":
            continue
        rows = [
            Generation(
                int(g.generation),
                None if np.isnan(g.evaluations) else int(g.evaluations),
                g.best_error,
                g.best_so_far_error,
                g.mean_error,
                g.translation_error_m,
                g.rotation_error_rad,
                g.elapsed_s,
                g.cpu_s,
                g.best_x,
                g.best_y,
                g.best_alpha,
            )  # fmt: skip
            for g in by_run.get_group(row["run_id"]).itertuples()
        ]
        optimum = row.get("optimum_error")
        row.update(target_columns(rows, success, None if optimum is None or np.isnan(optimum) else optimum))
    for table in (RUNS_DIR, GENERATIONS_DIR):
        shutil.rmtree(out / table)
    folder.add_segment(pa.Table.from_pylist(runs), generations)
    return out


def assert_same_tables(from_rows, from_generations) -> None:
    hits = ["run_id", "target"]
    pd.testing.assert_frame_equal(
        from_rows.hits.sort_values(hits).reset_index(drop=True),
        from_generations.hits.sort_values(hits).reset_index(drop=True),
    )
    for name in ("erts", "budgets", "ranking", "pairwise", "summary"):
        pd.testing.assert_frame_equal(
            getattr(from_rows, name).reset_index(drop=True), getattr(from_generations, name).reset_index(drop=True)
        )
