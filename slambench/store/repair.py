"""Tidying a results folder: the clean state restored after a kill, by the writer, under the lock, before a grid runs.

In order: temporary files removed, unreadable files set aside (renamed `.corrupt-<name>`, their runs redone),
generations segments without their runs segment removed, generation rows of runs not in their pair rewritten
away, loose files of the earlier layout moved into .pending/ (store.legacy), and .pending/ compacted (runs
already in a segment dropped, not stored twice).
"""

from __future__ import annotations

import os
from pathlib import Path

import pyarrow.parquet as pq

from slambench.store import legacy, segments
from slambench.store.atomic import TEMPORARY_SUFFIX
from slambench.store.schema import GENERATIONS_DIR, RUNS_DIR

CORRUPT_PREFIX = ".corrupt-"  # hidden, so that readers skip it; kept for the user to look at


def remove_temporary_files(folder: Path) -> int:
    """Delete what a killed writer left behind; call only while holding the folder's lock."""
    count = 0
    pending = [segments.pending_folder(folder, table) for table in _TABLES]
    for sub in (folder, folder / RUNS_DIR, folder / GENERATIONS_DIR, *pending):
        for path in sub.glob(f".*{TEMPORARY_SUFFIX}"):
            path.unlink(missing_ok=True)
            count += 1
    return count


_TABLES = (RUNS_DIR, GENERATIONS_DIR)


def set_aside_unreadable(folder: Path) -> list[str]:
    """Rename each unreadable run file or runs segment to `.corrupt-<name>` (its runs are redone); one note each.

    Call only while holding the folder's lock.
    """
    notes = []
    for path, problem in segments.unreadable_files(folder).items():
        target = path.with_name(f"{CORRUPT_PREFIX}{path.name}")
        os.replace(path, target)
        generations = path.parent.parent / GENERATIONS_DIR / path.name
        if segments.is_segment_name(path.name) and generations.is_file():
            os.replace(generations, generations.with_name(f"{CORRUPT_PREFIX}{path.name}"))
        else:
            generations.unlink(missing_ok=True)
        notes.append(f"set aside {path} ({problem}) as {target.name}; its runs are redone")
    return notes


def repair_segments(folder: Path) -> None:
    """Remove generations segments without their runs segment, and rows of runs not in their pair (kill leftovers)."""
    rows = {path.name for path in segments.segment_paths(folder, RUNS_DIR)}
    for path in segments.segment_paths(folder, GENERATIONS_DIR):
        if path.name not in rows:
            path.unlink()
    for runs_path in segments.segment_paths(folder, RUNS_DIR):
        generations_path = folder / GENERATIONS_DIR / runs_path.name
        expected = segments.generation_rows(runs_path)
        found = pq.read_metadata(generations_path).num_rows if generations_path.is_file() else 0
        if found != expected:
            kept = segments.read_generations_of(generations_path, segments.segment_ids_of(runs_path))
            segments.write_segment(folder, pq.read_table(runs_path), kept, name=runs_path.name)


def tidy(folder: Path) -> list[str]:
    """Restore the clean state after a kill (see the module docstring); notes for the user. Under the lock only."""
    remove_temporary_files(folder)
    notes = set_aside_unreadable(folder)
    repair_segments(folder)
    migrated = legacy.migrate_loose_files(folder)
    segments.compact_pending(folder, segments.segment_run_ids(folder))
    for path in segments.loose_paths(folder, GENERATIONS_DIR).values():  # of runs killed before their row was stored
        path.unlink(missing_ok=True)
    if migrated:
        notes.append(f"compacted the per-run files of an older slambench into segments ({migrated} files)")
    return notes
