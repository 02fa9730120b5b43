"""A method's parameter space: which parameters tuning may change, over which values, declared once on its class.

A parameter is tunable when its field in the method's `Params` model carries a `Tune` marker:

    c1: Annotated[float, Tune(0.0, 4.0)] = Field(2.0, ge=0.0, description="cognitive coefficient")
    table: Annotated[Literal["han2000", "qea2002"], Tune()] = "han2000"

A number's range is the marker's (low, high), each end, where not given, the model's own bound (ge/le); a
parameter whose type is a Literal or bool is a choice among its values. `log` samples a number on a log scale.
The space is read from the model (`parameter_space`), so its types, bounds and choices are the model's: every end
of a range is a value the model accepts, which `parameter_space` checks.

A tuning file may replace a method's space, or open parameters the class does not mark (`space_with`): a range
[low, high] or {low, high, log} for a number, a list of values for a choice; every value is checked against the
model, so that a space that could propose a parameter the method refuses is refused before anything runs.
"""

from __future__ import annotations

import math
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from pydantic import ValidationError

from slambench.errors import SlambenchError

if typing.TYPE_CHECKING:
    from slambench.algorithms.base import Algorithm


@dataclass(frozen=True)
class Tune:
    """Marks a field of a Params model as tunable (module docstring): a number's range, or a choice's values."""

    low: float | None = None
    high: float | None = None
    log: bool = False


@dataclass(frozen=True)
class NumberRange:
    """A float or int parameter between low and high (inclusive), on a log scale if `log`."""

    low: float
    high: float
    integer: bool = False
    log: bool = False

    def describe(self) -> str:
        kind = "int" if self.integer else "float"
        return f"{kind} in [{self.low:g}, {self.high:g}]" + (" (log)" if self.log else "")


@dataclass(frozen=True)
class Choice:
    """A parameter taking one of `values`."""

    values: tuple[Any, ...]

    def describe(self) -> str:
        return "one of " + ", ".join(repr(value) for value in self.values)


Dimension = NumberRange | Choice


class SpaceError(SlambenchError):
    """A parameter space a method's model cannot take; `key` is the offending path below the method."""


def parameter_space(cls: type[Algorithm]) -> dict[str, Dimension]:
    """The tunable parameters of `cls` (fields marked with Tune), each with its range or choices, in field order."""
    space = {}
    for name, field in cls.Params.model_fields.items():
        marks = [item for item in field.metadata if isinstance(item, Tune)]
        if marks:
            space[name] = _dimension(cls, name, marks[0])
    return space


def space_with(cls: type[Algorithm], overrides: Mapping[str, Any]) -> dict[str, Dimension]:
    """The space of `cls` with a tuning file's entries in place of (or beside) its own: SpaceError otherwise."""
    space = parameter_space(cls)
    fields = cls.Params.model_fields
    for name, value in overrides.items():
        if name not in fields:
            known = ", ".join(fields) or "none"
            raise SpaceError(f"{cls.name} has no parameter {name!r} (its parameters: {known})", key=name)
        space[name] = _dimension_from_file(cls, name, value)
    return space


def default_params(cls: type[Algorithm], space: Mapping[str, Dimension]) -> dict[str, Any]:
    """The class's defaults of the space's parameters, or None for one whose default follows from the problem."""
    fields = cls.Params.model_fields
    return {name: fields[name].get_default(call_default_factory=True) for name in space}


def _dimension(cls: type[Algorithm], name: str, mark: Tune) -> Dimension:
    field = cls.Params.model_fields[name]
    choices = _choices(field.annotation)
    if choices is not None:
        return _checked(cls, name, Choice(choices))
    number = _number_type(field.annotation)
    if number is None:
        raise SpaceError(f"{cls.name}.{name}: only numbers, Literals and bools can be tuned", key=name)
    bounds = _model_bounds(field.metadata)
    low = mark.low if mark.low is not None else bounds[0]
    high = mark.high if mark.high is not None else bounds[1]
    if low is None or high is None:
        raise SpaceError(f"{cls.name}.{name}: Tune needs a low and a high where the model has none", key=name)
    return _checked(cls, name, NumberRange(float(low), float(high), integer=number is int, log=mark.log))


def _dimension_from_file(cls: type[Algorithm], name: str, value: Any) -> Dimension:
    field = cls.Params.model_fields[name]
    choices = _choices(field.annotation)
    number = _number_type(field.annotation)
    if isinstance(value, Mapping):
        unknown = set(value) - {"low", "high", "log"}
        if unknown or not {"low", "high"} <= set(value):
            raise SpaceError(f"a range is {{low, high}} or {{low, high, log}}, got {dict(value)}", key=name)
        low, high, log = value["low"], value["high"], value.get("log", False)
    elif isinstance(value, list) and value:
        if choices is not None or number is None:
            return _checked(cls, name, Choice(tuple(value)))
        if len(value) != 2:
            raise SpaceError(f"a number's range is [low, high], got {value}", key=name)
        (low, high), log = value, False
    else:
        raise SpaceError(f"give a range [low, high] or a list of choices, got {value!r}", key=name)
    if number is None:
        raise SpaceError(f"{cls.name}.{name} is not a number: give its choices as a list", key=name)
    if not all(isinstance(end, int | float) and not isinstance(end, bool) for end in (low, high)):
        raise SpaceError(f"a range's ends are numbers, got [{low!r}, {high!r}]", key=name)
    if not isinstance(log, bool):
        raise SpaceError(f"log is true or false, got {log!r}", key=name)
    return _checked(cls, name, NumberRange(float(low), float(high), integer=number is int, log=log))


def _checked(cls: type[Algorithm], name: str, dimension: Dimension) -> Dimension:
    """`dimension` if every value it may propose is one the model accepts (a range's ends, each choice)."""
    if isinstance(dimension, NumberRange):
        low, high = dimension.low, dimension.high
        if not (math.isfinite(low) and math.isfinite(high)) or low >= high:
            raise SpaceError(f"a range needs finite low < high, got [{low:g}, {high:g}]", key=name)
        if dimension.log and low <= 0:
            raise SpaceError(f"a log range needs low > 0, got {low:g}", key=name)
        if dimension.integer and (low != int(low) or high != int(high)):
            raise SpaceError(f"{name} is an integer: its range's ends are integers, got [{low:g}, {high:g}]", key=name)
        values: tuple[Any, ...] = (int(low), int(high)) if dimension.integer else (low, high)
    else:
        if len(set(map(repr, dimension.values))) != len(dimension.values):
            raise SpaceError(f"choices repeat: {list(dimension.values)}", key=name)
        values = dimension.values
    for value in values:
        try:
            cls.Params(**{name: value})
        except ValidationError as error:
            reason = "; ".join(item["msg"] for item in error.errors())
            raise SpaceError(f"{cls.name} refuses {name}={value!r}: {reason}", key=name) from None
    return dimension


def _choices(annotation: Any) -> tuple[Any, ...] | None:
    if annotation is bool:
        return (False, True)
    if typing.get_origin(annotation) is Literal:
        return typing.get_args(annotation)
    return None


def _number_type(annotation: Any) -> type | None:
    """int or float for a number field (an optional one included: its None is a default, never proposed)."""
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        members = [arg for arg in typing.get_args(annotation) if arg is not type(None)]
        annotation = members[0] if len(members) == 1 else None
    return annotation if annotation in (int, float) else None


def _model_bounds(metadata: list[Any]) -> tuple[float | None, float | None]:
    """The inclusive bounds of a field's constraints (ge/le; a strict gt/lt bounds nothing a range may touch)."""
    low = high = None
    for item in metadata:
        low = getattr(item, "ge", low)
        high = getattr(item, "le", high)
    return low, high
