"""One sequential run: a method fed a window's scans and odometry, each update stored as a generation row.

The method is reset on the window's map with the problem's box (tracking: the local box around the first scan's
truth; kidnapped: the map's extent) and updated with every scan in time order. Row i is the estimate after scan i:
its E under the exact objective on scan i (best_error, best_so_far_error and mean_error alike: a tracker has one
estimate, not a population), its error against scan i's truth, the evaluations and CPU seconds spent so far. The run
row carries the estimate at the last scan and the tracking figures of answers.trajectory under the grid's success
thresholds; `success` is theirs (localised at the end and over the last 2 m). A grid's `timeout_s` applies as for
single-scan runs (cooperatively, after each update); there is no evaluation or time budget per run: a sequential
method's budgets are per scan, its own parameters.
"""

from __future__ import annotations

import math
import time

import numpy as np

from slambench.engine.cpu_time import SearchClock
from slambench.engine.grid import RunSpec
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
from slambench.store.hitting import no_target_columns
from slambench.store.targets import PoseTarget


def run_sequence(spec: RunSpec) -> RunResult:
    """Execute one sequential run; a failure of the run becomes a `failed` row, as in one_run.run_one."""
    from slambench.algorithms.base import create
    from slambench.search.sequence import load_sequence_problem

    started = time.perf_counter()
    clock = SearchClock()
    rows: list[Generation] = []
    try:
        problem = load_sequence_problem(
            spec.map_entry, spec.problem, objective=spec.objective, base_dir=spec.base_dir, kernel=spec.kernel
        )
        algorithm = create(spec.algorithm, spec.params)
        world = problem.world
        started = time.perf_counter()
        try:
            with clock.setup(algorithm):
                algorithm.reset(world, problem.prior, spec.rng())
            for index, scan in enumerate(problem.scans):
                with clock.step(algorithm):
                    estimate = algorithm.update(scan, problem.odometry_delta(index))
                rows.append(_row(index, np.asarray(estimate, dtype=float), problem, scan, world, clock, started))
                if spec.timeout_s is not None and rows[-1].elapsed_s > spec.timeout_s:
                    raise RunTimedOut(spec.timeout_s)
        finally:
            algorithm.close()
        outcome = _outcome(spec, problem, rows) | {"setup_s": clock.setup_s, "stop": "finished"}
        outcome |= _first_scan_truth_offset(spec) | prior_columns(problem.prior, problem.truth[0])
        return RunResult(run=run_row(spec, outcome), generations=run_generations(spec, rows))
    except RunTimedOut as error:
        return failed_result(spec, str(error), time.perf_counter() - started, clock, stop="timeout")
    except Exception as error:  # a failure is data: the grid goes on
        return failed_result(spec, f"{type(error).__name__}: {error}", time.perf_counter() - started, clock)


def _row(index: int, estimate: np.ndarray, problem, scan, world, clock: SearchClock, started: float) -> Generation:  # type: ignore[no-untyped-def]
    if estimate.shape != (3,):
        raise ValueError(f"update returned a pose of shape {estimate.shape}, not (3,)")
    error = float(world.exact_error(estimate, scan)[0]) if np.all(np.isfinite(estimate)) else math.inf
    translation, rotation = pose_errors(estimate, problem.truth[index])
    return Generation(
        index + 1,
        int(world.evaluations),
        error,
        error,
        error,
        float(translation),
        float(rotation),
        time.perf_counter() - started,
        clock.search_s,
        float(estimate[0]),
        float(estimate[1]),
        float(estimate[2]),
    )


def _outcome(spec: RunSpec, problem, rows: list[Generation]) -> dict:  # type: ignore[no-untyped-def]
    from slambench.answers.trajectory import tracking_figures

    estimates = np.array([[row.best_x, row.best_y, row.best_alpha] for row in rows])
    cpu = np.array([row.cpu_s for row in rows])
    figures = tracking_figures(
        problem.truth,
        estimates,
        problem.travelled(),
        cpu,
        spec.success.translation_m,
        math.radians(spec.success.rotation_deg),
    )
    last = rows[-1]
    truth_error = float(problem.world.exact_error(problem.truth[-1], problem.scans[-1])[0])
    return {
        **no_target_columns(PoseTarget(spec.success.translation_m, spec.success.rotation_deg)),
        "status": "ok",
        "message": "",
        "generations_run": len(rows),
        "best_error": last.best_error,
        "exact_best_error": last.best_error,
        "truth_error": truth_error,
        "x": last.best_x,
        "y": last.best_y,
        "alpha": last.best_alpha,
        "translation_error_m": last.translation_error_m,
        "rotation_error_rad": last.rotation_error_rad,
        "success": bool(figures.success),
        "evaluations": last.evaluations,
        "elapsed_s": last.elapsed_s,
        "cpu_s": last.cpu_s,
        "travelled_m": figures.travelled_m,
        "sequence_scans": figures.scans,
        "localised": figures.localised,
        "localise_distance_m": figures.localise_distance_m,
        "localise_scans": figures.localise_scans,
        "localise_cpu_s": figures.localise_cpu_s,
        "localised_fraction": figures.localised_fraction,
        "lost_events": figures.lost_events,
        "ate_m": figures.ate_m,
        "rpe_m": figures.rpe_m,
    }


def _first_scan_truth_offset(spec: RunSpec) -> dict[str, float]:
    """The truth check of a window is its first scan's as a single query (answers.truth), where the log's truth is
    checked; 0 otherwise."""
    from slambench.maps import parse_entry
    from slambench.maps.sequences import sequence_options

    parsed = parse_entry(spec.map_entry)
    if parsed.truth_mode is None:
        return {"truth_offset_m": 0.0, "truth_offset_rad": 0.0}
    from slambench.answers.truth import check_instance

    base, _ = sequence_options(parsed.entry)
    check = check_instance({**base, "scan": int(spec.map_entry["sequence"]), "holdout": "pass"}, spec.base_dir)
    return {"truth_offset_m": check.offset_m, "truth_offset_rad": check.offset_rad}
