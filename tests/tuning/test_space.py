"""A method's parameter space, read from its Params model: every registered method's is valid (its ends and
choices are values the model accepts), a tuning file's replacements are checked the same way, and a bad one is
refused naming the parameter."""

from __future__ import annotations

from typing import Annotated, Literal

import pytest
from pydantic import Field

from slambench.algorithms.base import AlgorithmParams, registered
from slambench.algorithms.space import Choice, NumberRange, SpaceError, Tune, parameter_space, space_with

TUNED_BY_CONFIG = ("sga", "pso", "qiga", "gaqpr", "icp", "de", "cmaes", "multistart-icp", "mcl", "csm")


SPACES = {name: parameter_space(cls) for name, cls in sorted(registered().items())}


@pytest.mark.parametrize("name", [name for name, space in SPACES.items() if space])
def test_every_registered_space_proposes_only_values_its_model_accepts(name):
    cls = registered()[name]
    for parameter, dimension in SPACES[name].items():
        if isinstance(dimension, Choice):
            values = list(dimension.values)
        else:
            values = [dimension.low, (dimension.low + dimension.high) / 2, dimension.high]
            values = [int(value) for value in values] if dimension.integer else values
        for value in values:  # the model takes each as it is: no coercion, no refusal
            assert getattr(cls.Params(**{parameter: value}), parameter) == value, (parameter, value)


def test_a_space_without_marks_is_empty_and_the_marked_methods_are_the_tuned_ones():
    assert {name for name, space in SPACES.items() if space} >= set(TUNED_BY_CONFIG)
    assert SPACES["random"] == {} and SPACES["bnb"] == {}


@pytest.mark.parametrize("name", TUNED_BY_CONFIG)
def test_the_tuned_methods_declare_a_space(name):
    assert parameter_space(registered()[name])


def test_types_bounds_and_choices_come_from_the_model():
    space = parameter_space(registered()["sga"])
    assert space["pc"] == NumberRange(0.0, 1.0)  # Tune() with the model's ge/le
    assert space["pm"] == NumberRange(1e-4, 0.05, log=True)
    assert parameter_space(registered()["qiga"])["table"] == Choice(("han2000", "qea2002"))
    assert parameter_space(registered()["mcl"])["max_beams"].integer


def test_a_tune_mark_without_bounds_where_the_model_has_none_is_refused():
    class Unbounded(AlgorithmParams):
        gain: Annotated[float, Tune()] = Field(1.0, gt=0.0)

    fake = type("Fake", (), {"name": "fake", "Params": Unbounded})
    with pytest.raises(SpaceError, match="needs a low and a high"):
        parameter_space(fake)


def test_a_bool_is_a_choice():
    class Switch(AlgorithmParams):
        on: Annotated[bool, Tune()] = False
        mode: Annotated[Literal["a", "b", "c"], Tune()] = "a"

    fake = type("Fake", (), {"name": "fake", "Params": Switch})
    assert parameter_space(fake) == {"on": Choice((False, True)), "mode": Choice(("a", "b", "c"))}


def test_a_file_may_narrow_a_range_and_open_an_unmarked_parameter():
    space = space_with(registered()["pso"], {"c1": [0.5, 3.0], "variant": ["paper", "standard"]})
    assert space["c1"] == NumberRange(0.5, 3.0)
    assert space["variant"] == Choice(("paper", "standard"))
    assert space["c2"] == NumberRange(0.0, 4.0)
    logged = space_with(registered()["cmaes"], {"sigma0": {"low": 0.05, "high": 0.5, "log": True}})
    assert logged["sigma0"] == NumberRange(0.05, 0.5, log=True)


@pytest.mark.parametrize(
    ("name", "override", "message"),
    [
        ("pso", {"c9": [0, 1]}, "pso has no parameter 'c9'"),
        ("sga", {"pc": [0.0, 1.5]}, "sga refuses pc=1.5"),
        ("sga", {"pc": [0.8, 0.2]}, "finite low < high"),
        ("sga", {"pm": {"low": 0.0, "high": 0.1, "log": True}}, "log range needs low > 0"),
        ("mcl", {"max_beams": [10.5, 40]}, "integer"),
        ("qiga", {"table": ["han2000", "bogus"]}, "qiga refuses table='bogus'"),
        ("pso", {"c1": [0, 1, 2]}, r"range is \[low, high\]"),
        ("pso", {"c1": "wide"}, "give a range"),
        ("pso", {"c1": {"low": 0}}, "a range is"),
        ("qiga", {"table": ["han2000", "han2000"]}, "choices repeat"),
    ],
)
def test_a_bad_space_is_refused_naming_the_parameter(name, override, message):
    with pytest.raises(SpaceError, match=message) as error:
        space_with(registered()[name], override)
    assert error.value.key == next(iter(override))
