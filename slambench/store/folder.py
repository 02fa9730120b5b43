"""The results folder as one object: every reader and the single writer of a folder go through `ResultsFolder`.

How the files are laid out is store.schema's (names), store.segments' (segment pairs, .pending/), store.repair's
(tidying after a kill) and store.legacy's (the layouts of earlier versions); this module is their one entrance.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import pyarrow as pa
import yaml

from slambench.errors import ResultsError
from slambench.store import legacy, repair, segments
from slambench.store.atomic import write_bytes_atomically
from slambench.store.encoding import EncodedRun
from slambench.store.lock import FolderLock
from slambench.store.schema import GENERATIONS_DIR, GRID_FILE, RUNS_DIR
from slambench.store.targets import PoseTarget


class ResultsFolder:
    """A results folder: its grid file, its runs table (one row per run) and its generations table.

    The contract, which every method keeps:
    - One writer. Only the holder of `lock()` (one `slambench run` or `merge`) writes: `tidy`, `write_grid`,
      `add_runs`' writer, `add_segment`, `remove_runs`. Readers take no lock and may read while it writes.
    - A stored row means done. A run is added in two steps: its generations, then its row, into .pending/
      (each file atomic: store.atomic), then compacted into a segment pair (generations published first, then
      the runs, then the pending files removed). So a run row is stored only once its generations are stored
      at the same kind of place, a run is in at most one runs segment, and a run once stored stays stored.
    - Kill safety. A kill at any instruction of the writer, then a rerun (whose `tidy` restores the clean
      state), gives the folder of the uninterrupted run: runs either complete or absent, never stale or twice.
    - Plain tools read it. `pandas.read_parquet(path / "runs")` (and "generations") loads a table in one call:
      only runs/*.parquet and generations/*.parquet are visible, each file whole (temporary names and .pending/
      are hidden), no run twice. After a kill, until the next run tidies, they may miss pending runs (never
      lost) and show generation rows of runs without a row, which every reader here ignores.
    - Earlier versions are read: their loose per-run files, their missing columns and, asked for, the target
      columns of their runs (store.legacy), so every table read here has the current schema.
    - Unreadable files (zero bytes, not Parquet, not run rows) are skipped by the readers, named by
      `unreadable_files`, and set aside by `tidy`.
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)

    def __repr__(self) -> str:
        return f"ResultsFolder({str(self.path)!r})"

    # -------------------------------------------------------------------------------------------- the grid

    def read_grid(self) -> dict[str, Any] | None:
        """The stored resolved grid, or None when the folder holds none."""
        path = self.path / GRID_FILE
        if not path.is_file():
            return None
        try:
            # libyaml's loader where PyYAML has it: the same document, 6 times faster (a million-run grid.yaml
            # lists 100,000 seeds: 4.2 s with the pure-Python loader, 0.65 s with libyaml's)
            loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
            data = yaml.load(path.read_text(encoding="utf-8"), Loader=loader)  # noqa: S506 (a safe loader)
        except yaml.YAMLError as error:
            raise ResultsError(f"unreadable grid file ({str(error).splitlines()[0]})", source=path) from None
        if not isinstance(data, dict):
            raise ResultsError("not a slambench grid file", source=path)
        return data

    def write_grid(self, text: str) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        write_bytes_atomically(self.path / GRID_FILE, text.encode())

    # -------------------------------------------------------------------------------------------- reading

    def holds_runs_folder(self) -> bool:
        """Whether the folder has a runs/ folder (a results folder, or the remains of one)."""
        return (self.path / RUNS_DIR).is_dir()

    def read_runs(
        self, columns: list[str] | None = None, *, current_meaning: bool = False, success: PoseTarget | None = None
    ) -> pa.Table:
        """The `columns` (default: all) of every readable run row, once each; null where a file lacks a column.

        current_meaning: the nulls of earlier versions read as they meant (store.legacy.with_current_meaning).
        success: every ok run with the target columns judged by these thresholds (store.targets), all columns
        read; those of runs stored without them computed from their generation rows (store.legacy).
        """
        table = segments.read_runs(self.path, None if success is not None else columns)
        if current_meaning:
            table = legacy.with_current_meaning(table)
        if success is not None and legacy.lacking_target_columns(table, success).any():
            generations = self.read_generations(list(legacy.HITTING_COLUMNS))
            table = legacy.with_target_columns(table, generations, success, source=self.path)
        return table if columns is None else table.select(columns)

    def read_generations(self, columns: list[str] | None = None) -> pa.Table:
        """The `columns` of the generation rows of every stored run that has a row (each run's rows once)."""
        return segments.read_generations(self.path, columns)

    def run_statuses(self) -> dict[str, str]:
        """run_id -> status ("ok" or "failed") of every readable run row."""
        table = self.read_runs(["run_id", "status"])
        return dict(zip(table.column("run_id").to_pylist(), table.column("status").to_pylist(), strict=True))

    def run_count(self) -> int:
        """How many runs are stored, from the segments' footers and the names of the per-run files."""
        return segments.stored_run_count(self.path)

    def unfinished_run_ids(self) -> set[str]:
        """The runs with per-run generation files but perhaps no row (a run killed between its two files)."""
        return set(segments.loose_paths(self.path, GENERATIONS_DIR))

    def unreadable_files(self) -> dict[Path, str]:
        """Every run file or runs segment that is not readable run rows, with the reason."""
        return segments.unreadable_files(self.path)

    def segment_paths(self, table: str = RUNS_DIR) -> list[Path]:
        """The published segments of `table` (runs or generations), newest first."""
        return segments.segment_paths(self.path, table)

    def segment_pairs(self) -> Iterator[tuple[pa.Table, pa.Table]]:
        """Each segment pair as (runs, generations) tables, then the per-run files as one more pair."""
        return segments.segment_pairs(self.path)

    def version_changes(self, run_ids: set[str], current: Mapping[str, str]) -> str:
        """How the versions of the stored runs `run_ids` differ from `current` (algorithm name -> version) and from
        this slambench, e.g. "pso version 1, now 2; slambench 0.0.9, now 0.1.0"; "" when they do not."""
        from slambench import __version__

        table = self.read_runs(["run_id", "algorithm_name", "algorithm_version", "slambench_version"])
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

    # -------------------------------------------------------------------------------------------- the writer

    def lock(self) -> FolderLock:
        """The one-writer lock (a context manager); a second holder is refused with a ResultsError."""
        return FolderLock(self.path)

    def writer_now(self) -> str | None:
        """Who is writing the folder now (pid, host, since), or None."""
        lock = FolderLock(self.path)
        return lock.owner() if lock.is_held() else None

    def tidy(self) -> list[str]:
        """The clean state restored after a kill (store.repair); notes for the user. Under the lock only."""
        return repair.tidy(self.path)

    def add_runs(self, *, every_runs: int = 1000, every_s: float = 600.0) -> segments.SegmentWriter:
        """The writer of finished runs: `add(encoded)` stores one in .pending/ at once, compacted into a segment
        pair every `every_runs` runs or `every_s` seconds and at `flush()`. Under the lock only."""
        return segments.SegmentWriter(self.path, every_runs=every_runs, every_s=every_s)

    def add_run(self, encoded: EncodedRun) -> None:
        """One finished run into .pending/ (compacted by the next writer's flush or tidy). Under the lock only."""
        segments.write_pending(self.path, encoded)

    def add_segment(self, runs: pa.Table, generations: pa.Table) -> str:
        """Runs and their generations published at once as a new segment pair; its name. Under the lock only."""
        return segments.write_segment(self.path, runs, generations)

    def remove_runs(self, run_ids: Iterable[str]) -> None:
        """Forget the runs wherever they are stored (rows first, segments rewritten). Under the lock only."""
        segments.remove_runs(self.path, run_ids)
