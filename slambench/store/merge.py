"""`slambench merge A B ... --out C`: the runs of several results folders (parts of one grid run in different
places) in one folder, as if they had been run there.

Refused, before anything is written (one line, exit code 2): a source that is not a results folder or is being
written; grids that differ in anything but the axes that list their runs (seeds, maps, problems, algorithms: the
merged grid takes the union of each, in order of first appearance); a run id stored in two sources with rows that
differ in any column but the timing ones (schema.TIMING_COLUMNS: a run computed twice is the same run); an --out
folder that already holds runs. A run stored in several sources is kept once (from the first source).
The output is written with ResultsFolder.add_segment, one segment pair per source segment, under the output's lock.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import yaml

from slambench.errors import ResultsError
from slambench.store.folder import ResultsFolder
from slambench.store.schema import RUN_SCHEMA, TIMING_COLUMNS
from slambench.store.segments import empty_table

RUN_AXES = ("seeds", "maps", "problems", "algorithms")  # what may differ between parts of one grid


def merge_folders(sources: Sequence[Path], out: Path) -> int:
    """Merge `sources` into `out`; the number of runs stored there."""
    sources = [Path(source) for source in sources]
    out = Path(out)
    grids = [_source_grid(source) for source in sources]
    merged = merged_grid(grids, sources)
    target = ResultsFolder(out)
    if out.exists() and (not out.is_dir() or target.run_count() or target.read_grid()):
        raise ResultsError("the --out folder already holds results; merge into a new folder", source=out)
    runs = [ResultsFolder(source).read_runs() for source in sources]
    _check_conflicts(runs, sources)
    stored = 0
    with target.lock():
        target.write_grid(yaml.safe_dump(merged, sort_keys=False))
        taken: set[str] = set()
        for source in sources:
            for pair_runs, pair_generations in ResultsFolder(source).segment_pairs():
                ids = pair_runs.column("run_id")
                fresh = pair_runs.filter(pc.invert(pc.is_in(ids, value_set=pa.array(sorted(taken), pa.string()))))
                if not fresh.num_rows:
                    continue
                fresh_ids = fresh.column("run_id").combine_chunks()
                generations = pair_generations.filter(pc.is_in(pair_generations.column("run_id"), value_set=fresh_ids))
                target.add_segment(fresh, generations)
                taken.update(fresh_ids.to_pylist())
                stored += fresh.num_rows
    return stored


def _source_grid(source: Path) -> dict[str, Any]:
    if not source.is_dir():
        raise ResultsError("no such results folder", source=source)
    folder = ResultsFolder(source)
    grid = folder.read_grid()
    if grid is None:
        raise ResultsError("no grid.yaml: not a slambench results folder", source=source)
    writer = folder.writer_now()
    if writer is not None:
        raise ResultsError(f"a slambench run is writing it now ({writer})", source=source)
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
    known, origin = empty_table(RUN_SCHEMA, compared), {}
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
