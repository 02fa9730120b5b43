"""Which parameters matter: fANOVA importances over the completed trials, and a sweep of the two most important.

`importances.csv` (parameter, importance): Optuna's FanovaImportanceEvaluator (Hutter et al.'s functional ANOVA
on a random forest fitted to the trials' scores; seeded), the share of the score's variance each parameter
explains alone. With one parameter it explains everything; with fewer than two completed trials, or every
completed trial scored the same (no variance to explain: fANOVA's forest is undefined there), nothing is known
and the file is not written.

`space.csv` (parameter, kind, low, high, log, default, tuned): the space searched, for the figure.

`sweep.csv` (parameter, value, successes, runs, success_rate, score): each of the two most important parameters
alone moved over `sweep_points` values of its range (log-spaced for a log range, every choice for a choice), the
others at their tuned values, each point run on every training instance (no pruning) in its own trial folder. The
figure (`slambench plot OUT/LABEL --kind sensitivity`, report.sensitivity) draws both.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from slambench.algorithms.base import validate_params
from slambench.algorithms.space import Choice, NumberRange, default_params
from slambench.errors import SlambenchError
from slambench.report.sensitivity import IMPORTANCES_FILE, SPACE_FILE, SWEEP_FILE
from slambench.store.atomic import write_text_atomically
from slambench.tuning.study import MethodTuning, TuningOutcome

SWEPT_PARAMETERS = 2


def importances(tuning: MethodTuning, study) -> pd.DataFrame | None:
    import optuna
    from optuna.importance import FanovaImportanceEvaluator, get_param_importances

    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if len(complete) < 2 or len({trial.value for trial in complete}) < 2:
        return None
    if len(tuning.space) == 1:
        found = {next(iter(tuning.space)): 1.0}
    else:
        found = get_param_importances(study, evaluator=FanovaImportanceEvaluator(seed=0), normalize=True)
    table = pd.DataFrame({"parameter": list(found), "importance": [float(value) for value in found.values()]})
    table = table.sort_values("importance", ascending=False, kind="stable")
    write_text_atomically(tuning.folder / IMPORTANCES_FILE, table.to_csv(index=False))
    return table


def sweep_values(dimension: NumberRange | Choice, points: int) -> list:
    if isinstance(dimension, Choice):
        return list(dimension.values)
    ends = (np.log(dimension.low), np.log(dimension.high)) if dimension.log else (dimension.low, dimension.high)
    values = np.linspace(*ends, points)
    values = np.exp(values) if dimension.log else values
    if dimension.integer:
        return sorted({int(round(value)) for value in values})
    return [float(value) for value in values]


def sweep(tuning: MethodTuning, outcome: TuningOutcome, ranked: pd.DataFrame, points: int) -> pd.DataFrame | None:
    """Run the sweep of the two most important parameters around the tuned values (module docstring)."""
    if points < 1 or ranked is None or ranked.empty:
        return None
    defaults = {name: value for name, value in default_params(tuning.cls, tuning.space).items() if value is not None}
    centre = defaults | outcome.tuned_params  # the tuned entry's values (a default that follows from the problem: left)
    rows = []
    for name in ranked["parameter"].head(SWEPT_PARAMETERS):
        for value in sweep_values(tuning.space[name], points):
            tuned = {**centre, name: value}
            try:
                validate_params(tuning.cls, tuning.params_of(tuned))
            except SlambenchError as error:  # a point the method's model refuses with the tuned others
                tuning.log(f"{tuning.label} sweep {name}={value!r}: refused ({error.message})")
                continue
            verdict = tuning.evaluate(tuned)
            rows.append(
                {"parameter": name, "value": value, "successes": verdict.successes, "runs": verdict.runs,
                 "success_rate": verdict.success_rate, "score": verdict.score}
            )  # fmt: skip
            tuning.log(f"{tuning.label} sweep {name}={value!r}: {verdict.describe()}")
    table = pd.DataFrame(rows)
    write_text_atomically(tuning.folder / SWEEP_FILE, table.to_csv(index=False))
    return table


def write_space(tuning: MethodTuning, outcome: TuningOutcome) -> pd.DataFrame:
    defaults = default_params(tuning.cls, tuning.space)
    rows = []
    for name, dimension in tuning.space.items():
        number = isinstance(dimension, NumberRange)
        rows.append(
            {"parameter": name, "kind": ("int" if dimension.integer else "float") if number else "choice",
             "low": dimension.low if number else None, "high": dimension.high if number else None,
             "log": dimension.log if number else False, "default": defaults[name],
             "tuned": outcome.tuned_params.get(name, defaults[name])}
        )  # fmt: skip
    table = pd.DataFrame(rows)
    write_text_atomically(tuning.folder / SPACE_FILE, table.to_csv(index=False))
    return table
