"""Execute a grid into a results folder: `run_grid` checks and locks the folder, resumes, stores each result.

One run is computed by engine.one_run (pure), somewhere chosen by an executor (engine.executors: this process, the
local pool, a Dask cluster); what the user sees while it runs is engine.progress's.

run_grid's rules, in the order it applies them:
- The folder belongs to one grid. Its grid.yaml is compared with the new grid: the same grid resumes; a
  grid of the same name whose runs include every run stored in the folder (more seeds, algorithms, maps)
  extends it; anything else (stored runs that the new grid would not contain, another name) is refused
  with a ResultsError, before anything is written, unless `force`, which deletes the foreign runs.
- The executor is opened (a Dask scheduler that does not answer is refused here, still before anything is
  written), then the folder is locked (ResultsFolder.lock) while the grid runs: a second `slambench run` on it
  gives up.
- Runs whose row says ok are skipped; failed runs are retried (a failure may have been fixed since);
  `force` reruns everything. Rows of runs about to be rerun are removed first, so a kill at any moment
  leaves each run either complete or absent, never stale.
- This process alone writes: each result as it arrives, generations then the run row, atomically, into the
  folder's .pending/; gathered into segment files every 1000 runs or 10 minutes and at the end of the grid
  (store.folder.ResultsFolder, whose docstring says why a kill at any moment is safe).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from slambench.engine.executors import Executor, executor_for
from slambench.engine.grid import Grid, RunSpec
from slambench.engine.identity import expand
from slambench.engine.one_run import RunResult, run_one
from slambench.engine.progress import Progress, SilentProgress
from slambench.errors import ResultsError
from slambench.store.folder import ResultsFolder

SEGMENT_EVERY_RUNS = 1000  # a segment per 1000 runs, or per 10 minutes of a slow grid: at most a few thousand
SEGMENT_EVERY_S = 600.0  # segments in a week of a cluster, and pandas sees the runs a few minutes after they end

__all__ = ["GridOutcome", "RunResult", "check_folder", "run_grid", "run_one"]


@dataclass
class GridOutcome:
    folder: Path
    total: int
    skipped: int = 0
    ok: int = 0
    failed: list[RunSpec] = field(default_factory=list)
    lost: list[RunSpec] = field(default_factory=list)  # never finished: a worker process died
    lost_reason: str = ""
    notes: list[str] = field(default_factory=list)

    @property
    def exit_code(self) -> int:
        return 1 if self.failed or self.lost else 0

    def summary(self) -> str:
        text = (
            f"{self.folder}: {self.ok} runs done, {self.skipped} skipped (already stored), {len(self.failed)} failed"
            f" of {self.total}"
        )
        if self.failed:
            text += "\nfailed: " + ", ".join(f"{spec.cell} ({spec.run_id})" for spec in self.failed)
        if self.lost:
            text += f"\n{len(self.lost)} runs did not finish ({self.lost_reason}); rerun to complete them"
        return text


def run_grid(
    grid: Grid,
    folder: Path,
    *,
    workers: int = 2,
    scheduler: str | None = None,
    force: bool = False,
    progress: Progress | None = None,
    select: Callable[[RunSpec], bool] | None = None,
) -> GridOutcome:
    """Run every run of `grid` not yet stored in `folder`; see the module docstring for the rules.

    `workers` local processes (1: in this process), or the Dask cluster at `scheduler` (an address such as
    tcp://host:8786, or local:N for a LocalCluster of N processes). `select` runs only the grid's runs it accepts
    (a tuning trial's instances one step at a time); grid.yaml is the whole grid's, so the rest are missing.
    """
    if workers < 1:
        raise ResultsError(f"--workers must be at least 1, not {workers}")
    folder = Path(folder)
    specs = expand(grid)
    check_folder(grid, specs, folder, force=force)  # before anything is created or written
    wanted = specs if select is None else [spec for spec in specs if select(spec)]
    outcome = GridOutcome(folder=folder, total=len(wanted), notes=long_step_notes(grid))
    progress = progress or SilentProgress()
    with executor_for(workers, scheduler) as executor, ResultsFolder(folder).lock():
        _run_pending(grid, specs, wanted, folder, executor, force=force, outcome=outcome, progress=progress)
    return outcome


def long_step_notes(grid: Grid) -> list[str]:
    """Under a time budget, a line per method whose single step may overrun it by far (Algorithm.long_steps)."""
    from slambench.algorithms.base import algorithm_class

    if grid.time_budget_s is None:
        return []
    names = sorted(
        {entry.name for entry in grid.algorithms if getattr(algorithm_class(entry.name), "long_steps", False)}
    )
    return [
        f"note: time_budget_s {grid.time_budget_s:g} s is checked after each step; one step of {name} may take far"
        " longer, so its runs may overrun it (their cpu_s says by how much)"
        for name in sorted(names)
    ]


def _run_pending(
    grid: Grid,
    specs: list[RunSpec],
    wanted: list[RunSpec],
    folder: Path,
    executor: Executor,
    *,
    force: bool,
    outcome: GridOutcome,
    progress: Progress,
) -> None:
    foreign = check_folder(grid, specs, folder, force=force)  # again, now that nobody else writes
    results = ResultsFolder(folder)
    outcome.notes.extend(results.tidy())  # the clean state after a kill: everything stored is in segments
    results.remove_runs(foreign)
    if foreign:
        outcome.notes.append(f"removed {len(foreign)} runs of the previous grid (--force)")
    results.write_grid(grid.to_yaml())
    stored = results.run_statuses()
    pending = [spec for spec in wanted if force or stored.get(spec.run_id) != "ok"]
    outcome.skipped = len(wanted) - len(pending)
    results.remove_runs({spec.run_id for spec in pending} & stored.keys())
    writer = results.add_runs(every_runs=SEGMENT_EVERY_RUNS, every_s=SEGMENT_EVERY_S)
    executor.submit(pending)  # before the progress bar starts its refresh thread: a pool forks here
    progress.start(len(pending), outcome.skipped)
    try:
        for spec, (run, encoded) in executor.completed():
            writer.add(encoded)
            if run["status"] == "ok":
                outcome.ok += 1
            else:
                outcome.failed.append(spec)
            progress.advance(spec, run)
        writer.flush()  # not after an error: the next run's tidy compacts what is pending
    finally:
        progress.stop()
    outcome.lost, outcome.lost_reason = executor.lost, executor.lost_reason


def check_folder(grid: Grid, specs: list[RunSpec], folder: Path, *, force: bool) -> set[str]:
    """The run ids stored in `folder` that do not belong to `grid` (empty unless force: else refused)."""
    if folder.exists() and not folder.is_dir():
        raise ResultsError("the results folder is a file, not a folder", source=folder)
    results = ResultsFolder(folder)
    stored_grid = results.read_grid()
    if stored_grid is None:
        if results.holds_runs_folder() and not force:
            raise ResultsError("the folder holds runs but no grid.yaml; use another --out, or --force", source=folder)
        if not results.holds_runs_folder():
            return set()
    wanted = {spec.run_id for spec in specs}
    foreign = (set(results.run_statuses()) | results.unfinished_run_ids()) - wanted
    same_name = stored_grid is not None and stored_grid.get("name") == grid.name
    if force or not foreign:  # the same grid, or one that extends it (more seeds, algorithms, maps)
        return foreign
    stale = results.version_changes(foreign, {spec.algorithm: spec.algorithm_version for spec in specs})
    if same_name and stale:
        reason = f"{len(foreign)} stored runs were made by other versions ({stale})"
    elif same_name:
        reason = f"{len(foreign)} stored runs are not in this grid"
    else:
        reason = f"it holds the grid {stored_grid.get('name')!r}"
    raise ResultsError(
        f"the folder holds another grid ({reason}); use another --out, or --force to replace its runs", source=folder
    )
