"""fANOVA importances with their uncertainty (tuning.sensitivity.importances) on a study whose answer is known."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import optuna
import pandas as pd
import pytest

from slambench.tuning.sensitivity import importances


def study_of(scores, count: int, seed: int = 0):
    """The completed trials of a study of `count` trials over x and y in [0, 1], scored scores(x, y)."""
    rng = np.random.default_rng(seed)
    distributions = {
        "x": optuna.distributions.FloatDistribution(0, 1),
        "y": optuna.distributions.FloatDistribution(0, 1),
    }
    study = optuna.create_study(direction="maximize")
    for x, y in rng.random((count, 2)):
        study.add_trial(
            optuna.trial.create_trial(params={"x": x, "y": y}, distributions=distributions, value=scores(x, y))
        )
    return study.get_trials(deepcopy=False)


def tuning_at(folder, min_trials: int = 4):
    return SimpleNamespace(
        plan=SimpleNamespace(section=SimpleNamespace(min_trials_per_dimension=min_trials)),
        space={"x": None, "y": None}, parameter_names=["x", "y"], folder=folder, label="m", log=lambda message: None,
    )  # fmt: skip


def test_the_parameter_that_decides_beats_the_null_and_the_other_does_not(tmp_path):
    table = importances(tuning_at(tmp_path), study_of(lambda x, y: float(x > 0.5) + 0.01 * x, 40)).set_index(
        "parameter"
    )
    assert table.loc["x", "importance"] > 0.8 and bool(table.loc["x", "above_null"])
    assert not bool(table.loc["y", "above_null"])
    assert table["importance"].sum() == pytest.approx(1.0)
    for name in ("x", "y"):
        assert table.loc[name, "importance_low"] <= table.loc[name, "importance_high"]
    assert (tmp_path / "importances.csv").exists() and set(pd.read_csv(tmp_path / "importances.csv")["parameter"]) == {
        "x",
        "y",
    }


def test_too_few_trials_per_parameter_or_no_variation_give_no_importances(tmp_path):
    assert importances(tuning_at(tmp_path), study_of(lambda x, y: x, 7)) is None  # 7 < 4 x 2
    assert importances(tuning_at(tmp_path, 1), study_of(lambda x, y: 0.5, 20)) is None  # every score the same
    assert not (tmp_path / "importances.csv").exists()


def test_h2_finds_two_parameters_that_act_only_together_and_not_an_additive_pair():
    from slambench.tuning.sensitivity import friedman_h2

    rng = np.random.default_rng(3)
    features = rng.random((60, 3))
    together = np.logical_xor(features[:, 0] > 0.5, features[:, 1] > 0.5).astype(float)  # no main effect alone
    additive = features[:, 0] + features[:, 1]
    assert friedman_h2(features, together, 0, 1) > 0.5
    assert friedman_h2(features, additive, 0, 1) < 0.1
    assert friedman_h2(features, np.full(60, 0.3), 0, 1) == 0.0  # a flat score: nothing to share


def test_interactions_are_written_for_the_top_pairs_with_their_null(tmp_path):
    from slambench.tuning.sensitivity import interactions

    trials = study_of(lambda x, y: float((x > 0.5) != (y > 0.5)), 40)
    tuning = tuning_at(tmp_path)
    table = interactions(tuning, trials, importances(tuning, trials))
    [row] = table.to_dict("records")
    assert {row["parameter_a"], row["parameter_b"]} == {"x", "y"} and row["h2"] > row["null_95"] and row["above_null"]
    assert pd.read_csv(tmp_path / "interactions.csv").shape == (1, 5)
    assert interactions(tuning, trials, None) is None
