"""One method tuned with Optuna on the training instances: trials, pruning by instance, resume, the tuned entry.

Folder `OUT/LABEL/`, one study per sampler seed S in `seed-S/`:
- `seed-S/study.journal`: the Optuna study (its journal storage: an append-only file, which a kill cannot leave
  half written, and which several processes may share);
- `trials/<digest>/`: one results folder per parameter set tried (the training grid with that one entry), so
  that a trial's runs are stored like any grid's, resumable, with the ids `slambench run` would give them, and a
  parameter set proposed twice (by one study or by two seeds' studies) is run once; `trials/default/` holds the
  method's defaults;
- `seed-S/trials.csv` (every trial: state, score, successes, the runs and the step it reached, its parameters)
  and `seed-S/tuned.yaml` (that study's tuned entry, ready to paste into a grid's `algorithms:`).

A trial runs the training instances a group at a time (`steps` groups in the grid's order: Optuna's steps): after
each, the score so far (tuning.verdict) is reported and the median pruner may stop the trial (after the first
group, once `startup_trials` trials are done), so that a poor parameter set does not spend the whole training set. A
parameter set the method's model refuses (de's mutation_min above mutation_max) is pruned before it runs.

Resume: a trial that was running when the process died is marked failed in the study and proposed again
first, with the same parameters, so that it continues in its folder from the runs stored there. The sampler's
later proposals after a resume may differ from an uninterrupted study's (TPE's random state is not stored);
every stored run and trial stays as it was.

A study ends after its trials, or once its trials have run `training_runs` training runs (tuning.config). The
first trial is the defaults (every point, for a finite space). A parameter whose default the method derives from
the problem (csm's sigma_m and angular step: the default None) is proposed as a choice between that derived value
(the trial parameter `NAME:derived` true) and a number of its range, so tuning can keep the derivation.

The tuned entry is the best completed trial's parameters when its score beats the defaults' on the same
training instances, else the defaults (said in `tuned.yaml`'s comment and in the outcome).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from slambench.algorithms.base import algorithm_class, validate_params
from slambench.algorithms.space import Choice, Dimension, NumberRange, default_params
from slambench.engine.grid import Grid, RunSpec
from slambench.engine.identity import canonical_json, expand
from slambench.engine.runner import run_grid
from slambench.errors import InputError, SlambenchError
from slambench.report.sensitivity import TRIALS_FILE
from slambench.store.atomic import write_text_atomically
from slambench.tuning.config import TuningPlan
from slambench.tuning.verdict import Verdict, verdict_of

STUDY_FILE = "study.journal"
SEED_DIR = "seed-{seed}"
DERIVED = ":derived"  # the trial parameter that keeps a derived default (module docstring)
TUNED_FILE = "tuned.yaml"
TRIALS_DIR = "trials"
DEFAULT_DIR = "default"
TUNED_SUFFIX = "-tuned"


@dataclass
class TuningOutcome:
    label: str
    folder: Path
    default: Verdict
    best: Verdict | None  # the best completed trial's (None: no trial completed)
    best_params: dict[str, Any]
    improved: bool
    trials: int
    pruned: int
    sampler_seed: int = 0
    training_runs: int = 0  # the training runs the study's trials ran (a pruned trial's partial runs included)
    notes: list[str] = field(default_factory=list)

    @property
    def tuned_params(self) -> dict[str, Any]:
        return self.best_params if self.improved else {}


class MethodTuning:
    """The tuning of one labelled method of a plan, in `out/<label>/` (module docstring)."""

    def __init__(
        self,
        plan: TuningPlan,
        label: str,
        out: Path,
        *,
        sampler_seed: int | None = None,
        workers: int = 2,
        scheduler: str | None = None,
        log: Callable[[str], None] = lambda line: None,
    ) -> None:
        self.plan, self.label, self.log = plan, label, log
        self.seed = plan.section.seeds[0] if sampler_seed is None else int(sampler_seed)
        self.entry = plan.entry(label)
        self.cls = algorithm_class(self.entry.name)
        self.space: dict[str, Dimension] = plan.spaces[label]
        if not self.space:
            raise InputError(
                f"{label} ({self.entry.name}) has no tunable parameters: mark some with Tune on its Params, or give"
                f" tuning.space.{label}",
                source=plan.path,
            )
        self.folder = Path(out) / label
        self.seed_folder = self.folder / SEED_DIR.format(seed=self.seed)
        defaults = default_params(self.cls, self.space)
        # Ranges whose default the method derives from the problem: proposed with a choice to keep the derivation.
        self.derived = [name for name, dimension in self.space.items()
                        if defaults.get(name) is None and isinstance(dimension, NumberRange)]  # fmt: skip
        self.workers, self.scheduler = workers, scheduler
        grid = self.grid_for({})
        self.success = grid.success
        if grid.time_budget_s is not None and grid.budget is None and grid.generations is None:
            self.in_seconds, self.scale = True, float(grid.time_budget_s)
        else:
            self.in_seconds = False
            self.scale = float(grid.budget if grid.budget is not None else grid.generations * grid.population)
        self.steps = _instance_steps(expand(grid), plan.section.steps)

    # ------------------------------------------------------------------ one parameter set on the training grid

    def params_of(self, tuned: dict[str, Any]) -> dict[str, Any]:
        return {**self.entry.params, **tuned}

    def grid_for(self, tuned: dict[str, Any]) -> Grid:
        entry = self.entry.model_copy(update={"params": self.params_of(tuned)})
        return self.plan.train.model_copy(
            update={"name": f"{self.plan.name}-{self.label}-train", "algorithms": [entry]}
        )

    def trial_folder(self, tuned: dict[str, Any]) -> Path:
        return self.folder / TRIALS_DIR / (params_digest(tuned) if tuned else DEFAULT_DIR)

    @property
    def parameter_names(self) -> list[str]:
        """A trial's parameters: the space's, and a `NAME:derived` choice for each derived default."""
        return [*self.space, *(name + DERIVED for name in self.derived)]

    def tuned_of(self, trial_params: dict[str, Any]) -> dict[str, Any]:
        """A trial's parameters as the method's: a derived default kept is left out (the method derives it)."""
        kept = {name for name in self.derived if trial_params.get(name + DERIVED)}
        return {name: value for name, value in trial_params.items()
                if name in self.space and name not in kept}  # fmt: skip

    def suggest(self, trial) -> dict[str, Any]:
        """Ask the trial for every parameter (module docstring); the method's parameters it gives."""
        params = {name: _suggest(trial, name, dimension) for name, dimension in self.space.items()}
        params |= {name + DERIVED: trial.suggest_categorical(name + DERIVED, [True, False]) for name in self.derived}
        return self.tuned_of(params)

    def evaluate(self, tuned: dict[str, Any], report: Callable[[int, Verdict], None] | None = None) -> Verdict:
        """Run `tuned` (parameters beside the entry's own) on the training instances, one step per group;
        `report(step, verdict so far)` after each may stop it (by raising)."""
        grid, folder = self.grid_for(tuned), self.trial_folder(tuned)
        seen: set[tuple[str, str]] = set()
        verdict = Verdict(0, 0, float("inf"), self.scale, self.in_seconds)
        for step, keys in enumerate(self.steps):
            outcome = run_grid(
                grid, folder, workers=self.workers, scheduler=self.scheduler, select=lambda s, k=keys: _key(s) in k
            )
            if outcome.lost:
                raise SlambenchError(f"{folder}: {len(outcome.lost)} runs did not finish ({outcome.lost_reason})")
            seen |= keys
            verdict = self._verdict(folder, seen)
            if report is not None:
                report(step, verdict)
        return verdict

    def _verdict(self, folder: Path, seen: set[tuple[str, str]]) -> Verdict:
        from slambench.analysis.load import load_results
        from slambench.analysis.targets import PoseTarget

        target = PoseTarget(self.success.translation_m, self.success.rotation_deg)
        runs = load_results(folder, generations=False, success=target).runs
        runs = runs[[(m, i) in seen for m, i in zip(runs["map"], runs["instance"], strict=True)]]
        return verdict_of(runs, target, self.scale, self.in_seconds)

    # ------------------------------------------------------------------ the study

    def tune(self, trials: int) -> TuningOutcome:
        import optuna

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        self.seed_folder.mkdir(parents=True, exist_ok=True)
        default = self.evaluate({})
        name = f"{self.label} (sampler seed {self.seed})"
        self.log(f"{name}: defaults on the training instances: {default.describe()}")
        study = self.study()
        self._requeue_interrupted(study)
        points = finite_size(self.space)
        if points is not None and points < trials:  # each point once (_first_trials): sampling it twice is waste
            self.log(f"{name}: its space has {points} points: each is one trial, {trials} asked")
            trials = points
        if not study.trials:
            for point in self._first_trials(points):
                study.enqueue_trial(point, skip_if_exists=True)
        budget = self.plan.section.training_runs
        while (done := _finished(study)) < trials and (budget is None or training_runs(study) < budget):
            trial = study.ask()
            tuned = self.suggest(trial)
            number = f"{name} trial {done + 1}/{trials}"
            try:
                validate_params(self.cls, self.params_of(tuned))
            except SlambenchError as error:
                trial.set_user_attr("refused", error.message)
                study.tell(trial, state=optuna.trial.TrialState.PRUNED)
                self.log(f"{number}: refused by the method ({error.message})")
                continue
            pruned: list[Verdict] = []

            def report(step: int, verdict: Verdict, trial=trial, pruned=pruned) -> None:
                trial.report(verdict.score, step)
                trial.set_user_attr("steps", step + 1)
                _record(trial, verdict)
                if step + 1 < len(self.steps) and trial.should_prune():
                    pruned.append(verdict)
                    raise optuna.TrialPruned()

            try:
                verdict = self.evaluate(tuned, report)
            except optuna.TrialPruned:
                study.tell(trial, state=optuna.trial.TrialState.PRUNED)
                steps = trial.user_attrs["steps"]
                self.log(f"{number}: pruned after step {steps} of {len(self.steps)} ({pruned[0].describe()})")
                continue
            study.tell(trial, verdict.score)
            self.log(f"{number}: {verdict.describe()} {json.dumps(tuned)}")
        outcome = self._outcome(study, default)
        if budget is not None and outcome.training_runs < budget:
            outcome.notes.append(
                f"{outcome.training_runs} of the {budget} training runs used: the trials or the space ended first"
            )
        self.log(f"{name}: {outcome.training_runs} training runs in {outcome.trials + outcome.pruned} trials")
        self.write_trials(study)
        self.write_tuned(outcome, self.seed_folder)
        return outcome

    def _first_trials(self, points: int | None) -> list[dict[str, Any]]:
        """What a new study tries first: every point of a finite space, in a seeded order (Optuna's GridSampler
        cannot be driven by ask and tell: it stops the study from outside an optimize loop), else the defaults,
        so that a tuned result must beat them inside the study too."""
        if points is not None:
            grid = [dict(zip(self.space, values, strict=True)) for values in
                    itertools.product(*(dimension.values for dimension in self.space.values()))]  # fmt: skip
            order = np.random.default_rng(self.seed).permutation(len(grid))
            return [grid[index] for index in order]
        defaults = {k: v for k, v in default_params(self.cls, self.space).items() if v is not None}
        return [defaults | {name + DERIVED: True for name in self.derived}]

    def study(self):
        import optuna
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend

        storage = JournalStorage(JournalFileBackend(str(self.seed_folder / STUDY_FILE)))
        section = self.plan.section
        return optuna.create_study(
            study_name=self.label,
            storage=storage,
            load_if_exists=True,
            direction="maximize",
            sampler=optuna.samplers.TPESampler(seed=self.seed, n_startup_trials=section.startup_trials),
            pruner=optuna.pruners.MedianPruner(n_startup_trials=section.startup_trials, n_warmup_steps=1),
        )

    def _requeue_interrupted(self, study) -> None:
        import optuna

        for trial in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,)):
            study.tell(trial.number, state=optuna.trial.TrialState.FAIL)
            study.enqueue_trial(trial.params)
            self.log(f"{self.label}: trial {trial.number} was interrupted: proposed again, its stored runs kept")

    def _outcome(self, study, default: Verdict) -> TuningOutcome:
        import optuna

        states = optuna.trial.TrialState
        complete = study.get_trials(deepcopy=False, states=(states.COMPLETE,))
        pruned = len(study.get_trials(deepcopy=False, states=(states.PRUNED,)))
        spent = training_runs(study)
        if not complete:
            return TuningOutcome(self.label, self.folder, default, None, {}, False, 0, pruned, self.seed, spent)
        best = max(complete, key=lambda trial: (trial.value, -trial.number))
        params = self.tuned_of(best.params)
        verdict = self._verdict(self.trial_folder(params), set().union(*self.steps))
        improved = verdict.score > default.score
        return TuningOutcome(
            self.label, self.folder, default, verdict, params, improved, len(complete), pruned, self.seed, spent
        )

    def write_trials(self, study) -> pd.DataFrame:
        rows = []
        for trial in study.get_trials(deepcopy=False):
            row = {"number": trial.number, "state": trial.state.name, "score": trial.value}
            row |= {key: trial.user_attrs.get(key) for key in ("successes", "runs", "success_rate", "ert", "steps")}
            row |= {f"param_{name}": value for name, value in trial.params.items()}
            rows.append(row)
        table = pd.DataFrame(rows)
        write_text_atomically(self.seed_folder / TRIALS_FILE, table.to_csv(index=False))
        return table

    def tuned_entry(self, outcome: TuningOutcome) -> dict[str, Any]:
        entry = {
            "name": self.entry.name,
            "label": self.label + TUNED_SUFFIX,
            "params": self.params_of(outcome.tuned_params),
        }
        for key in ("seeds", "problems"):
            if getattr(self.entry, key) is not None:
                entry[key] = getattr(self.entry, key)
        return entry

    def write_tuned(self, outcome: TuningOutcome, folder: Path, chosen_note: str = "") -> None:
        """tuned.yaml in `folder`: the tuned entry, with a comment saying how it was chosen."""
        if outcome.improved:
            why = f"best of {outcome.trials} completed trials ({outcome.pruned} pruned): {outcome.best.describe()}"
        else:
            why = f"no trial of {outcome.trials} beat the defaults: the defaults kept"
        header = (
            f"# {self.label} tuned on {sum(map(len, self.steps))} training instances of {self.plan.path.name};"
            f" defaults: {outcome.default.describe()}\n# sampler seed {outcome.sampler_seed}, {outcome.training_runs}"
            f" training runs: {why}\n" + (f"# {chosen_note}\n" if chosen_note else "")
        )
        text = header + yaml.safe_dump([self.tuned_entry(outcome)], sort_keys=False, default_flow_style=None)
        write_text_atomically(folder / TUNED_FILE, text)


def params_digest(params: dict[str, Any]) -> str:
    """A parameter set's folder name: 12 hex digits of its canonical JSON."""
    return hashlib.sha256(canonical_json(params).encode()).hexdigest()[:12]


def _key(spec: RunSpec) -> tuple[str, str]:
    return (spec.map_label, spec.instance)


def _instance_steps(specs: list[RunSpec], steps: int) -> list[frozenset[tuple[str, str]]]:
    """The grid's (map, instance) pairs in its run order, in `steps` consecutive groups of near-equal size (fewer
    when there are fewer instances): a trial's steps."""
    keys = list(dict.fromkeys(_key(spec) for spec in specs))
    count = min(steps, len(keys))
    bounds = [round(index * len(keys) / count) for index in range(count + 1)]
    return [frozenset(keys[start:end]) for start, end in zip(bounds, bounds[1:], strict=False)]


def training_runs(study) -> int:
    """The training runs a study's ended trials ran (a pruned trial's: the steps it reached; a refused one: 0)."""
    import optuna

    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return sum(int(trial.user_attrs.get("runs") or 0) for trial in study.get_trials(deepcopy=False, states=states))


def _finished(study) -> int:
    """Trials that ended (completed, pruned, or refused by the method's model): the --trials count."""
    import optuna

    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    return len(study.get_trials(deepcopy=False, states=states))


def finite_size(space: dict[str, Dimension]) -> int | None:
    """The number of points of a space of choices only (None for a space with a number range)."""
    if not space or not all(isinstance(dimension, Choice) for dimension in space.values()):
        return None
    return math.prod(len(dimension.values) for dimension in space.values())


def _suggest(trial, name: str, dimension: Dimension) -> Any:
    if isinstance(dimension, Choice):
        return trial.suggest_categorical(name, list(dimension.values))
    assert isinstance(dimension, NumberRange)
    if dimension.integer:
        return trial.suggest_int(name, int(dimension.low), int(dimension.high), log=dimension.log)
    return trial.suggest_float(name, dimension.low, dimension.high, log=dimension.log)


def _record(trial, verdict: Verdict) -> None:
    trial.set_user_attr("successes", verdict.successes)
    trial.set_user_attr("runs", verdict.runs)
    trial.set_user_attr("success_rate", verdict.success_rate)
    trial.set_user_attr("ert", verdict.ert if verdict.ert != float("inf") else None)
