"""Which parameters matter: fANOVA importances over the completed trials, and a sweep of the two most important.

`importances.csv` (parameter, importance, seed_spread, importance_low, importance_high, null_95, above_null):
Optuna's FanovaImportanceEvaluator (Hutter et al.'s functional ANOVA on a random forest fitted to the trials'
scores), the share of the score's variance each parameter explains alone, with its uncertainty (`importances`:
several forest seeds, a bootstrap over the trials, a shuffled-score null). With one parameter it explains
everything; with fewer than `min_trials_per_dimension` (4) completed trials per parameter, or every completed
trial scored the same (no variance to explain: fANOVA's forest is undefined there), nothing is known and the file
is not written. The sweep takes the two parameters of the averaged ranking.

`interactions.csv` (parameter_a, parameter_b, h2, null_95, above_null): where two parameters act together, which
main effects miss (csm's pyramid levels against its resolution: the search only fits the budget in some pairs of
them). For each pair of the INTERACTION_PARAMETERS most important parameters, Friedman and Popescu's H^2 (the share
of the pair's joint partial dependence that the sum of its two main effects does not explain) of a random forest
fitted to the completed trials' scores (scikit-learn's, seeded), beside the 95th percentile of the same statistic
with the scores shuffled among the trials. Written under the importances' own conditions.

`space.csv` (parameter, kind, low, high, log, default, tuned): the space searched, for the figure.

`sweep.csv` (parameter, value, successes, runs, success_rate, score): each of the two most important parameters
alone moved over `sweep_points` values of its range (log-spaced for a log range, every choice for a choice), the
others at their tuned values, each point run on every training instance (no pruning) in its own trial folder. The
figure (`slambench plot OUT/LABEL --kind sensitivity`, report.sensitivity) draws both.
"""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from slambench.algorithms.base import validate_params
from slambench.algorithms.space import Choice, NumberRange, default_params
from slambench.errors import SlambenchError
from slambench.report.sensitivity import IMPORTANCES_FILE, INTERACTIONS_FILE, SPACE_FILE, SWEEP_FILE
from slambench.store.atomic import write_text_atomically
from slambench.tuning.study import MethodTuning, TuningOutcome

SWEPT_PARAMETERS = 2


INTERACTION_PARAMETERS = 3  # the pairs among this many most important parameters
FOREST_SEEDS = 5  # fANOVA's forest differs with its seed: the importance is the mean over these
BOOTSTRAPS = 20  # resamples of the completed trials: the importance's interval
NULL_SHUFFLES = 20  # the scores shuffled among the trials: what importance noise alone gives


def importances(tuning: MethodTuning, complete: list) -> pd.DataFrame | None:
    """importances.csv: per parameter the fANOVA importance (the mean over FOREST_SEEDS forests, normalised: it
    sums to 1), its spread over those seeds, its 95% interval over BOOTSTRAPS resamples of the trials, and the 95th
    percentile of a null (the scores shuffled among the trials, NULL_SHUFFLES times) with `above_null` where the
    importance exceeds it. Not written (None) with fewer than `min_trials_per_dimension` completed trials per
    parameter of the space, or when every completed trial scored the same (nothing to explain). `complete`: the
    completed trials of every sampler seed's study (one space: they pool)."""
    names = tuning.parameter_names
    needed = tuning.plan.section.min_trials_per_dimension * len(names)
    if len(complete) < max(2, needed) or len({trial.value for trial in complete}) < 2:
        tuning.log(
            f"{tuning.label}: importances not computed ({len(complete)} completed trials, {needed} needed for "
            f"{len(names)} parameters, {len({trial.value for trial in complete})} distinct scores)"
        )
        return None
    if len(names) == 1:
        table = pd.DataFrame({"parameter": names, "importance": [1.0], "seed_spread": [0.0], "importance_low": [1.0],
                              "importance_high": [1.0], "null_95": [1.0], "above_null": [False]})  # fmt: skip
    else:
        rng = np.random.default_rng(0)
        values = np.array([trial.value for trial in complete], dtype=float)
        by_seed = np.array([_fanova(complete, values, names, seed) for seed in range(FOREST_SEEDS)])
        boots = [_fanova(complete, values, names, k, rng.integers(0, len(complete), len(complete)))
                 for k in range(BOOTSTRAPS)]  # fmt: skip
        null = [_fanova(complete, rng.permutation(values), names, k) for k in range(NULL_SHUFFLES)]
        boots = np.array([b for b in boots if b is not None])
        null = np.array([n for n in null if n is not None])
        mean = by_seed.mean(axis=0)
        null_95 = np.percentile(null, 95, axis=0) if len(null) else np.full(len(names), np.nan)
        table = pd.DataFrame({
            "parameter": names, "importance": mean, "seed_spread": by_seed.max(axis=0) - by_seed.min(axis=0),
            "importance_low": np.percentile(boots, 2.5, axis=0) if len(boots) else np.nan,
            "importance_high": np.percentile(boots, 97.5, axis=0) if len(boots) else np.nan,
            "null_95": null_95, "above_null": mean > null_95,
        })  # fmt: skip
    table = table.sort_values("importance", ascending=False, kind="stable")
    write_text_atomically(tuning.folder / IMPORTANCES_FILE, table.to_csv(index=False))
    return table


def _fanova(trials: list, values: np.ndarray, names: list[str], seed: int, rows: np.ndarray | None = None):
    """fANOVA's normalised importances (in `names` order) of `trials` scored `values` (a resample: `rows`), with
    the forest's `seed`; None where the scores do not vary (fANOVA is undefined there)."""
    import optuna
    from optuna.importance import FanovaImportanceEvaluator, get_param_importances

    rows = np.arange(len(trials)) if rows is None else rows
    if len({float(values[row]) for row in rows}) < 2:
        return None
    study = optuna.create_study(direction="maximize")
    study.add_trials(
        [
            optuna.trial.create_trial(params=trials[row].params, distributions=trials[row].distributions,
                                      value=float(values[row]))
            for row in rows
        ]
    )  # fmt: skip
    found = get_param_importances(study, evaluator=FanovaImportanceEvaluator(seed=seed), normalize=True)
    return np.array([float(found.get(name, 0.0)) for name in names])


def interactions(tuning: MethodTuning, complete: list, ranked: pd.DataFrame | None) -> pd.DataFrame | None:
    """interactions.csv (module docstring) over the completed trials of every seed's study; None where the
    importances were not computed or fewer than two parameters rank."""
    if ranked is None or len(ranked) < 2:
        return None
    names = [name for name in ranked["parameter"].head(INTERACTION_PARAMETERS)]
    features = _encoded(complete, names)
    scores = np.array([trial.value for trial in complete], dtype=float)
    rng = np.random.default_rng(0)
    nulls = [rng.permutation(scores) for _ in range(NULL_SHUFFLES)]
    rows = []
    for a, b in itertools.combinations(range(len(names)), 2):
        h2 = friedman_h2(features, scores, a, b)
        null = [friedman_h2(features, shuffled, a, b) for shuffled in nulls]
        null_95 = float(np.percentile(null, 95))
        rows.append({"parameter_a": names[a], "parameter_b": names[b], "h2": h2, "null_95": null_95,
                     "above_null": h2 > null_95})  # fmt: skip
    table = pd.DataFrame(rows).sort_values("h2", ascending=False, kind="stable")
    write_text_atomically(tuning.folder / INTERACTIONS_FILE, table.to_csv(index=False))
    return table


def _encoded(trials: list, names: list[str]) -> np.ndarray:
    """The trials' parameters as numbers: a number as itself, a bool as 0/1, any other choice by its rank among
    the values seen."""
    columns = []
    for name in names:
        values = [trial.params[name] for trial in trials]
        if all(isinstance(value, (int, float)) for value in values):  # bools are ints
            columns.append(np.asarray(values, dtype=float))
        else:
            order = {value: index for index, value in enumerate(sorted({str(value) for value in values}))}
            columns.append(np.array([order[str(value)] for value in values], dtype=float))
    return np.column_stack(columns)


def friedman_h2(features: np.ndarray, scores: np.ndarray, a: int, b: int, seed: int = 0) -> float:
    """Friedman and Popescu's H^2 of features a and b for a random forest fitted to (features, scores): the
    centred partial dependences at the data points, sum (PD_ab - PD_a - PD_b)^2 / sum PD_ab^2 (0: additive, 1:
    pure interaction; 0 where the pair's joint effect is flat)."""
    from sklearn.ensemble import RandomForestRegressor

    forest = RandomForestRegressor(n_estimators=100, random_state=seed, min_samples_leaf=2).fit(features, scores)

    def dependence(columns: list[int]) -> np.ndarray:
        # PD at each data point's values of `columns`: the forest's mean over the data with those columns set
        n = len(features)
        grid = np.repeat(features[None, :, :], n, axis=0)  # (point, data row, feature)
        grid[:, :, columns] = features[:, None, columns]
        values = forest.predict(grid.reshape(n * n, -1)).reshape(n, n).mean(axis=1)
        return values - values.mean()

    joint, first, second = dependence([a, b]), dependence([a]), dependence([b])
    total = float(np.sum(joint**2))
    return float(np.sum((joint - first - second) ** 2) / total) if total > 1e-18 else 0.0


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
    swept = ranked[ranked["parameter"].isin(list(tuning.space))]  # a NAME:derived choice is not a range to sweep
    for name in swept["parameter"].head(SWEPT_PARAMETERS):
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
