"""The state of a results folder against its stored grid: done, failed, missing, stale and unreadable runs,
and which slambench and algorithm versions wrote the stored runs (`slambench status DIR [--json]`)."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from slambench.errors import SlambenchError
from slambench.store.encoding import arrow_array
from slambench.store.folder import ResultsFolder


@dataclass
class FolderStatus:
    folder: str
    grid: str | None
    total: int  # the runs of the stored grid
    done: int
    failed: int
    missing: int
    stale: int  # stored runs that are not in the grid (another version of a method or map, another grid)
    unreadable: dict[str, str] = field(default_factory=dict)  # file -> why
    versions: list[dict[str, Any]] = field(default_factory=list)  # {slambench, algorithm, version, runs}
    writer: str | None = None  # who is writing the folder now
    note: str = ""  # why the counts are estimates, when the grid could not be expanded

    @property
    def complete(self) -> bool:
        return not (self.missing or self.failed or self.unreadable)

    @property
    def exit_code(self) -> int:
        """0 when every run of the grid is done, 1 when some are missing or failed (or unreadable)."""
        return 0 if self.complete else 1

    def to_json(self) -> dict[str, Any]:
        return {**asdict(self), "complete": self.complete}

    def lines(self) -> list[str]:
        text = [
            f"{self.folder}: grid {self.grid!r}, {self.total} runs: {self.done} done, {self.failed} failed, "
            f"{self.missing} missing"
        ]
        if self.note:
            text.append(self.note)
        if self.stale:
            text.append(
                f"{self.stale} stored runs are not in this grid (made by other versions, or by another grid); "
                "`slambench run --force` replaces them"
            )
        text.extend(
            f"unreadable: {path} ({why}); `slambench run` sets it aside" for path, why in self.unreadable.items()
        )
        for group in self.versions:
            made_by = f"slambench {group['slambench']}, {group['algorithm']} version {group['version']}"
            text.append(f"  {made_by}: {group['runs']} runs")
        if self.writer:
            text.append(f"a slambench run is writing it now ({self.writer})")
        return text


def folder_status(folder: Path) -> FolderStatus:
    """The status of `folder`; a SlambenchError when it is not a results folder."""
    folder = Path(folder)
    results = ResultsFolder(folder)
    grid = results.read_grid()
    if grid is None:
        raise SlambenchError("no grid.yaml: not a slambench results folder", source=folder)
    columns = ["run_id", "status", "algorithm", "algorithm_version", "slambench_version"]
    rows = results.read_runs(columns)
    wanted, note = _wanted_run_ids(grid, folder)
    # Counted in Arrow, not over Python rows: a million stored runs are a million dicts otherwise.
    if wanted is None:
        total, in_grid = _axes_product(grid, folder), rows
    else:
        total = len(set(wanted))
        in_grid = rows.filter(pc.is_in(rows.column("run_id"), value_set=arrow_array(wanted, pa.string())))
    statuses = {key[0]: count for key, count in _counts(in_grid.select(["status"])).items()}
    done, failed = statuses.get("ok", 0), statuses.get("failed", 0)
    versions = Counter()
    for (slambench, algorithm, version), count in _counts(
        rows.select(["slambench_version", "algorithm", "algorithm_version"])
    ).items():
        versions[(slambench or "unknown", algorithm, version or "unversioned")] += count
    return FolderStatus(
        folder=str(folder),
        grid=grid.get("name"),
        total=total,
        done=done,
        failed=failed,
        missing=max(total - done - failed, 0),
        stale=rows.num_rows - in_grid.num_rows,
        unreadable={str(path): why for path, why in results.unreadable_files().items()},
        versions=[
            {"slambench": slambench, "algorithm": algorithm, "version": version, "runs": count}
            for (slambench, algorithm, version), count in sorted(versions.items())
        ],
        writer=results.writer_now(),
        note=note,
    )


def _counts(table: pa.Table) -> dict[tuple[Any, ...], int]:
    """How many rows hold each combination of the table's values. Counted on dictionary codes in numpy: Arrow's
    group_by, and comparing with a Python scalar, import pandas (0.3-0.5 s of a status that needs none)."""
    codes = np.zeros(table.num_rows, dtype=np.int64)
    dictionaries = []
    for column in table.columns:
        encoded = pc.dictionary_encode(column.combine_chunks(), null_encoding="encode")
        dictionaries.append(encoded.dictionary.to_pylist())
        indices = encoded.indices  # int32 and without nulls (nulls are encoded); to_numpy would import pandas too
        values = np.frombuffer(indices.buffers()[1], np.int32, len(indices), indices.offset * 4) if len(indices) else 0
        codes = codes * max(len(encoded.dictionary), 1) + values
    counts = {}
    for code, count in zip(*np.unique(codes, return_counts=True), strict=True):
        key = []
        for dictionary in reversed(dictionaries):
            code, index = divmod(int(code), len(dictionary))
            key.append(dictionary[index])
        counts[tuple(reversed(key))] = int(count)
    return counts


def _wanted_run_ids(grid: dict[str, Any], folder: Path) -> tuple[list[str] | None, str]:
    """The run ids of the stored grid as this slambench computes them (None, and why, when it cannot)."""
    from slambench.engine.grid import Grid
    from slambench.engine.identity import run_ids
    from slambench.engine.plugins import import_plugins

    data = dict(grid)
    if data.get("budget") is not None:
        data.pop("generations", None)  # grid.yaml holds both; the model derives one from the other
    try:
        import_plugins()
        return run_ids(Grid.model_validate(data)), ""
    except (SlambenchError, OSError, ValueError, TypeError) as error:  # pydantic's ValidationError is a ValueError
        reason = " ".join(str(error).split())[:200]
        return None, f"counts against the grid's axes only: its runs cannot be listed here ({reason})"


def _axes_product(grid: dict[str, Any], folder: Path) -> int:
    """An estimate when the runs cannot be listed: one instance per map entry (a suite has more), every kernel,
    each algorithm entry on its own seeds or the grid's."""
    try:
        seeds = [
            len(entry.get("seeds") or grid["seeds"]) if isinstance(entry, dict) else len(grid["seeds"])
            for entry in grid["algorithms"]
        ]
        return len(grid["maps"]) * len(grid["problems"]) * len(grid.get("kernels") or [None]) * sum(seeds)
    except (KeyError, TypeError, AttributeError):
        raise SlambenchError("grid.yaml lacks maps, problems, algorithms or seeds", source=folder) from None
