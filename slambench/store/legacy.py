"""The folders of earlier slambench versions, read here and nowhere else.

Earlier versions wrote, and this version reads:
- one Parquet file per run directly in runs/ and generations/ ("loose" files, before segments): listed with the
  pending files, and moved into .pending/ by the next `slambench run`, which compacts them into segments;
- files without the columns added to the schema since: read as nulls of the current schema (columns are only
  ever added), so every reader sees the current schema;
- rows without the values of later columns whose null has a meaning: a null `instance` is the map entry itself
  (one instance per map, before suites), a null `kernel` is the squared E (before kernels);
- ok runs without the target columns (store.targets), or judged by other success thresholds than the grid's:
  their columns computed from their generation rows by store.hitting, the worker's own computation, and a null
  `cpu_s` read as their last generation's; runs without any CPU time cannot be timed in seconds.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from slambench.errors import ResultsError
from slambench.store.atomic import fsync_folder
from slambench.store.hitting import run_starts, runs_target_columns
from slambench.store.schema import DEFAULT_KERNEL, GENERATIONS_DIR, PENDING_DIR, RUN_SCHEMA, RUNS_DIR
from slambench.store.targets import FIXED_BUDGETS, SUCCESS_THRESHOLD_COLUMNS, PoseTarget

SEGMENT_PREFIX = "segment-"


def is_run_file_name(name: str) -> bool:
    """Whether `name` is a per-run file (pending, or of the loose layout): visible Parquet, not a segment."""
    return name.endswith(".parquet") and not name.startswith((".", "_", SEGMENT_PREFIX))


def loose_paths(folder: Path, table: str) -> dict[str, Path]:
    """run_id -> the per-run file of `table` in the loose layout (runs/<run_id>.parquet)."""
    where = folder / table
    if not where.is_dir():
        return {}
    return {name[: -len(".parquet")]: where / name for name in os.listdir(where) if is_run_file_name(name)}


def migrate_loose_files(folder: Path) -> int:
    """Move the loose per-run files into .pending/ (generations first), to be compacted; how many were moved.

    Under the lock only. A kill between two moves leaves each run's file in one place or the other, both read.
    """
    moved = 0
    for table in (GENERATIONS_DIR, RUNS_DIR):
        target = folder / PENDING_DIR / table
        for path in loose_paths(folder, table).values():
            target.mkdir(parents=True, exist_ok=True)
            os.replace(path, target / path.name)
            moved += 1
        if moved:
            fsync_folder(target)
    return moved


def read_file(path: Path, columns: list[str], schema: pa.Schema) -> pa.Table:
    """The `columns` of one Parquet file, cast to `schema`'s types, null where the file lacks a column (a file of
    an earlier version). pyarrow.dataset does the same, but imports pandas (0.3 s of every `slambench status`)."""
    with pq.ParquetFile(path) as parquet:
        present = set(parquet.schema_arrow.names)
        table = parquet.read(columns=[column for column in columns if column in present])
        rows = parquet.metadata.num_rows
    fields = [schema.field(column) for column in columns]
    arrays = [
        table.column(field.name).cast(field.type) if field.name in present else pa.nulls(rows, field.type)
        for field in fields
    ]
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """`table` with the columns of `schema`, in its order and types (null columns where `table` lacks one)."""
    columns = [
        table.column(field.name).cast(field.type) if field.name in table.column_names
        else pa.nulls(table.num_rows, field.type)
        for field in schema
    ]  # fmt: skip
    return pa.Table.from_arrays(columns, schema=schema)


def with_current_meaning(runs: pa.Table) -> pa.Table:
    """Run rows with the nulls of earlier versions read as they meant: `instance` its map, `kernel` squared."""
    for name, fill in (("instance", runs.column("map") if "map" in runs.column_names else None),
                       ("kernel", pa.scalar(DEFAULT_KERNEL))):  # fmt: skip
        if name in runs.column_names and fill is not None:
            index = runs.column_names.index(name)
            runs = runs.set_column(index, name, pc.coalesce(runs.column(name), fill))
    return runs


# The generation columns the target columns are computed from (store.hitting.runs_target_columns' measures).
HITTING_COLUMNS = (
    "run_id", "generation", "evaluations", "cpu_s", "translation_error_m", "rotation_error_rad", "best_so_far_error",
)  # fmt: skip


def lacking_target_columns(runs: pa.Table, success: PoseTarget) -> np.ndarray:
    """Which run rows are ok runs without target columns judged by `success`: stored before the columns (null
    thresholds), or judged by other thresholds than the grid's."""
    ok = _values(runs, "status") == "ok"
    if not set(SUCCESS_THRESHOLD_COLUMNS) <= set(runs.column_names):
        return ok
    translation, rotation = (_floats(runs, name) for name in SUCCESS_THRESHOLD_COLUMNS)
    return ok & ~((translation == success.translation_m) & (rotation == success.rotation_deg))


def with_target_columns(
    runs: pa.Table,
    generations: pa.Table,
    success: PoseTarget,
    *,
    source: Path | None = None,
    budgets: Sequence[int] = FIXED_BUDGETS,
) -> pa.Table:
    """`runs` with the target columns judged by `success` on every ok run: those lacking them
    (lacking_target_columns) computed from their rows in `generations` (HITTING_COLUMNS at least), and a null
    `cpu_s` of theirs read as their last generation's (which is what the worker stores).

    Unchanged where no ok run has generation rows (nothing to compute from: the report then has no hitting
    times); a ResultsError (one line naming `source`) where some have and others have none: a finished ok run
    always has one, so the store is damaged. `budgets`: the fixed budgets to compute the pose at."""
    lacking = lacking_target_columns(runs, success)
    if not lacking.any():
        return runs
    run_ids, ok = _values(runs, "run_id"), _values(runs, "status") == "ok"
    stored = np.isin(run_ids, pc.unique(generations.column("run_id")).to_numpy(zero_copy_only=False))
    if not stored[ok].any():
        return runs
    missing = run_ids[ok & ~stored]
    if len(missing):
        raise ResultsError(
            f"damaged store: {len(missing)} ok run(s) have no generation rows in {GENERATIONS_DIR}/ "
            f"(e.g. {missing[0]}); remove their files in {RUNS_DIR}/ and run the grid again to redo them",
            source=source,
        )
    rows = generations.filter(pc.is_in(generations.column("run_id"), pa.array(run_ids[lacking].tolist())))
    rows = rows.sort_by([("run_id", "ascending"), ("generation", "ascending")])
    ids = _values(rows, "run_id")
    starts = run_starts(ids)
    measures = {name: _floats(rows, name) for name in HITTING_COLUMNS if name != "run_id"}
    optimum = dict(zip(run_ids.tolist(), _floats(runs, "optimum_error").tolist(), strict=True))
    measures["optimum_error"] = np.array([optimum[run_id] for run_id in ids.tolist()], dtype=float)
    position = {run_id: index for index, run_id in enumerate(run_ids.tolist())}
    where = [position[run_id] for run_id in ids[starts].tolist()]
    for name, values in runs_target_columns(starts, measures, success, budgets).items():
        runs = _with_values(runs, name, where, values)
    cpu_s = _floats(runs, "cpu_s")
    last_cpu_s = np.fmax.reduceat(measures["cpu_s"], starts)  # cumulative: the last generation's, NaN skipped
    unknown = [(index, float(seconds)) for index, seconds in zip(where, last_cpu_s, strict=True)
               if np.isnan(cpu_s[index]) and not np.isnan(seconds)]  # fmt: skip
    return _with_values(runs, "cpu_s", [index for index, _ in unknown], [seconds for _, seconds in unknown])


def require_cpu_s(seconds: Iterable[float] | None) -> None:
    """ResultsError unless every one of these CPU seconds of the search is known (None: none are): runs stored
    before CPU time was recorded, with no generation rows that have it, cannot be timed in seconds."""
    if seconds is None or np.isnan(np.asarray(list(seconds), dtype=float)).any():
        raise ResultsError("runs without cpu_s (stored before CPU time was recorded): no seconds axis; use evaluations")


def _values(table: pa.Table, name: str) -> np.ndarray:
    return table.column(name).to_numpy(zero_copy_only=False)


def _floats(table: pa.Table, name: str) -> np.ndarray:
    """A column as floats, NaN where null (all NaN where the table lacks it)."""
    if name not in table.column_names:
        return np.full(table.num_rows, np.nan)
    return pc.cast(table.column(name), pa.float64()).to_numpy(zero_copy_only=False)


def _with_values(table: pa.Table, name: str, where: list[int], values: list) -> pa.Table:
    """`table` whose column `name` (added as nulls where it lacks it, of the run schema's type) holds `values` at
    the rows `where`."""
    present = name in table.column_names
    if present and not where:
        return table
    kind = (
        table.schema.field(name).type if present else RUN_SCHEMA.field(name).type if name in RUN_SCHEMA.names else None
    )
    column = table.column(name).to_pylist() if present else [None] * table.num_rows
    for index, value in zip(where, values, strict=True):
        column[index] = value
    array = pa.array(column, type=kind)
    return (
        table.set_column(table.column_names.index(name), name, array) if present else table.append_column(name, array)
    )
