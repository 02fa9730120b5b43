"""Execute a grid: `run_one(spec)` computes one run (pure: no disk, no terminal), `run_grid` runs them all.

run_grid's rules, in the order it applies them:
- The folder belongs to one grid. Its grid.yaml is compared with the new grid: the same grid resumes; a
  grid of the same name whose runs include every run stored in the folder (more seeds, algorithms, maps)
  extends it; anything else (stored runs that the new grid would not contain, another name) is refused
  with a ResultsError, before anything is written, unless `force`, which deletes the foreign runs.
- The folder is locked (store.FolderLock) while the grid runs: a second `slambench run` on it gives up.
- Runs whose row says ok are skipped; failed runs are retried (a failure may have been fixed since);
  `force` reruns everything. Rows of runs about to be rerun are removed first, so a kill at any moment
  leaves each run either complete or absent, never stale.
- Runs execute in a process pool, in batches of consecutive runs (see `batches`). On Linux the workers
  are forked (when this process runs no other thread) after the parent has loaded every problem and
  run its objectives once: they inherit the modules, the distance fields and the compiled kernels, and
  start working at once. They do not inherit the folder's lock (store.FolderLock closes it in forked
  children). Elsewhere, or with other threads running, "forkserver" or "spawn" start clean workers that
  import the plugins and load the problems themselves. `workers=1` runs in this process.
- The parent alone writes: each result as it arrives, generations then the run row, atomically.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import math
import multiprocessing
import os
import platform
import sys
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
import pyarrow as pa

from slambench import __version__, store
from slambench.config import Grid, RunSpec, canonical_json, expand, import_plugins
from slambench.errors import ResultsError
from slambench.geometry import pose_errors
from slambench.loop import iterate

# ------------------------------------------------------------------------------------------------ one run


@dataclass(frozen=True)
class RunResult:
    """A run row (store.RUN_SCHEMA) and its generations (a table of store.GENERATION_SCHEMA, empty if it failed)."""

    run: dict[str, Any]
    generations: pa.Table

    @property
    def run_id(self) -> str:
        return self.run["run_id"]

    @property
    def ok(self) -> bool:
        return self.run["status"] == "ok"


class Generation(NamedTuple):
    """One generation's row, but for the run's cell columns (its fields are GENERATION_SCHEMA's names)."""

    generation: int
    evaluations: int
    best_error: float
    best_so_far_error: float
    mean_error: float
    translation_error_m: float
    rotation_error_rad: float
    elapsed_s: float
    best_x: float
    best_y: float
    best_alpha: float


def run_one(spec: RunSpec) -> RunResult:
    """Execute one run. Never raises for a failure of the run itself: that becomes a `failed` row."""
    from slambench.algorithms.base import create
    from slambench.problem import load_problem

    started = time.perf_counter()
    try:
        problem = load_problem(spec.map_entry, spec.problem, objective=spec.objective, base_dir=spec.base_dir)
        algorithm = create(spec.algorithm, spec.params)
        started = time.perf_counter()  # elapsed_s counts the search, not loading the (cached) problem
        rows: list[Generation] = []
        steps = iterate(
            algorithm,
            problem,
            spec.rng(),
            population=spec.population,
            generations=spec.generations,
            budget=spec.budget,
        )
        for generation, report in enumerate(steps, start=1):
            pose = np.asarray(report.best_so_far_pose, dtype=float)
            translation, rotation = pose_errors(pose, problem.truth)
            rows.append(
                Generation(
                    generation,
                    int(report.evaluations),
                    float(report.best_error),
                    float(report.best_so_far_error),
                    float(report.mean_error),
                    float(translation),
                    float(rotation),
                    time.perf_counter() - started,
                    float(pose[0]),
                    float(pose[1]),
                    float(pose[2]),
                )
            )
        last = rows[-1]
        pose = np.array([last.best_x, last.best_y, last.best_alpha])
        success = bool(
            last.translation_error_m <= spec.success.translation_m
            and last.rotation_error_rad <= math.radians(spec.success.rotation_deg)
        )
        outcome = {
            "status": "ok",
            "message": "",
            "generations_run": len(rows),
            "best_error": last.best_so_far_error,
            "exact_best_error": float(problem.exact_error(pose)[0]),
            "truth_error": problem.truth_error,
            "degeneracy": problem.degeneracy,
            "x": last.best_x,
            "y": last.best_y,
            "alpha": last.best_alpha,
            "translation_error_m": last.translation_error_m,
            "rotation_error_rad": last.rotation_error_rad,
            "success": success,
            "evaluations": last.evaluations,
            "elapsed_s": last.elapsed_s,
        }
        generations = store.generations_table(
            _cell_columns(spec), dict(zip(Generation._fields, zip(*rows, strict=True), strict=True))
        )
        return RunResult(run=_run_row(spec, outcome), generations=generations)
    except Exception as error:  # a failure is data: the grid goes on
        outcome = {
            "status": "failed",
            "message": f"{type(error).__name__}: {error}",
            "generations_run": 0,
            "success": False,
            "evaluations": 0,
            "elapsed_s": time.perf_counter() - started,
        }
        no_generations = store.generations_table(_cell_columns(spec), dict.fromkeys(Generation._fields, ()))
        return RunResult(run=_run_row(spec, outcome), generations=no_generations)


def _cell_columns(spec: RunSpec) -> dict[str, Any]:
    return {
        "run_id": spec.run_id,
        "map": spec.map_label,
        "instance": spec.instance,
        "problem": spec.problem,
        "algorithm": spec.label,
        "seed": spec.seed,
    }


_NUMERIC_OUTCOME = ("best_error", "exact_best_error", "truth_error", "x", "y", "alpha")
_NUMERIC_OUTCOME += ("translation_error_m", "rotation_error_rad")
# Filled where known (the instance's degeneracy, its certified optimum); null otherwise.
_INSTANCE_OUTCOME = ("degeneracy", "optimum_error", "optimum_gap", "optimum_x", "optimum_y", "optimum_alpha")
_INSTANCE_OUTCOME += ("optimum_translation_m", "optimum_rotation_rad", "outcome")
_VERSIONS = {
    "slambench_version": __version__,
    "python_version": platform.python_version(),
    "numpy_version": np.__version__,
}


def _run_row(spec: RunSpec, outcome: dict[str, Any]) -> dict[str, Any]:
    return {
        **_cell_columns(spec),
        "name": spec.grid_name,
        "algorithm_name": spec.algorithm,
        "algorithm_version": spec.algorithm_version,
        "params": canonical_json(spec.params),
        "objective": spec.objective,
        "population": spec.population,
        "generations": spec.generations,
        "budget": spec.budget,
        **dict.fromkeys(_NUMERIC_OUTCOME + _INSTANCE_OUTCOME),
        **outcome,
        **_VERSIONS,
        "created_at": datetime.now(UTC),
    }


# ------------------------------------------------------------------------------------------------ progress


class Progress(Protocol):
    """What run_grid tells its caller: the plan, then each stored result, then the end."""

    def start(self, total: int, skipped: int) -> None: ...

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None: ...

    def stop(self) -> None: ...


class SilentProgress:
    def start(self, total: int, skipped: int) -> None:
        pass

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None:
        pass

    def stop(self) -> None:
        pass


class LineProgress:
    """One plain line per finished run, for logs and pipes."""

    def __init__(self, stream: Any = None) -> None:
        self.stream = stream
        self.done = 0
        self.total = 0

    def start(self, total: int, skipped: int) -> None:
        self.total = total
        self._print(f"{total} runs to do, {skipped} already stored")

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None:
        self.done += 1
        status = "ok" if run["status"] == "ok" else f"FAILED ({run['message']})"
        seconds = run["elapsed_s"]
        self._print(f"[{self.done}/{self.total}] {spec.cell}: {status} in {seconds:.2f} s")

    def stop(self) -> None:
        pass

    def _print(self, text: str) -> None:
        print(text, file=self.stream or sys.stdout, flush=True)


class BarProgress:
    """A rich progress bar (runs done of total, failures, time left) for a terminal, on stderr."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
        from rich.progress import Progress as RichProgress

        self.failed = 0
        self.bar = RichProgress(
            TextColumn("[bold]runs"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failures]}"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            console=Console(stderr=True),
        )
        self.task = self.bar.add_task("runs", total=0, failures="")

    def start(self, total: int, skipped: int) -> None:
        self.bar.update(self.task, total=total)
        if skipped:
            self.bar.console.print(f"{skipped} runs already stored, skipped")
        self.bar.start()

    def advance(self, spec: RunSpec, run: dict[str, Any]) -> None:
        if run["status"] != "ok":
            from rich.text import Text

            self.failed += 1
            self.bar.console.print(Text.assemble(("failed ", "red"), f"{spec.cell}: {run['message']}"))
        self.bar.update(self.task, advance=1, failures=f"[red]{self.failed} failed[/red]" if self.failed else "")

    def stop(self) -> None:
        self.bar.stop()


def terminal_progress() -> Progress:
    """The bar when stderr is a terminal, plain lines otherwise."""
    return BarProgress() if sys.stderr.isatty() else LineProgress()


# ------------------------------------------------------------------------------------------------ the grid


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
    force: bool = False,
    progress: Progress | None = None,
) -> GridOutcome:
    """Run every run of `grid` not yet stored in `folder`; see the module docstring for the rules."""
    if workers < 1:
        raise ResultsError(f"--workers must be at least 1, not {workers}")
    folder = Path(folder)
    specs = expand(grid)
    outcome = GridOutcome(folder=folder, total=len(specs))
    check_folder(grid, specs, folder, force=force)  # before anything is created or written
    progress = progress or SilentProgress()
    with store.FolderLock(folder):
        foreign = check_folder(grid, specs, folder, force=force)  # again, now that nobody else writes
        outcome.notes.extend(store.tidy(folder))  # temporary files removed, unreadable run rows set aside
        for run_id in foreign:
            store.remove_run(folder, run_id)
        if foreign:
            outcome.notes.append(f"removed {len(foreign)} runs of the previous grid (--force)")
        store.write_grid(folder, grid.to_yaml())
        stored = store.stored_runs(folder)
        pending = [spec for spec in specs if force or stored.get(spec.run_id) != "ok"]
        outcome.skipped = len(specs) - len(pending)
        for spec in pending:
            if spec.run_id in stored:
                store.remove_run(folder, spec.run_id)
        store_result = functools.partial(_store, folder, outcome=outcome, progress=progress)
        # The workers are forked before the progress bar starts its refresh thread.
        pool = _start_pool(pending, workers) if workers > 1 and len(pending) > 1 else None
        progress.start(len(pending), outcome.skipped)
        try:
            if pool is None:
                for spec in pending:
                    store_result(spec, _execute(spec))
            else:
                _collect(*pool, store_result, outcome)
        finally:
            progress.stop()
    return outcome


def check_folder(grid: Grid, specs: list[RunSpec], folder: Path, *, force: bool) -> set[str]:
    """The run ids stored in `folder` that do not belong to `grid` (empty unless force: else refused)."""
    if folder.exists() and not folder.is_dir():
        raise ResultsError("the results folder is a file, not a folder", source=folder)
    stored_grid = store.read_grid(folder)
    if stored_grid is None:
        if (folder / store.RUNS_DIR).is_dir() and not force:
            raise ResultsError("the folder holds runs but no grid.yaml; use another --out, or --force", source=folder)
        if not (folder / store.RUNS_DIR).is_dir():
            return set()
    wanted = {spec.run_id for spec in specs}
    foreign = (set(store.stored_runs(folder)) | store.stored_generation_ids(folder)) - wanted
    same_name = stored_grid is not None and stored_grid.get("name") == grid.name
    if force or not foreign:  # the same grid, or one that extends it (more seeds, algorithms, maps)
        return foreign
    stale = store.version_changes(folder, foreign, {spec.algorithm: spec.algorithm_version for spec in specs})
    if same_name and stale:
        reason = f"{len(foreign)} stored runs were made by other versions ({stale})"
    elif same_name:
        reason = f"{len(foreign)} stored runs are not in this grid"
    else:
        reason = f"it holds the grid {stored_grid.get('name')!r}"
    raise ResultsError(
        f"the folder holds another grid ({reason}); use another --out, or --force to replace its runs", source=folder
    )


def _execute(spec: RunSpec) -> tuple[dict[str, Any], store.EncodedRun]:
    """run_one, then the Parquet encoding, both in the worker: the parent only writes bytes to disk."""
    result = run_one(spec)
    return result.run, store.encode_run(result.run, result.generations)


def _execute_batch(specs: list[RunSpec]) -> list[tuple[dict[str, Any], store.EncodedRun]]:
    return [_execute(spec) for spec in specs]


def _store(
    folder: Path,
    spec: RunSpec,
    executed: tuple[dict[str, Any], store.EncodedRun],
    *,
    outcome: GridOutcome,
    progress: Progress,
) -> None:
    run, encoded = executed
    store.write_run(folder, encoded)
    if run["status"] == "ok":
        outcome.ok += 1
    else:
        outcome.failed.append(spec)
    progress.advance(spec, run)


StoreResult = Callable[[RunSpec, tuple[dict[str, Any], store.EncodedRun]], None]
Batches = dict[Future, list[RunSpec]]


def _start_pool(pending: list[RunSpec], workers: int) -> tuple[ProcessPoolExecutor, Batches]:
    """The pool, its workers started, with every batch of `pending` submitted."""
    context = pool_context()
    keys = _problem_keys(pending)
    forked = context.get_start_method() == "fork"
    if forked:  # the workers inherit the loaded problems and compiled kernels: nothing to load, nothing to import
        for key in keys:
            _prepare(key)
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(pending)),
        mp_context=context,
        initializer=_init_worker,
        initargs=(import_plugins(), os.getpid() if forked else None),
    )
    try:
        if not forked:  # one (map, problem) pair per worker first: fields are loaded once each, in parallel
            list(pool.map(_prepare, keys))
        return pool, {pool.submit(_execute_batch, batch): batch for batch in batches(pending, workers)}
    except BaseException:
        _stop_workers(pool)
        raise


MAX_BATCH = 8


def batches(specs: list[RunSpec], workers: int) -> list[list[RunSpec]]:
    """Consecutive specs (so a batch shares its problem), in batches that shrink towards the end.

    A task costs the pool 0.1-0.2 ms (pickling, two queues, a wake-up of the parent), about 1% of a paper
    run; a batch of up to MAX_BATCH runs shares it. The batches shrink as the grid nears its end (a quarter
    of each worker's share of what remains), so that no worker waits long for another's last batch.
    """
    result, start = [], 0
    while start < len(specs):
        size = max(1, min(MAX_BATCH, (len(specs) - start) // (4 * workers)))
        result.append(specs[start : start + size])
        start += size
    return result


def _collect(pool: ProcessPoolExecutor, futures: Batches, on_result: StoreResult, outcome: GridOutcome) -> None:
    try:
        for future in as_completed(futures):
            batch = futures[future]
            try:
                results = future.result()
            except Exception as error:  # the worker died (killed, out of memory): not the runs' fault
                outcome.lost.extend(batch)
                outcome.lost_reason = f"{type(error).__name__}: {error}"
                continue
            for spec, executed in zip(batch, results, strict=True):
                on_result(spec, executed)
    except BaseException:  # Ctrl-C or a failed write: stop now; what is stored stays, the rest reruns
        _stop_workers(pool)
        raise
    pool.shutdown(wait=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    # Without this, shutdown would wait for the runs in flight, and the interpreter's exit handler too.
    processes = list(getattr(pool, "_processes", {}).values())  # no public API before Python 3.14
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=5)


def pool_context() -> multiprocessing.context.BaseContext:
    """ "fork" on Linux when this process runs no other thread; else forkserver, else spawn."""
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(["slambench.runner", "slambench.algorithms"])
        return context
    return multiprocessing.get_context("spawn")


def _init_worker(plugins: list[str], parent: int | None) -> None:
    import importlib
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops the workers
    _exit_with_parent(parent)
    for name in plugins:  # already imported in a forked worker; imported here when spawned
        importlib.import_module(name)


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _exit_with_parent(parent: int | None) -> None:
    """Have the kernel terminate this worker when its parent dies (Linux).

    A parent killed by SIGKILL or the out-of-memory killer cannot stop its workers, and they would not notice:
    they inherited both ends of the pool's pipes, so they block forever on a full result pipe or an empty task
    queue, orphans holding memory. `parent` is the forking process's pid, to catch a parent that died before
    this call (then the worker is already an orphan).
    """
    import signal

    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if parent is not None and os.getppid() != parent:
        os._exit(1)


def _problem_keys(specs: Iterable[RunSpec]) -> list[tuple[str, str, str, str]]:
    keys = {(canonical_json(spec.map_entry), spec.problem, spec.objective, spec.base_dir): None for spec in specs}
    return list(keys)


def _prepare(key: tuple[str, str, str, str]) -> None:
    """Load a problem into this process's cache and run its objectives once (numba loads its kernels)."""
    import json

    from slambench.problem import load_problem

    entry, kind, objective, base_dir = key
    with contextlib.suppress(Exception):  # the runs of this pair will then fail with the message, as data
        problem = load_problem(json.loads(entry), kind, objective=objective, base_dir=base_dir)
        problem.error(problem.truth)
        problem.exact_error(problem.truth)
