"""`slambench merge A B ... --out C`: the runs of several results folders (parts of one grid run in different
places) in one folder, as if they had been run there.

Refused, before anything is written (one line, exit code 2): a source that is not a results folder or is being
written; grids that differ in anything but the axes that list their runs (seeds, maps, problems, algorithms: the
merged grid takes the union of each, in order of first appearance); a run id stored in two sources with rows that
differ in any column but the timing ones (schema.TIMING_COLUMNS: a run computed twice is the same run); an --out
folder that already holds runs. A run stored in several sources is kept once (from the first source).
The output is written by segments.write_segment, one segment pair per source segment, under the output's lock.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import yaml

from slambench.errors import ResultsError
from slambench.store import run_files, segments
from slambench.store.lock import FolderLock
from slambench.store.schema import GENERATION_SCHEMA, RUN_SCHEMA, RUNS_DIR, TIMING_COLUMNS

RUN_AXES = ("seeds", "maps", "problems", "algorithms")  # what may differ between parts of one grid


def merge_folders(sources: Sequence[Path], out: Path) -> int:
    """Merge `sources` into `out`; the number of runs stored there."""
    sources = [Path(source) for source in sources]
    out = Path(out)
    grids = [_source_grid(source) for source in sources]
    merged = merged_grid(grids, sources)
    if out.exists() and (not out.is_dir() or segments.stored_run_count(out) or run_files.read_grid(out)):
        raise ResultsError("the --out folder already holds results; merge into a new folder", source=out)
    runs = [segments.read_runs(source) for source in sources]
    _check_conflicts(runs, sources)
    stored = 0
    with FolderLock(out):
        run_files.write_grid(out, yaml.safe_dump(merged, sort_keys=False))
        taken: set[str] = set()
        for source in sources:
            for pair_runs, pair_generations in _pairs(source):
                ids = pair_runs.column("run_id")
                fresh = pair_runs.filter(pc.invert(pc.is_in(ids, value_set=pa.array(sorted(taken), pa.string()))))
                if not fresh.num_rows:
                    continue
                fresh_ids = fresh.column("run_id").combine_chunks()
                generations = pair_generations.filter(pc.is_in(pair_generations.column("run_id"), value_set=fresh_ids))
                segments.write_segment(out, fresh, generations)
                taken.update(fresh_ids.to_pylist())
                stored += fresh.num_rows
    return stored


def _source_grid(source: Path) -> dict[str, Any]:
    if not source.is_dir():
        raise ResultsError("no such results folder", source=source)
    grid = run_files.read_grid(source)
    if grid is None:
        raise ResultsError("no grid.yaml: not a slambench results folder", source=source)
    if FolderLock(source).is_held():
        raise ResultsError(f"a slambench run is writing it now ({FolderLock(source).owner()})", source=source)
    return grid


def merged_grid(grids: Sequence[dict[str, Any]], sources: Sequence[Path]) -> dict[str, Any]:
    """The grid of the merged folder: the sources' grids, which must agree but on RUN_AXES, with those united."""
    first = grids[0]
    merged = dict(first)
    for grid, source in zip(grids[1:], sources[1:], strict=True):
        for key in sorted((first.keys() | grid.keys()) - set(RUN_AXES)):
            if first.get(key) != grid.get(key):
                raise ResultsError(
                    f"its grid differs from {sources[0]}'s in {key!r} ({grid.get(key)!r}, not {first.get(key)!r}); "
                    "only parts of one grid can be merged",
                    source=source,
                )
        for axis in RUN_AXES:
            merged[axis] = list(merged.get(axis) or []) + [
                value for value in grid.get(axis) or [] if value not in (merged.get(axis) or [])
            ]
    return merged


def _check_conflicts(runs: Sequence[pa.Table], sources: Sequence[Path]) -> None:
    """A ResultsError naming the first run id stored in two sources with rows that differ (but in timing)."""
    compared = [name for name in RUN_SCHEMA.names if name not in TIMING_COLUMNS]
    known, origin = segments.empty_table(RUN_SCHEMA, compared), {}
    for table, source in zip(runs, sources, strict=True):
        table = table.select(compared)
        shared = table.filter(pc.is_in(table.column("run_id"), value_set=known.column("run_id")))
        if shared.num_rows:
            earlier = known.filter(pc.is_in(known.column("run_id"), value_set=shared.column("run_id")))
            rows = {row["run_id"]: row for row in earlier.to_pylist()}
            for row in shared.to_pylist():
                other = rows[row["run_id"]]
                differing = [name for name in compared if not _same(row[name], other[name])]
                if differing:
                    raise ResultsError(
                        f"run {row['run_id']} is stored in {origin[row['run_id']]} too, with other values of "
                        f"{', '.join(differing)}; refusing to merge different results under one run id",
                        source=source,
                    )
        fresh = table.filter(pc.invert(pc.is_in(table.column("run_id"), value_set=known.column("run_id"))))
        origin.update(dict.fromkeys(fresh.column("run_id").to_pylist(), source))
        known = pa.concat_tables([known, fresh])


def _same(a: Any, b: Any) -> bool:
    return a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)  # NaN equals NaN here


def _pairs(folder: Path):
    """Each segment pair of `folder` as (runs, generations) tables, then its per-run files as one more pair."""
    for runs_path in segments.segment_paths(folder, RUNS_DIR):
        runs = segments.conform(segments.read_segment(runs_path, RUN_SCHEMA), RUN_SCHEMA)
        generations_path = runs_path.parent.parent / "generations" / runs_path.name
        ids = runs.column("run_id").combine_chunks()
        generations = (
            segments.read_generations_of(generations_path, ids)
            if generations_path.is_file()
            else segments.empty_table(GENERATION_SCHEMA)
        )
        yield runs, generations
    loose = segments.loose_paths(folder, RUNS_DIR)
    if loose:
        runs = segments.read_runs(folder)
        runs = runs.filter(pc.is_in(runs.column("run_id"), value_set=pa.array(sorted(loose), pa.string())))
        generations = segments.read_generations(folder)
        yield runs, generations.filter(pc.is_in(generations.column("run_id"), value_set=runs.column("run_id")))
