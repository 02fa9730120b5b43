"""One run: `run_one(spec)` computes it (pure: no disk, no terminal), `execute(spec)` also encodes it for storing.

A run's time limit (the grid's `timeout_s`, counted from the start of the search, like elapsed_s):
- everywhere, a cooperative deadline checked after every generation: a run whose search has taken longer
  becomes a failed row "timed out after N s", whatever executes it (this process, a pool worker, a Dask
  worker thread);
- in addition, in the main thread of a process (the local pool's workers, `--workers 1`) on a system with
  SIGALRM, a hard stop: an alarm at the deadline interrupts a single step that never returns. Python runs
  signal handlers between bytecodes, so a step inside compiled code (numpy, numba) is stopped when that
  call returns. Dask runs tasks in worker threads, which cannot take signals: there the limit is the
  cooperative one only, so a step that never returns keeps its worker thread.

Time as a budget (the grid's `time_budget_s`) is another thing: CPU seconds of the search (engine.cpu_time
says which clock, per executor), checked by the loop after every generation; a run that reaches it is ok and
stops there. A run's `cpu_s` counts its steps only and `setup_s` its algorithm's setup(), apart. Where a time
budget stops a run depends on the machine, so such runs are reproducible only as far as they went: their
generations are a prefix of the same run without it.
"""

from __future__ import annotations

import contextlib
import math
import signal
import threading
import time
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

import numpy as np

from slambench.engine.cpu_time import SearchClock
from slambench.engine.grid import RunSpec
from slambench.engine.identity import canonical_json
from slambench.engine.loop import RunEnd, iterate
from slambench.engine.problems import SEQUENCE_KINDS
from slambench.engine.run_rows import (
    Generation,
    RunResult,
    RunTimedOut,
    failed_result,
    prior_columns,
    run_generations,
    run_row,
)
from slambench.geometry import pose_errors
from slambench.store import encoding
from slambench.store.cache import MemoryCache
from slambench.store.hitting import target_columns
from slambench.store.targets import PoseTarget

if TYPE_CHECKING:
    from slambench.answers.optimum import Optimum

Executed = tuple[dict[str, Any], encoding.EncodedRun]  # a run row, and the row and generations encoded as Parquet


def execute(spec: RunSpec) -> Executed:
    """run_one, then the Parquet encoding, both where the run executes: the writer only writes bytes to disk."""
    result = run_one(spec)
    return result.run, encoding.encode_run(result.run, result.generations)


def execute_batch(specs: list[RunSpec]) -> list[Executed]:
    return [execute(spec) for spec in specs]


def run_one(spec: RunSpec) -> RunResult:
    """Execute one run. Never raises for a failure of the run itself: that becomes a `failed` row."""
    if spec.problem in SEQUENCE_KINDS:
        from slambench.engine.sequence_run import run_sequence

        return run_sequence(spec)
    from slambench.algorithms.base import create
    from slambench.search.problem import load_problem

    started = time.perf_counter()
    clock = SearchClock()
    end = RunEnd()
    rows: list[Generation] = []
    optimum: Optimum | None = None
    try:
        problem = load_problem(
            spec.map_entry, spec.problem, objective=spec.objective, base_dir=spec.base_dir, kernel=spec.kernel
        )
        algorithm = create(spec.algorithm, spec.params)
        optimum = _certified_optimum(problem, _problem_key(spec)) if spec.optimum else None
        _warm_up(problem, _problem_key(spec))
        started = time.perf_counter()  # elapsed_s counts the search, not loading the (cached) problem or E*
        with _hard_stop(spec.timeout_s):
            steps = iterate(
                algorithm,
                problem,
                spec.rng(),
                population=spec.population,
                generations=spec.generations,
                budget=spec.budget,
                time_budget_s=spec.time_budget_s,
                clock=clock,
                end=end,
            )
            counted = type(algorithm).counts_evaluations
            for generation, report in enumerate(steps, start=1):
                pose = np.asarray(report.best_so_far_pose, dtype=float)
                translation, rotation = pose_errors(pose, problem.truth)
                elapsed = time.perf_counter() - started
                rows.append(
                    Generation(
                        generation,
                        int(report.evaluations) if counted else None,
                        float(report.best_error),
                        float(report.best_so_far_error),
                        float(report.mean_error),
                        float(translation),
                        float(rotation),
                        elapsed,
                        clock.search_s,
                        float(pose[0]),
                        float(pose[1]),
                        float(pose[2]),
                    )
                )
                if spec.timeout_s is not None and elapsed > spec.timeout_s:
                    raise RunTimedOut(spec.timeout_s)
        outcome = _ok_outcome(spec, problem, rows, optimum) | {"setup_s": clock.setup_s, "stop": end.reason}
        outcome |= _truth_offset(spec) | prior_columns(problem.prior, problem.truth)
        return RunResult(run=run_row(spec, outcome), generations=run_generations(spec, rows))
    except RunTimedOut as error:  # its generations so far are kept, and the targets they reached
        known = None if optimum is None else optimum.error
        return failed_result(spec, str(error), time.perf_counter() - started, clock, "timeout", rows, known)
    except Exception as error:  # a failure is data: the grid goes on
        return failed_result(spec, f"{type(error).__name__}: {error}", time.perf_counter() - started, clock)


_ProblemKey = tuple[str, str, str, str, str]


def _problem_key(spec: RunSpec) -> _ProblemKey:
    """What identifies a run's problem in this process (load_problem's cache key)."""
    return (
        canonical_json(spec.map_entry),
        spec.problem,
        spec.objective,
        spec.base_dir,
        canonical_json(spec.kernel.spec()),
    )


# Per process, by problem (or instance): small values, so the sizes only bound a process that sees thousands of
# problems; an evicted E* or offset is read again from its disk cache, the same numbers.
_WARM: MemoryCache[bool] = MemoryCache(4096, "warmed-up problems")
_OPTIMA: MemoryCache[Optimum] = MemoryCache(4096, "certified optima")
_TRUTH_OFFSETS: MemoryCache[tuple[float, float]] = MemoryCache(4096, "truth offsets")


def _warm_up(problem: Any, key: _ProblemKey) -> None:
    """Evaluate the problem's objectives and ICP's nearest-neighbour pass once per process before the clocks
    start (the pool's `prepare` does the first for its workers): numba loads (or compiles) its kernels on first
    use, and the exact objective loads the map's cached grids on its first nearest-neighbour pass. Seconds spent
    once per process, like loading the problem, neither the method's setup nor its search; without this they
    would be charged to the first run of each process (`--workers 1`, Dask): 2 to 3 s of CPU in one ICP step. The
    computation is unchanged (the objectives hold no state a run sees)."""
    if key not in _WARM:
        problem.fresh().error(problem.truth[None, :])
        problem.exact_error(problem.truth[None, :])
        problem.exact.nearest(problem.scan_points)
        _WARM.put(key, True)


def _certified_optimum(problem: Any, key: _ProblemKey) -> Optimum:
    """E* of the run's problem: solved once per (instance, problem, kernel) into the disk cache, and kept in this
    process, so that a run pays neither a solve nor the content hash of the map the disk cache is keyed by."""
    from slambench.answers.optimum import certified_optimum

    return _OPTIMA.get_or_build(key, lambda: certified_optimum(problem))


def _truth_offset(spec: RunSpec) -> dict[str, float]:
    """truth_offset_m/_rad: the instance's reference pose against its log's pose (answers.truth), 0 where the truth
    is not a log's; checked once per instance in this process (and cached on disk by content)."""
    from slambench.maps import parse_entry

    if parse_entry(spec.map_entry).truth_mode is None:
        return {"truth_offset_m": 0.0, "truth_offset_rad": 0.0}
    from slambench.answers.truth import check_instance

    def offsets() -> tuple[float, float]:
        check = check_instance(spec.map_entry, spec.base_dir)
        return check.offset_m, check.offset_rad

    offset_m, offset_rad = _TRUTH_OFFSETS.get_or_build((canonical_json(spec.map_entry), spec.base_dir), offsets)
    return {"truth_offset_m": offset_m, "truth_offset_rad": offset_rad}


def _ok_outcome(spec: RunSpec, problem: Any, rows: list[Generation], optimum: Optimum | None) -> dict[str, Any]:
    last = rows[-1]
    pose = np.array([last.best_x, last.best_y, last.best_alpha])
    rotation_threshold = math.radians(spec.success.rotation_deg)
    success = bool(
        last.translation_error_m <= spec.success.translation_m and last.rotation_error_rad <= rotation_threshold
    )
    exact_best_error = float(problem.exact_error(pose)[0])
    known = {}
    if optimum is not None:
        from slambench.answers.outcomes import outcome_columns

        known = outcome_columns(
            optimum,
            problem.truth,
            last.translation_error_m,
            last.rotation_error_rad,
            exact_best_error,
            spec.success.translation_m,
            rotation_threshold,
        )
    success_target = PoseTarget(spec.success.translation_m, spec.success.rotation_deg)
    return {
        **known,
        **target_columns(rows, success_target, known.get("optimum_error")),
        "status": "ok",
        "message": "",
        "generations_run": len(rows),
        "best_error": last.best_so_far_error,
        "exact_best_error": exact_best_error,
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
        "cpu_s": last.cpu_s,
    }


def failed_run(spec: RunSpec, message: str) -> Executed:
    """The encoded failed row of a run that could not even start (its plugins would not import)."""
    result = failed_result(spec, message, 0.0, SearchClock())
    return result.run, encoding.encode_run(result.run, result.generations)


@contextlib.contextmanager
def _hard_stop(timeout_s: float | None) -> Iterator[None]:
    """Raise RunTimedOut in this thread at the deadline (main thread with SIGALRM only; else nothing)."""
    in_main_thread = threading.current_thread() is threading.main_thread()
    if timeout_s is None or not hasattr(signal, "setitimer") or not in_main_thread:
        yield
        return
    armed = True

    def alarm(signum: int, frame: Any) -> None:
        if armed:  # an alarm delivered while disarming is ignored
            raise RunTimedOut(timeout_s)

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, timeout_s)
    try:
        yield
    finally:
        armed = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
