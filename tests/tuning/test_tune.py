"""`slambench tune`: trials on the training instances with pruning by instance, the tuned entry as a grid entry
that runs as written, the held-out folder, sensitivity files, and a tuning that resumes after a kill without
running again what it stored."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pandas as pd
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from slambench.analysis.load import load_results
from slambench.engine import runner
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.report.plots import plot_folder
from slambench.report.sensitivity import sensitivity_figure
from slambench.tuning import load_tuning, tune
from slambench.tuning.study import MethodTuning, _instance_steps
from slambench.tuning.verdict import Verdict

pytestmark = pytest.mark.slow


@given(successes=st.integers(0, 20), extra=st.integers(1, 5), ert_a=st.floats(1, 1e6), ert_b=st.floats(1, 1e6))
def test_the_score_ranks_success_first_then_ert(successes, extra, ert_a, ert_b):
    runs = successes + extra + 5
    fewer = Verdict(successes, runs, ert_a if successes else math.inf, 3900.0, False)
    more = Verdict(successes + extra, runs, ert_b, 3900.0, False)
    assert more.score > fewer.score  # one more success outweighs any ERT
    if successes:
        faster, slower = sorted((ert_a, ert_b))
        assert (
            Verdict(successes, runs, faster, 3900.0, False).score
            >= Verdict(successes, runs, slower, 3900.0, False).score
        )
    assert 0.0 <= fewer.score <= 1.0 and Verdict(0, runs, math.inf, 3900.0, False).score == 0.0


@given(instances=st.integers(1, 40), steps=st.integers(1, 12))
def test_a_trials_steps_split_its_instances_in_order_into_near_equal_groups(instances, steps):
    specs = [SimpleNamespace(map_label="m", instance=f"i{n:02d}") for n in range(instances) for _ in range(2)]
    groups = _instance_steps(specs, steps)
    assert len(groups) == min(steps, instances)
    assert [key for group in groups for key in sorted(group)] == [("m", f"i{n:02d}") for n in range(instances)]
    assert max(map(len, groups)) - min(map(len, groups)) <= 1


def test_tune_writes_trials_a_tuned_entry_that_runs_as_written_and_the_held_out_folder(write_tuning, tmp_path):
    plan = load_tuning(write_tuning())
    out = tmp_path / "out"
    [outcome] = tune(plan, ["pso"], out, workers=1)
    folder = out / "pso"
    trials = pd.read_csv(folder / "trials.csv")
    assert len(trials) == 3 and set(trials["state"]) <= {"COMPLETE", "PRUNED"}
    assert outcome.trials + outcome.pruned == 3
    from slambench.algorithms.base import create

    defaults = create("pso").config
    first = trials.iloc[0]  # the defaults are the first trial
    assert (first["param_c1"], first["param_c2"]) == pytest.approx((defaults.c1, defaults.c2))
    complete = trials[trials["state"] == "COMPLETE"]
    assert (complete["runs"] == 3).all() and (complete["steps"] == 3).all()  # three training instances, one seed
    # the score of each trial is its verdict's, read back from its own results folder
    tuning = MethodTuning(plan, "pso", out, workers=1)
    for _, row in complete.iterrows():
        params = {"c1": row["param_c1"], "c2": row["param_c2"]}
        runs = load_results(tuning.trial_folder(params), generations=False).runs
        assert len(runs) == 3 and int(runs["success"].sum()) == row["successes"]
    # the tuned entry pasted into a grid runs as written: the held-out folder holds the same runs
    [entry] = yaml.safe_load((folder / "tuned.yaml").read_text())
    assert entry["label"] == "pso-tuned" and entry["name"] == "pso"
    grid_file = tmp_path / "pasted.yaml"
    data = yaml.safe_load(write_tuning().read_text())
    del data["tuning"]
    grid_file.write_text(yaml.safe_dump({**data, "algorithms": [entry]}))
    test_folders = sorted(folder.glob("test-*"))
    assert len(test_folders) == 1
    stored = load_results(test_folders[0], generations=False).runs
    pasted = load_grid(grid_file)
    if outcome.improved:
        tuned_runs = stored[stored["algorithm"] == "pso-tuned"]
        assert {spec.run_id for spec in expand(pasted)} == set(tuned_runs["run_id"])
    else:  # the defaults kept: the entry is the defaults, which the held-out folder runs once
        assert entry["params"] == {} and set(stored["algorithm"]) == {"pso"}
    held_out = (out / "held_out.md").read_text()
    assert held_out.count("| pso |") == 1 and "sign-flip p | Holm p" in held_out  # judged per instance
    importances = pd.read_csv(folder / "importances.csv")
    assert set(importances["parameter"]) == {"c1", "c2"} and importances["importance"].sum() == pytest.approx(1.0)
    sweep = pd.read_csv(folder / "sweep.csv")
    assert set(sweep["parameter"]) == {"c1", "c2"} and (sweep["runs"] == 3).all()
    [path] = plot_folder(out, kind="sensitivity")  # from the tuning folder: one figure per tuned method
    assert path == folder / "plots" / "sensitivity.png" and path.stat().st_size > 10_000
    figure = sensitivity_figure(folder)
    titles = [axis.get_title() for axis in figure.axes if axis.get_title()]  # the colour bar has none
    assert titles[0] == "parameter importance (fANOVA)" and len(titles) == 4
    assert {title.removeprefix("success against ") for title in titles[1:3]} == {"c1", "c2"}
    pair = pd.read_csv(folder / "interactions.csv").iloc[0]  # the last panel: the strongest pair
    assert titles[3].startswith(f"{pair['parameter_a']} with {pair['parameter_b']}: H²")


def test_a_killed_tuning_resumes_with_the_interrupted_trial_and_keeps_its_runs(write_tuning, tmp_path, monkeypatch):
    plan = load_tuning(write_tuning(sweep_points=0))
    out = tmp_path / "out"
    real_run_grid = runner.run_grid
    calls = {"n": 0}

    def killed_at_the_fifth_step(*args, **kwargs):  # the defaults' 3 steps, trial 1's first, then the kill
        calls["n"] += 1
        if calls["n"] == 6:
            raise KeyboardInterrupt
        return real_run_grid(*args, **kwargs)

    monkeypatch.setattr("slambench.tuning.study.run_grid", killed_at_the_fifth_step)
    with pytest.raises(KeyboardInterrupt):
        tune(plan, ["pso"], out, workers=1)
    tuning = MethodTuning(plan, "pso", out, workers=1)
    study = tuning.study()
    [interrupted] = study.trials
    assert interrupted.state.name == "RUNNING"
    folder = tuning.trial_folder(interrupted.params)
    before = load_results(folder, generations=False).runs.set_index("run_id")
    assert len(before) == 2  # two of its three instances were stored before the kill

    monkeypatch.setattr("slambench.tuning.study.run_grid", real_run_grid)
    executed = []
    from slambench.engine.executors import base

    original = base.execute
    monkeypatch.setattr(base, "execute", lambda spec: executed.append(spec.run_id) or original(spec))
    tune(plan, ["pso"], out, workers=1)
    study = tuning.study()
    states = [trial.state.name for trial in study.trials]
    assert states[0] == "FAIL" and states[1:].count("COMPLETE") + states[1:].count("PRUNED") == 3
    assert study.trials[1].params == interrupted.params  # proposed again first
    after = load_results(folder, generations=False).runs.set_index("run_id")
    assert len(after) == 3
    assert executed and not set(before.index) & set(executed)  # the stored runs were not run again
    pd.testing.assert_frame_equal(before, after.loc[before.index])


def test_a_finite_space_is_enumerated_once_not_sampled(write_tuning, tmp_path):
    """qiga's space is its two tables: two trials, one for each, whatever the trials asked (3 here)."""
    plan = load_tuning(write_tuning())
    [outcome] = tune(plan, ["qiga"], tmp_path / "out", workers=1)
    trials = pd.read_csv(tmp_path / "out" / "qiga" / "trials.csv")
    assert len(trials) == 2 and sorted(trials["param_table"]) == ["han2000", "qea2002"]
    assert outcome.trials + outcome.pruned == 2


def test_every_study_stops_at_the_same_effort_in_training_runs(write_tuning, tmp_path):
    """training_runs 5 with three training runs a full trial: the defaults' trial (3 runs) and one more (6 >= 5)."""
    plan = load_tuning(write_tuning(trials=10, training_runs=5, sweep_points=0))
    [outcome] = tune(plan, ["pso"], tmp_path / "out", workers=1)
    trials = pd.read_csv(tmp_path / "out" / "pso" / "seed-0" / "trials.csv")
    assert outcome.training_runs == int(trials["runs"].sum()) >= 5
    assert outcome.training_runs - int(trials["runs"].iloc[-1]) < 5  # the last trial was the one that reached it
    assert outcome.trials + outcome.pruned == len(trials) < 10


def test_each_sampler_seed_is_a_study_with_its_own_entry_judged_on_held_out_instances(write_tuning, tmp_path):
    plan = load_tuning(write_tuning(trials=3, sampler_seeds=[0, 1], sweep_points=0))
    out = tmp_path / "out"
    [chosen] = tune(plan, ["pso"], out, workers=1)
    folder = out / "pso"
    per_seed = [pd.read_csv(folder / f"seed-{seed}" / "trials.csv") for seed in (0, 1)]
    assert all(len(table) == 3 for table in per_seed)
    assert per_seed[0].iloc[0].filter(like="param_").equals(per_seed[1].iloc[0].filter(like="param_"))  # defaults
    pooled = pd.read_csv(folder / "trials.csv")
    assert sorted(set(pooled["sampler_seed"])) == [0, 1] and len(pooled) == 6
    # a parameter set two studies propose (the defaults first) is one trial folder, run once
    assert len(list((folder / "trials").iterdir())) < 1 + 6
    for seed in (0, 1):
        assert (folder / f"seed-{seed}" / "tuned.yaml").exists()
    assert (folder / "tuned.yaml").read_text().splitlines()[2].startswith("# chosen of 2 sampler seeds")
    held_out = pd.read_csv(out / "held_out.csv")
    assert sorted(set(held_out["sampler_seed"])) == [0, 1]
    assert held_out.loc[held_out["chosen"], "sampler_seed"].unique().tolist() == [chosen.sampler_seed]
    text = (out / "held_out.md").read_text()
    assert "(chosen)" in text and "artificial (trained on)" in text


def test_a_derived_default_is_a_choice_the_study_can_keep(write_tuning, tmp_path):
    """csm derives sigma_m and its angular step from the problem (default None): a trial may keep either."""
    import optuna

    data = yaml.safe_load(write_tuning().read_text())
    data["algorithms"] = ["csm"]
    plan = load_tuning(write_tuning(data))
    tuning = MethodTuning(plan, "csm", tmp_path / "out", workers=1)
    assert set(tuning.derived) == {"sigma_m", "angular_step_deg"}
    assert {"sigma_m:derived", "angular_step_deg:derived"} <= set(tuning.parameter_names)
    [first] = tuning._first_trials(None)
    assert first["sigma_m:derived"] is True and "sigma_m" not in first  # the defaults: the derivations kept
    values = {"resolution_m": 0.05, "levels": 5, "sigma_m": 0.1, "angular_step_deg": 1.0, "refine_evaluations": 10}
    keeps = optuna.trial.FixedTrial(values | {"sigma_m:derived": True, "angular_step_deg:derived": False})
    assert tuning.suggest(keeps) == {k: v for k, v in values.items() if k != "sigma_m"}
    sets = optuna.trial.FixedTrial(values | {"sigma_m:derived": False, "angular_step_deg:derived": False})
    assert tuning.suggest(sets) == values


@pytest.mark.parametrize(
    "section, label, why",
    [
        ({"trials": 1}, "pso", "one trial"),
        ({"space": {"qiga": {"table": ["han2000"]}}}, "qiga", "a space of one point"),
        ({"train": {"maps": [{"name": "artificial", "queries": 3, "query_skip": 2}], "problems": ["global"]},
          "trials": 3}, "pso", "nothing localised: every score 0"),
    ],
)  # fmt: skip
def test_a_tuning_that_learns_nothing_ends_normally_and_says_so(write_tuning, tmp_path, section, label, why):
    from typer.testing import CliRunner

    from slambench.cli import app

    path = write_tuning(sweep_points=2, **section)
    out = tmp_path / "out"
    result = CliRunner().invoke(app, ["tune", str(path), "--algorithm", label, "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, (why, result.output)
    assert "importances not computed" in result.output, why
    assert not (out / label / "importances.csv").exists() and (out / label / "tuned.yaml").exists()
    assert (out / "held_out.md").exists()
    [path] = plot_folder(out, kind="sensitivity")  # the figure says so instead of pretending
    assert path.stat().st_size > 5_000
