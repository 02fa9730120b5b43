"""The folders of earlier slambench versions, read here and nowhere else.

Earlier versions wrote, and this version reads:
- one Parquet file per run directly in runs/ and generations/ ("loose" files, before segments): listed with the
  pending files, and moved into .pending/ by the next `slambench run`, which compacts them into segments;
- files without the columns added to the schema since: read as nulls of the current schema (columns are only
  ever added), so every reader sees the current schema;
- rows without the values of later columns whose null has a meaning: a null `instance` is the map entry itself
  (one instance per map, before suites), a null `kernel` is the squared E (before kernels).
"""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from slambench.store.atomic import fsync_folder
from slambench.store.schema import DEFAULT_KERNEL, GENERATIONS_DIR, PENDING_DIR, RUNS_DIR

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
