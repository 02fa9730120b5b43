"""A run encoded as Parquet: its row and its generations as one-row and many-row tables of the store's schemas.

The encoding runs in the worker, per run, so it is assembled from buffers (pa.array would import pandas on its
first call, 0.2-0.3 s that `slambench run` never otherwise pays) and written without statistics or dictionaries.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from slambench.store.schema import GENERATION_SCHEMA, RUN_SCHEMA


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


def _table(columns: Mapping[str, Sequence[Any]], schema: pa.Schema) -> pa.Table:
    if columns.keys() != set(schema.names):
        missing, extra = set(schema.names) - set(columns), set(columns) - set(schema.names)
        raise ValueError(f"columns do not match the schema: missing {sorted(missing)}, extra {sorted(extra)}")
    return pa.Table.from_arrays([arrow_array(columns[field.name], field.type) for field in schema], schema=schema)


_NUMPY_TYPES = {pa.int32(): np.int32, pa.int64(): np.int64, pa.float64(): np.float64}
_MICROSECOND = timedelta(microseconds=1)
_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)


def arrow_array(values: Sequence[Any], kind: pa.DataType) -> pa.Array:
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
