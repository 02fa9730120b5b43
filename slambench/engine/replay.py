"""Replaying a stored sequential run, for figures of what the method held at its last scan (its particles, its
global candidates), which the results do not store.

`replay(spec)` reruns the run of a RunSpec exactly as engine.sequence_run does (the window's problem, the method
created from the spec's parameters, `reset(world, box, spec.rng())`, `update(scan, odometry delta)` for every scan
in order) and returns the estimate after each scan and `algorithm.candidates()` after the last one. The run's
Generator is the spec's, so a method whose budgets are in evaluations replays the stored run bit for bit; a method
limited by CPU seconds per scan (`*_time_s`) does not (its steps depend on the machine's speed at the time), and
`Replay.estimates` lets a caller tell (compare it with the stored generation rows). No timeout applies and nothing
is written.

`folder_specs(folder)` expands a results folder's stored grid into its RunSpecs by run id (as `slambench status`
reads it), so a run row's id finds the spec that made it; `replay_candidates(folder)` is what `slambench plot
--kind tracks` hands to the report layer (which may not import the engine): run id -> Replay, or None.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slambench.engine.grid import RunSpec
from slambench.engine.problems import SEQUENCE_KINDS
from slambench.errors import ResultsError, SlambenchError
from slambench.store.folder import ResultsFolder


@dataclass(frozen=True)
class Replay:
    """A replayed sequential run: the estimate after each scan (n, 3) and the candidates after the last (c, 3),
    None when the method names none."""

    estimates: np.ndarray
    candidates: np.ndarray | None


def replay(spec: RunSpec) -> Replay:
    """Rerun the sequential run of `spec` (see the module docstring); its exceptions propagate."""
    from slambench.algorithms.base import create
    from slambench.search.sequence import load_sequence_problem

    if spec.problem not in SEQUENCE_KINDS:
        raise SlambenchError(f"run {spec.run_id} is of the single-scan problem {spec.problem!r}: nothing to replay")
    problem = load_sequence_problem(
        spec.map_entry, spec.problem, objective=spec.objective, base_dir=spec.base_dir, kernel=spec.kernel
    )
    algorithm = create(spec.algorithm, spec.params)
    estimates = np.empty((len(problem.scans), 3))
    # the run's own warnings (an optimiser's) were the run's to give: a replay for a figure stays quiet
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            algorithm.reset(problem.world, problem.prior, spec.rng())
            for index, scan in enumerate(problem.scans):
                estimates[index] = np.asarray(algorithm.update(scan, problem.odometry_delta(index)), dtype=float)
            candidates = algorithm.candidates()
        finally:
            algorithm.close()
    if candidates is not None:
        candidates = np.atleast_2d(np.asarray(candidates, dtype=float)).copy()
    return Replay(estimates=estimates, candidates=candidates)


def final_candidates(spec: RunSpec) -> np.ndarray | None:
    """`algorithm.candidates()` after the last update of the replayed run of `spec` (c, 3), or None."""
    return replay(spec).candidates


def folder_specs(folder: Path) -> dict[str, RunSpec]:
    """The RunSpecs of the folder's stored grid by run id; ResultsError (one line) when it has no grid or the grid
    cannot be expanded here (a map source missing, an algorithm not registered)."""
    from pydantic import ValidationError

    from slambench.engine.grid import Grid
    from slambench.engine.identity import expand
    from slambench.engine.plugins import import_plugins

    folder = Path(folder)
    grid = ResultsFolder(folder).read_grid()
    if grid is None:
        raise ResultsError("no grid.yaml: not a slambench results folder", source=folder)
    data = dict(grid)
    if data.get("budget") is not None:
        data.pop("generations", None)  # grid.yaml holds both; the model derives one from the other
    try:
        import_plugins()
        specs = expand(Grid.model_validate(data))
    except ValidationError as error:
        reason = " ".join(str(error).split())[:200]
        raise ResultsError(f"the stored grid does not load here ({reason})", source=folder) from None
    return {spec.run_id: spec for spec in specs}


def replay_candidates(folder: Path, *, log: Callable[[str], None] | None = None) -> Callable[[str], Replay | None]:
    """run id -> the Replay of that stored run (None when the stored grid has no such run, or the replay fails:
    a figure then goes without candidates, and `log` hears why; it hears of each replay too). The grid is expanded
    once, at the first call."""
    specs: dict[str, RunSpec] | None = None

    def candidates_of(run_id: str) -> Replay | None:
        nonlocal specs
        if specs is None:
            try:
                specs = folder_specs(folder)
            except (SlambenchError, OSError) as error:  # figures without candidates, told once
                specs = {}
                if log is not None:
                    log(f"no replays: the stored grid does not expand here ({' '.join(str(error).split())})")
                return None
        spec = specs.get(run_id)
        if spec is None:
            if specs and log is not None:
                log(f"run {run_id} is not in the stored grid as this slambench expands it: drawn without a replay")
            return None
        if log is not None:
            log(f"replaying {spec.cell} for its candidates at the last scan")
        try:
            return replay(spec)
        except Exception as error:  # noqa: BLE001 - a figure without candidates beats no figure
            if log is not None:
                log(f"replay of {spec.cell} failed ({type(error).__name__}: {error}): drawn without candidates")
            return None

    return candidates_of
