"""The results folder's two tables as segment files: many runs per file, so that reading costs per table, not per run.

Layout (names in slambench.store.schema):

    runs/segment-<n>.parquet            the rows of many finished runs
    generations/segment-<n>.parquet     the generation rows of the same runs (same name: a pair)
    .pending/runs/<run_id>.parquet      one finished run, the crash-safe first step (hidden)
    .pending/generations/<run_id>.parquet

The single writer (the lock's holder) stores each finished run as its two files in .pending/ (generations first,
then the row; each atomically), and every `every_runs` runs or `every_s` seconds, and at the end of the grid,
compacts the pending runs into a new pair: the generations segment is published first (written under a hidden
temporary name, fsynced, renamed: store.atomic), then the runs segment, then the pending files are removed.
Removing runs rewrites each segment holding them under its own name (os.replace: the new content or the old,
whole), the runs segment before its generations. Why that makes a kill at any moment safe: store.folder.

Segments are numbered downwards (the newest has the smallest number, so sorts first): pyarrow takes a dataset's
schema from its first file, and the newest segment's columns are a superset of the older ones' (columns are only
ever added to the schema), so `pd.read_parquet` shows the new columns, null in older segments.

Readers cost per segment, not per run: the row counts come from the segments' footers; the runs' columns are
read from at most (runs / every_runs + hours of writing x 60 / every_s x 60) segments.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from slambench.store import legacy
from slambench.store.atomic import atomic_path, fsync_folder, write_bytes_atomically
from slambench.store.encoding import EncodedRun
from slambench.store.legacy import SEGMENT_PREFIX, conform, read_file
from slambench.store.schema import GENERATION_SCHEMA, GENERATIONS_DIR, PENDING_DIR, RUN_SCHEMA, RUNS_DIR

GENERATION_ROWS_KEY = b"slambench.generation_rows"  # in a runs segment's footer: its pair's number of rows
_FIRST_NUMBER = 10**12 - 1
READ_ERRORS = (pa.ArrowException, OSError)


# ------------------------------------------------------------------------------------------------ where things are


def pending_folder(folder: Path, table: str) -> Path:
    return folder / PENDING_DIR / table


def segment_paths(folder: Path, table: str = RUNS_DIR) -> list[Path]:
    """The published segments of `table` (runs or generations), newest first."""
    where = folder / table
    if not where.is_dir():
        return []
    return sorted(where / name for name in os.listdir(where) if is_segment_name(name))


def is_segment_name(name: str) -> bool:
    return name.startswith(SEGMENT_PREFIX) and name.endswith(".parquet")


def loose_paths(folder: Path, table: str) -> dict[str, Path]:
    """run_id -> the per-run file of `table`: pending ones, and those of the loose layout (which win: they are
    moved onto the pending name by tidy, so both cannot be live at once)."""
    found = {}
    where = pending_folder(folder, table)
    if where.is_dir():
        found = {name[: -len(".parquet")]: where / name for name in os.listdir(where) if legacy.is_run_file_name(name)}
    return {**found, **legacy.loose_paths(folder, table)}


# ------------------------------------------------------------------------------------------------ reading


def empty_table(schema: pa.Schema, columns: list[str] | None = None) -> pa.Table:
    """No rows, the `columns` of `schema` (all by default). Schema.empty_table and pa.array import pandas (0.3 s)."""
    fields = [schema.field(column) for column in (schema.names if columns is None else columns)]
    return pa.Table.from_arrays([pa.nulls(0, field.type) for field in fields], schema=pa.schema(fields))


def _read_all(paths: list[Path], columns: list[str], schema: pa.Schema) -> pa.Table:
    return pa.concat_tables([read_file(path, columns, schema) for path in paths])


def read_runs(folder: Path, columns: list[str] | None = None) -> pa.Table:
    """The `columns` (default: all of RUN_SCHEMA) of every stored run, once each; null where a file lacks a column.

    Unreadable files are skipped here (`unreadable_files` names them). Pending files are read before the
    segments are listed, so that a run compacted by a writer meanwhile is found in its new segment.
    """
    columns = list(columns or RUN_SCHEMA.names)
    wanted = columns if "run_id" in columns else ["run_id", *columns]
    loose = _read_files(sorted(loose_paths(folder, RUNS_DIR).values()), wanted, RUN_SCHEMA, row_check=True)
    segments = _read_files(segment_paths(folder, RUNS_DIR), wanted, RUN_SCHEMA)
    if loose.num_rows and segments.num_rows:
        loose = loose.filter(pc.invert(pc.is_in(loose.column("run_id"), value_set=segments.column("run_id"))))
    table = pa.concat_tables([segments, loose]) if loose.num_rows else segments
    return table.select(columns)


def read_generations(folder: Path, columns: list[str] | None = None) -> pa.Table:
    """The `columns` of the generation rows of every stored run that has a row (each run's rows once)."""
    columns = list(columns or GENERATION_SCHEMA.names)
    wanted = columns if "run_id" in columns else ["run_id", *columns]
    loose_rows = loose_paths(folder, RUNS_DIR)
    loose_generations = loose_paths(folder, GENERATIONS_DIR)
    loose = _read_files([loose_generations[run] for run in sorted(loose_rows.keys() & loose_generations.keys())],
                        wanted, GENERATION_SCHEMA)  # fmt: skip
    parts, segment_ids = [], []
    for runs_path in segment_paths(folder, RUNS_DIR):
        generations_path = folder / GENERATIONS_DIR / runs_path.name
        with contextlib.suppress(*READ_ERRORS):
            ids, expected = segment_ids_of(runs_path), generation_rows(runs_path)
            segment_ids.append(ids)
            if expected == 0:
                continue
            part = _read_files([generations_path], wanted, GENERATION_SCHEMA)
            if part.num_rows != expected:  # rows left by an interrupted rewrite: only this pair's runs count
                part = part.filter(pc.is_in(part.column("run_id"), value_set=ids))
            parts.append(part)
    if loose.num_rows and segment_ids:
        in_segments = pa.concat_arrays(segment_ids)
        loose = loose.filter(pc.invert(pc.is_in(loose.column("run_id"), value_set=in_segments)))
    parts.append(loose)
    return pa.concat_tables(parts).select(columns)


def _read_files(paths: list[Path], columns: list[str], schema: pa.Schema, *, row_check: bool = False) -> pa.Table:
    """The `columns` of `paths` as one table (in one read when all are readable, else one by one, skipping)."""
    empty = empty_table(schema, columns)
    if not paths:
        return empty
    with contextlib.suppress(*READ_ERRORS):
        table = _read_all(paths, columns, schema)
        if not row_check or table.column("run_id").null_count == 0:  # else: some file is no run row
            return table
    tables = []
    for path in paths:
        if row_check and file_problem(path) is not None:
            continue
        with contextlib.suppress(*READ_ERRORS):
            tables.append(read_file(path, columns, schema))
    return pa.concat_tables(tables) if tables else empty


def segment_ids_of(runs_path: Path) -> pa.Array:
    return pq.read_table(runs_path, columns=["run_id"]).column("run_id").combine_chunks()


def generation_rows(runs_path: Path) -> int:
    metadata = pq.read_metadata(runs_path).metadata or {}
    return int(metadata.get(GENERATION_ROWS_KEY, b"0"))


def segment_run_ids(folder: Path) -> set[str]:
    ids = set()
    for path in segment_paths(folder, RUNS_DIR):
        with contextlib.suppress(*READ_ERRORS):
            ids.update(segment_ids_of(path).to_pylist())
    return ids


def stored_run_count(folder: Path) -> int:
    """How many runs are stored, from the segments' footers (and the names of the pending files)."""
    count = 0
    for path in segment_paths(folder, RUNS_DIR):
        with contextlib.suppress(*READ_ERRORS):
            count += pq.read_metadata(path).num_rows
    return count + len(loose_paths(folder, RUNS_DIR))


def file_problem(path: Path) -> str | None:
    """Why `path` (a segment or a per-run file of runs/) is not readable run rows (None when it is, or is gone)."""
    try:
        if path.stat().st_size == 0:
            return "empty file (zero bytes)"
        names = pq.read_schema(path).names
    except FileNotFoundError:
        return None  # gone: nothing to read, nothing to set aside
    except READ_ERRORS as error:
        return f"unreadable Parquet file ({' '.join(str(error).split())})"
    if not {"run_id", "status"} <= set(names):
        return "not a slambench run row (no run_id or status column)"
    return None


def unreadable_files(folder: Path) -> dict[Path, str]:
    """Every run file or runs segment that is not readable run rows, with the reason (one footer read each)."""
    paths = [*segment_paths(folder, RUNS_DIR), *sorted(loose_paths(folder, RUNS_DIR).values())]
    found = {path: file_problem(path) for path in paths}
    return {path: problem for path, problem in found.items() if problem is not None}


# ------------------------------------------------------------------------------------------------ writing


def write_segment(folder: Path, runs: pa.Table, generations: pa.Table, name: str | None = None) -> str:
    """Publish `runs` and their `generations` as a segment pair (generations first); returns its name.

    `name` given: the pair replaces the segment of that name (each file atomically, runs first: see `remove_runs`).
    """
    runs = conform(runs, RUN_SCHEMA)
    generations = conform(generations, GENERATION_SCHEMA)
    metadata = {**(runs.schema.metadata or {}), GENERATION_ROWS_KEY: str(generations.num_rows).encode()}
    runs = runs.replace_schema_metadata(metadata)
    for table in (RUNS_DIR, GENERATIONS_DIR):
        (folder / table).mkdir(parents=True, exist_ok=True)
    if name is None:
        name = _next_name(folder)
        order = [(GENERATIONS_DIR, generations), (RUNS_DIR, runs)]
    else:
        order = [(RUNS_DIR, runs), (GENERATIONS_DIR, generations)]
    for table, content in order:
        path = folder / table / name
        if table == GENERATIONS_DIR and content.num_rows == 0:
            path.unlink(missing_ok=True)  # a pair of failed runs only: no generations file
            continue
        with atomic_path(path) as temporary:
            pq.write_table(content, temporary)
    return name


def _next_name(folder: Path) -> str:
    numbers = [int(path.stem[len(SEGMENT_PREFIX) :]) for table in (RUNS_DIR, GENERATIONS_DIR)
               for path in segment_paths(folder, table) if path.stem[len(SEGMENT_PREFIX) :].isdigit()]  # fmt: skip
    return f"{SEGMENT_PREFIX}{min(numbers, default=_FIRST_NUMBER + 1) - 1:012d}.parquet"


def compact_pending(folder: Path, in_segments: set[str]) -> list[str]:
    """Move the pending runs (and loose runs of the loose layout) into a new segment pair; their run ids.

    `in_segments`: the run ids already in a segment, whose pending copies are dropped rather than stored twice
    (a kill between a segment's publication and its pending files' removal leaves such copies).
    """
    rows = loose_paths(folder, RUNS_DIR)
    generations = loose_paths(folder, GENERATIONS_DIR)
    fresh = sorted(set(rows) - in_segments)
    if fresh:
        runs_table = _read_files([rows[run] for run in fresh], RUN_SCHEMA.names, RUN_SCHEMA, row_check=True)
        stored = set(runs_table.column("run_id").to_pylist())
        ok = [run for run in fresh if run in stored and run in generations]
        generations_table = _read_files([generations[run] for run in ok], GENERATION_SCHEMA.names, GENERATION_SCHEMA)
        if runs_table.num_rows:
            write_segment(folder, runs_table, generations_table)
        fresh = sorted(stored)
    for run in rows:
        if run in in_segments or run in fresh:
            rows[run].unlink(missing_ok=True)  # the row first: a pending row means its generations are pending
            if run in generations:
                generations[run].unlink(missing_ok=True)
    return fresh


def remove_runs(folder: Path, run_ids: Iterable[str]) -> None:
    """Forget the runs `run_ids` wherever they are stored: per-run files (row first), and segments (rewritten)."""
    run_ids = set(run_ids)
    if not run_ids:
        return
    rows, generations = loose_paths(folder, RUNS_DIR), loose_paths(folder, GENERATIONS_DIR)
    for run in run_ids & rows.keys():
        rows[run].unlink(missing_ok=True)
    for run in run_ids & generations.keys():
        generations[run].unlink(missing_ok=True)
    value_set = pa.array(sorted(run_ids), pa.string())
    for runs_path in segment_paths(folder, RUNS_DIR):
        ids = segment_ids_of(runs_path)
        hit = pc.is_in(ids, value_set=value_set)
        if not pc.any(hit).as_py():
            continue
        generations_path = folder / GENERATIONS_DIR / runs_path.name
        if pc.all(hit).as_py():
            runs_path.unlink()  # the row first: its generations without it are ignored, then removed
            generations_path.unlink(missing_ok=True)
            fsync_folder(runs_path.parent)
            continue
        runs = pq.read_table(runs_path)
        runs = runs.filter(pc.invert(pc.is_in(runs.column("run_id"), value_set=value_set)))
        kept = empty_table(GENERATION_SCHEMA)
        if generations_path.is_file():
            kept = read_generations_of(generations_path, runs.column("run_id").combine_chunks())
        write_segment(folder, runs, kept, name=runs_path.name)


def read_segment(path: Path, schema: pa.Schema) -> pa.Table:
    """A whole segment (or per-run file) with the columns of `schema` (null where the file lacks one)."""
    return read_file(path, schema.names, schema)


def read_generations_of(generations_path: Path, run_ids: pa.Array) -> pa.Table:
    table = read_segment(generations_path, GENERATION_SCHEMA)
    return table.filter(pc.is_in(table.column("run_id"), value_set=run_ids))


def segment_pairs(folder: Path) -> Iterator[tuple[pa.Table, pa.Table]]:
    """Each segment pair of `folder` as (runs, generations) tables, then its per-run files as one more pair."""
    for runs_path in segment_paths(folder, RUNS_DIR):
        runs = read_segment(runs_path, RUN_SCHEMA)
        generations_path = folder / GENERATIONS_DIR / runs_path.name
        ids = runs.column("run_id").combine_chunks()
        generations = (
            read_generations_of(generations_path, ids) if generations_path.is_file() else empty_table(GENERATION_SCHEMA)
        )
        yield runs, generations
    loose = loose_paths(folder, RUNS_DIR)
    if loose:
        runs = read_runs(folder)
        runs = runs.filter(pc.is_in(runs.column("run_id"), value_set=pa.array(sorted(loose), pa.string())))
        generations = read_generations(folder)
        yield runs, generations.filter(pc.is_in(generations.column("run_id"), value_set=runs.column("run_id")))


# ------------------------------------------------------------------------------------------------ the writer


def write_pending(folder: Path, encoded: EncodedRun) -> None:
    """Store one finished run in .pending/: its generations first, then its run row (whose presence means done).

    A failed run has no generations; a generations file left by an earlier attempt is removed first.
    """
    generations_path = pending_folder(folder, GENERATIONS_DIR) / f"{encoded.run_id}.parquet"
    if encoded.generations is not None:
        _write_creating_folder(generations_path, encoded.generations)
    else:
        generations_path.unlink(missing_ok=True)
    _write_creating_folder(pending_folder(folder, RUNS_DIR) / f"{encoded.run_id}.parquet", encoded.run)


def _write_creating_folder(path: Path, data: bytes) -> None:
    try:
        write_bytes_atomically(path, data)
    except FileNotFoundError:  # the folder's first run: no runs/ or generations/ yet
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes_atomically(path, data)


class SegmentWriter:
    """The single writer's store: each finished run to .pending/ at once, compacted into segments as it goes.

    Compacts every `every_runs` runs or `every_s` seconds (whichever comes first) and at `flush()`.
    """

    def __init__(self, folder: Path, *, every_runs: int = 1000, every_s: float = 600.0) -> None:
        self.folder = Path(folder)
        self.every_runs, self.every_s = every_runs, every_s
        self._pending = 0
        self._since = time.monotonic()

    def add(self, encoded: EncodedRun) -> None:
        """Store one run's per-run files (write_pending); then compact when due."""
        write_pending(self.folder, encoded)
        self._pending += 1
        if self._pending >= self.every_runs or time.monotonic() - self._since >= self.every_s:
            self.flush()

    def flush(self) -> None:
        if self._pending:
            compact_pending(self.folder, set())  # this writer's pending runs: tidy compacted everything older
        self._pending = 0
        self._since = time.monotonic()
