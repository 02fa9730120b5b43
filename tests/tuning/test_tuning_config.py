"""A tuning file: a grid and its tuning: section; disjoint training and test instances; every bad input refused in
one line naming the file, the line and the key, with exit code 2 and nothing written."""

from __future__ import annotations

import pytest
import yaml
from support.tuning import tuning_data
from typer.testing import CliRunner

from slambench.cli import app
from slambench.engine.grid_file import load_grid
from slambench.errors import InputError
from slambench.tuning.config import load_tuning, separations, source_identities


def test_train_and_test_replace_the_grids_maps_and_keep_the_rest(write_tuning):
    plan = load_tuning(write_tuning())
    assert plan.train.budget == plan.test.budget == 150
    assert [entry.label for entry in plan.train.algorithms] == ["pso", "qiga"]
    train, test = source_identities(plan.train), source_identities(plan.test)
    assert sorted(name for name, _, _ in train.values()) == ["artificial/q02", "artificial/q03", "artificial/q04"]
    assert sorted(name for name, _, _ in test.values()) == ["artificial/q00", "artificial/q01"]
    assert min(separations(plan.train, plan.test)) >= plan.section.min_separation_m
    assert set(plan.spaces) == {"pso", "qiga"}


def test_slambench_run_reads_the_file_as_the_grid_beside_the_section(write_tuning):
    path = write_tuning()
    grid = load_grid(path)
    data = tuning_data()
    del data["tuning"]
    plain = path.with_name("plain.yaml")
    plain.write_text(yaml.safe_dump(data))
    assert grid.resolved() == load_grid(plain).resolved()


def _refused(path, *args) -> str:
    result = CliRunner().invoke(app, ["tune", str(path), *args, "--out", str(path.parent / "out")])
    assert result.exit_code == 2, result.output
    assert not (path.parent / "out").exists()
    lines = result.output.strip().splitlines()
    assert len(lines) == 1, result.output
    return lines[0]


def test_overlapping_train_and_test_are_refused_naming_the_shared_instances(write_tuning):
    path = write_tuning(train={"maps": [{"name": "artificial", "queries": 3}]})
    line = _refused(path)
    assert "tuning.yaml" in line and "tuning.train" in line
    assert "share 2 instances (artificial/q00, artificial/q01)" in line


def test_the_same_scans_under_other_options_are_the_same_instances(write_tuning):
    """Five Killian scans with another `exclude` are the scans the test's 30 pick: their entries differ, their
    source identity (the log's digest and the scan) does not."""
    train = {"maps": [{"name": "real", "queries": 5, "query_seed": 0, "exclude": 11}]}
    line = _refused(write_tuning(train=train, test={"maps": [{"name": "real", "queries": 30, "query_seed": 0}]}))
    assert "tuning.train" in line and "share 5 instances (real/scan-" in line


def test_a_training_instance_close_to_a_test_one_is_refused(write_tuning):
    """A scene query 3 m from a test query sees the same street: refused under the 5 m default, accepted at 2 m."""
    test = {"maps": [{"name": "artificial", "query": [18.06, -0.84, 2.21]}]}
    train = {"maps": [{"name": "artificial", "query": [18.06, 2.16, 1.0]}]}
    line = _refused(write_tuning(train=train, test=test))
    assert "1 training instances lie within min_separation_m = 5 m" in line and "(3.0 m)" in line
    assert load_tuning(write_tuning(train=train, test=test, min_separation_m=2.0)).section.min_separation_m == 2.0


@pytest.mark.parametrize(
    ("section", "expected"),
    [
        (
            {"train": {"maps": [{"name": "artificial", "queries": 3, "query_skip": 2}], "budget": 30}},
            "tuning.train.budget: train may replace maps, seeds, problems only",
        ),
        ({"space": {"pso": {"c9": [0, 1]}}}, "tuning.space.pso.c9: pso has no parameter 'c9'"),
        ({"space": {"pso": {"c1": [-1, 2]}}}, "tuning.space.pso.c1: pso refuses c1=-1"),
        ({"space": {"cmaes": {"sigma0": [0.1, 0.5]}}}, "tuning.space.cmaes: no algorithm labelled 'cmaes'"),
        ({"trials": 0}, "tuning.trials: Input should be greater than 0"),
        ({"sampler": "tpe"}, "tuning.sampler: unknown key"),
        ({"train": {"maps": [{"name": "artificial", "queries": -1}]}}, "maps.0.queries: 'queries' must be a positive"),
    ],
)
def test_a_bad_tuning_section_is_one_line_naming_file_line_and_key(write_tuning, section, expected):
    line = _refused(write_tuning(**section))
    assert expected in line, line
    assert "tuning.yaml:" in line  # the line number follows the file's name


def test_a_file_without_a_tuning_section_and_an_unknown_label_are_refused(write_tuning):
    data = tuning_data()
    del data["tuning"]
    assert "a tuning file is a grid with a 'tuning:' section" in _refused(write_tuning(data))
    assert "no algorithm labelled 'cmaes'" in _refused(write_tuning(), "--algorithm", "cmaes")


def test_a_parameter_both_given_and_tuned_is_refused(write_tuning):
    data = tuning_data()
    data["algorithms"] = [{"name": "pso", "params": {"c1": 1.0}}]
    with pytest.raises(InputError, match="pso sets c1 in its params: a parameter is either given or tuned"):
        load_tuning(write_tuning(data))


def test_sampler_seeds_given_twice_or_repeated_are_refused(write_tuning):
    line = _refused(write_tuning(sampler_seed=0, sampler_seeds=[0, 1]))
    assert "tuning.yaml" in line and "sampler_seed or sampler_seeds" in line
    line = _refused(write_tuning(sampler_seeds=[1, 1]))
    assert "distinct" in line
    assert load_tuning(write_tuning(sampler_seeds=[2, 0])).section.seeds == [2, 0]
    assert load_tuning(write_tuning()).section.seeds == [0]
