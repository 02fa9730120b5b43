"""The local process pool: the default executor of `slambench run` (see slambench.engine.executors for the contract).

On Linux the workers are forked (when this process runs no other thread) after the parent has loaded the
grid's problems and run their objectives once: they inherit the modules, the distance fields and the
compiled kernels, and start working at once. They do not inherit the folder's lock (store.FolderLock closes
it in forked children), and the kernel stops them when the parent dies (PR_SET_PDEATHSIG). Elsewhere, or with
other threads running, "forkserver" or "spawn" start clean workers that import the plugins themselves.

Preparing the problems scales with the grid: up to PRELOAD_KEYS (map entry, problem) pairs are loaded in the
parent before forking; beyond that (suites of many instances), the parent loads only the first, and the
workers prepare the other map entries in parallel, one entry per task, before the runs start: each map and
distance field is built once, by one worker, into the disk cache, from which the runs then load it. The
certified optima of the problems (the grid's `optimum:`) are then solved the same way, one problem per task.
"""

from __future__ import annotations

import contextlib
import ctypes
import json
import multiprocessing
import os
import sys
import threading
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any

from slambench.engine.executors.base import Executor
from slambench.engine.grid import RunSpec
from slambench.engine.identity import canonical_json
from slambench.engine.one_run import Executed, execute, execute_batch
from slambench.engine.plugins import import_plugins

MAX_BATCH = 8
# load_problem's in-memory caches keep 16 map entries and 32 problems: preloading more in the parent would
# load problems only to drop them again, serially.
PRELOAD_KEYS = 16

ProblemKey = tuple[str, str, str, str]  # (map entry as JSON, problem, objective, base_dir)


class LocalPool(Executor):
    """Runs in a pool of `workers` local processes, in batches of consecutive runs (see `batches`)."""

    def __init__(self, workers: int) -> None:
        super().__init__()
        self.workers = workers
        self.pool: ProcessPoolExecutor | None = None
        self.futures: dict[Future, list[RunSpec]] = {}

    def submit(self, pending: list[RunSpec]) -> None:
        super().submit(pending)
        if len(pending) < 2:
            return  # one run: in this process, without starting workers
        context = pool_context()
        keys = problem_keys(pending)
        forked = context.get_start_method() == "fork"
        preloaded = (keys if len(keys) <= PRELOAD_KEYS else keys[:1]) if forked else []
        for key in preloaded:  # forked workers inherit the loaded problems and compiled kernels
            prepare(key)
        self.pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(pending)),
            mp_context=context,
            initializer=_init_worker,
            initargs=(import_plugins(), os.getpid() if forked else None),
        )
        # One map entry per task: its map and distance field, what takes time, are built once, the entries in
        # parallel (a task per (map, problem) pair would have a map's two problems wait for the same field).
        list(self.pool.map(prepare, one_per_entry(keys[len(preloaded) :])))
        # The certified optima next, one (instance, problem) per task: each is solved once, in parallel, into the
        # disk cache that the runs read (a run would otherwise wait for another worker's solve of its problem).
        list(self.pool.map(prepare_optimum, problem_keys(spec for spec in pending if spec.optimum)))
        self.futures = {self.pool.submit(execute_batch, batch): batch for batch in batches(pending, self.workers)}

    def completed(self) -> Iterator[tuple[RunSpec, Executed]]:
        if self.pool is None:
            for spec in self.pending:
                yield spec, execute(spec)
            return
        for future in as_completed(self.futures):
            batch = self.futures[future]
            try:
                results = future.result()
            except Exception as error:  # the worker died (killed, out of memory): not the runs' fault
                self.lost.extend(batch)
                self.lost_reason = f"{type(error).__name__}: {error}"
                continue
            yield from zip(batch, results, strict=True)

    def __exit__(self, exc_type: Any, *exc_info: Any) -> None:
        if self.pool is None:
            return
        if exc_type is None:
            self.pool.shutdown(wait=True)
        else:  # Ctrl-C or a failed write: stop now; what is stored stays, the rest reruns
            _stop_workers(self.pool)


def batches(specs: list[RunSpec], workers: int, max_batch: int = MAX_BATCH) -> list[list[RunSpec]]:
    """Consecutive specs (so a batch shares its problem), in batches that shrink towards the end.

    A task costs the pool 0.1-0.2 ms (pickling, two queues, a wake-up of the parent), about 1% of a paper
    run; a batch of up to `max_batch` runs shares it. The batches shrink as the grid nears its end (a quarter
    of each worker's share of what remains), so that no worker waits long for another's last batch.
    """
    result, start = [], 0
    while start < len(specs):
        size = max(1, min(max_batch, (len(specs) - start) // (4 * workers)))
        result.append(specs[start : start + size])
        start += size
    return result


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
        context.set_forkserver_preload(["slambench.engine.one_run", "slambench.algorithms"])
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


def problem_keys(specs: Iterable[RunSpec]) -> list[ProblemKey]:
    """The distinct (map entry, problem, objective, base_dir) of `specs`, in their order."""
    keys = {(canonical_json(spec.map_entry), spec.problem, spec.objective, spec.base_dir): None for spec in specs}
    return list(keys)


def one_per_entry(keys: list[ProblemKey]) -> list[ProblemKey]:
    """The first key of each (map entry, objective, base_dir): the problems of an entry share its objectives."""
    first: dict[tuple[str, str, str], ProblemKey] = {}
    for key in keys:
        entry, _, objective, base_dir = key
        first.setdefault((entry, objective, base_dir), key)
    return list(first.values())


def prepare_optimum(key: ProblemKey) -> None:
    """Solve (or find in the disk cache) the certified optimum of a problem, for its runs to read."""
    from slambench.answers.optimum import certified_optimum
    from slambench.search.problem import load_problem

    entry, kind, objective, base_dir = key
    with contextlib.suppress(Exception):  # the runs of this pair will then fail with the message, as data
        certified_optimum(load_problem(json.loads(entry), kind, objective=objective, base_dir=base_dir))


def prepare(key: ProblemKey) -> None:
    """Load a problem into this process's cache and run its objectives once (numba loads its kernels)."""
    from slambench.search.problem import load_problem

    entry, kind, objective, base_dir = key
    with contextlib.suppress(Exception):  # the runs of this pair will then fail with the message, as data
        problem = load_problem(json.loads(entry), kind, objective=objective, base_dir=base_dir)
        problem.error(problem.truth)
        problem.exact_error(problem.truth)
