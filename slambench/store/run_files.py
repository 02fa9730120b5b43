"""The results folder's run files: the grid file, encoding a run into Parquet, storing one run, reading back.

The layout and the schemas are in slambench.store.schema; how runs are gathered into segments, and read from
them, in slambench.store.segments (whose functions the readers here wrap).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import yaml

from slambench.errors import ResultsError
from slambench.store import segments
from slambench.store.atomic import write_bytes_atomically
from slambench.store.schema import GENERATION_SCHEMA, GENERATIONS_DIR, GRID_FILE, RUN_SCHEMA, RUNS_DIR

try:
    import fcntl
except ImportError:  # Windows: filelock instead
    fcntl = None


# ------------------------------------------------------------------------------------------------ writing


def write_grid(folder: Path, text: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    write_bytes_atomically(folder / GRID_FILE, text.encode())


def read_grid(folder: Path) -> dict[str, Any] | None:
    """The stored resolved grid, or None when the folder holds none."""
    path = folder / GRID_FILE
    if not path.is_file():
        return None
    try:
        # libyaml's loader where PyYAML has it: the same document, 6 times faster (a million-run grid.yaml lists
        # 100,000 seeds: 4.2 s of `slambench status` with the pure-Python loader, 0.65 s with libyaml's)
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=loader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as error:
        raise ResultsError(f"unreadable grid file ({str(error).splitlines()[0]})", source=path) from None
    if not isinstance(data, dict):
        raise ResultsError("not a slambench grid file", source=path)
    return data


# ------------------------------------------------------------------------------------------------ encoding


@dataclass(frozen=True)
class EncodedRun:
    """One run as the Parquet bytes of its two files (encoded where it was computed, in the worker)."""

    run_id: str
    run: bytes
    generations: bytes | None  # None for a failed run


def run_table(row: Mapping[str, Any]) -> pa.Table:
    """One run row (a value for each column of RUN_SCHEMA) as a one-row table."""
    return _table({name: [value] for name, value in row.items()}, RUN_SCHEMA)


def generations_table(cell: Mapping[str, Any], columns: Mapping[str, Sequence[Any]]) -> pa.Table:
    """The generations of one run: `columns` holds one value per generation, `cell` the columns that are
    the same in every row (run_id, map, problem, algorithm, seed); together, the columns of GENERATION_SCHEMA.
    """
    count = len(next(iter(columns.values()))) if columns else 0
    return _table({**{name: [value] * count for name, value in cell.items()}, **columns}, GENERATION_SCHEMA)


def encode_run(run_row: Mapping[str, Any], generations: pa.Table) -> EncodedRun:
    encoded_generations = _parquet_bytes(generations) if generations.num_rows else None
    return EncodedRun(run_row["run_id"], _parquet_bytes(run_table(run_row)), encoded_generations)


def write_run(folder: Path, encoded: EncodedRun) -> None:
    """Store one finished run in .pending/: its generations first, then its run row (whose presence means done).

    A failed run has no generations; a generations file left by an earlier attempt is removed first.
    The writer's segments.SegmentWriter compacts the pending runs into segments.
    """
    generations_path = segments.pending_folder(folder, GENERATIONS_DIR) / f"{encoded.run_id}.parquet"
    if encoded.generations is not None:
        _write_creating_folder(generations_path, encoded.generations)
    else:
        generations_path.unlink(missing_ok=True)
    _write_creating_folder(segments.pending_folder(folder, RUNS_DIR) / f"{encoded.run_id}.parquet", encoded.run)


def _write_creating_folder(path: Path, data: bytes) -> None:
    try:
        write_bytes_atomically(path, data)
    except FileNotFoundError:  # the folder's first run: no runs/ or generations/ yet
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomically(path, data)


def _table(columns: Mapping[str, Sequence[Any]], schema: pa.Schema) -> pa.Table:
    if columns.keys() != set(schema.names):
        missing, extra = set(schema.names) - set(columns), set(columns) - set(schema.names)
        raise ValueError(f"columns do not match the schema: missing {sorted(missing)}, extra {sorted(extra)}")
    return pa.Table.from_arrays([_array(columns[field.name], field.type) for field in schema], schema=schema)


_NUMPY_TYPES = {pa.int32(): np.int32, pa.int64(): np.int64, pa.float64(): np.float64}
_MICROSECOND = timedelta(microseconds=1)
_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def _array(values: Sequence[Any], kind: pa.DataType) -> pa.Array:
    """An Arrow array of `kind` from a sequence whose missing values are None, assembled from buffers.

    pa.array() would do the same, but the first call in a process imports pandas (to check whether its
    input is a pandas object): 0.2-0.3 s that `slambench run`, which never needs pandas, would pay.
    """
    count = len(values)
    present = np.fromiter((value is not None for value in values), bool, count)
    nulls = count - int(present.sum())
    filled = values if not nulls else [value if value is not None else _FILL[kind.id] for value in values]
    if pa.types.is_string(kind):
        encoded = [str(value).encode() for value in filled]
        offsets = np.zeros(count + 1, np.int32)
        np.cumsum(np.fromiter(map(len, encoded), np.int32, count), out=offsets[1:])
        buffers = [offsets, b"".join(encoded)]
    elif pa.types.is_boolean(kind):
        buffers = [np.packbits(np.asarray(filled, dtype=bool), bitorder="little")]
    elif pa.types.is_timestamp(kind) and kind.unit == "us":
        buffers = [np.fromiter(((value - _EPOCH) // _MICROSECOND for value in filled), np.int64, count)]
    else:
        buffers = [np.ascontiguousarray(filled, dtype=_NUMPY_TYPES[kind])]
    validity = pa.py_buffer(np.packbits(present, bitorder="little")) if nulls else None
    return pa.Array.from_buffers(kind, count, [validity, *map(pa.py_buffer, buffers)], null_count=nulls)


_FILL = {pa.string().id: "", pa.bool_().id: False, pa.timestamp("us").id: _EPOCH}  # under a null: any value
_FILL.update({kind.id: 0 for kind in _NUMPY_TYPES})


def _parquet_bytes(table: pa.Table) -> bytes:
    # A file holds one run: column statistics and dictionaries would not help a reader skip anything, and
    # leaving them out makes the files smaller and the encoding (in the worker, per run) 20% faster.
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, use_dictionary=False, write_statistics=False)
    return sink.getvalue().to_pybytes()


def remove_run(folder: Path, run_id: str) -> None:
    """Forget a run (see segments.remove_runs, which forgets many at the cost of one pass)."""
    segments.remove_runs(folder, {run_id})


# ------------------------------------------------------------------------------------------------ reading


def stored_runs(folder: Path) -> dict[str, str]:
    """run_id -> status ("ok" or "failed") of every readable run row in the folder.

    An unreadable file (zero bytes, not Parquet, not a run row, vanished while read) is skipped here:
    `unreadable_run_files` names them, `tidy` sets them aside.
    """
    table = read_run_columns(folder, ["run_id", "status"])
    return dict(zip(table.column("run_id").to_pylist(), table.column("status").to_pylist(), strict=True))


def read_run_columns(folder: Path, columns: list[str]) -> pa.Table:
    """The `columns` of every readable run row in the folder, once each (null where an older file lacks a column)."""
    return segments.read_runs(folder, columns)


def unreadable_run_files(folder: Path) -> dict[Path, str]:
    """Every run file or runs segment that is not readable run rows, with the reason."""
    return segments.unreadable_files(folder)


CORRUPT_PREFIX = segments.CORRUPT_PREFIX


def tidy(folder: Path) -> list[str]:
    """What a run does first, under the lock: the folder's clean state restored after a kill (segments.tidy)."""
    return segments.tidy(folder)


def version_changes(folder: Path, run_ids: set[str], current: Mapping[str, str]) -> str:
    """How the versions of the stored runs `run_ids` differ from `current` (algorithm name -> version) and from
    this slambench, e.g. "pso version 1, now 2; slambench 0.0.9, now 0.1.0"; "" when they do not."""
    from slambench import __version__

    table = read_run_columns(folder, ["run_id", "algorithm_name", "algorithm_version", "slambench_version"])
    rows = [row for row in table.to_pylist() if row["run_id"] in run_ids]
    changes = {}
    for row in rows:
        name, version = row["algorithm_name"], row["algorithm_version"] or "unversioned"
        if name in current and version != current[name]:
            changes[f"{name} version {version}, now {current[name]}"] = None
    slambench_versions = sorted({row["slambench_version"] for row in rows} - {__version__, None})
    if slambench_versions:
        changes[f"slambench {', '.join(slambench_versions)}, now {__version__}"] = None
    return "; ".join(changes)


def stored_generation_ids(folder: Path) -> set[str]:
    """The runs with per-run generation files (the segments hold only generations of their runs)."""
    return set(segments.loose_paths(folder, GENERATIONS_DIR))
