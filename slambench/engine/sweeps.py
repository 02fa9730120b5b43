"""Parameter sweeps: an algorithm entry with `sweep: {param: [values...]}` stands for one entry per combination.

`{name: pso, params: {w: 0.7}, sweep: {vmax: [0.5, 1.0], c1: [1.5, 2.0]}}` is four entries, each with the
entry's `params` as the base and one value of each swept parameter, labelled by the values in the order the
sweep names them: `pso-vmax0.5-c11.5`, `pso-vmax0.5-c12.0`, ... (an explicit `label` is the prefix instead of
the name). The plots and the report then treat each combination as an algorithm of its own.
"""

from __future__ import annotations

import itertools
import json
import math
from collections.abc import Mapping
from typing import Any

MAX_COMBINATIONS = 1000  # a larger sweep is refused: it is almost certainly a typo in a list


class SweepError(ValueError):
    """A sweep that cannot be expanded; `str()` is the message, without the key (the caller names it)."""


def combinations(sweep: Mapping[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination of the swept values, the first parameter varying slowest."""
    sizes = [len(values) for values in sweep.values()]
    count = math.prod(sizes)
    if count > MAX_COMBINATIONS:
        shape = " x ".join(str(size) for size in sizes)
        raise SweepError(f"the sweep has {count} combinations ({shape}); at most {MAX_COMBINATIONS} are allowed")
    names = list(sweep)
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*sweep.values())]


def label(prefix: str, values: Mapping[str, Any]) -> str:
    """`prefix-name1value1-name2value2`: readable, and distinct for distinct values (with `value_text`)."""
    return "-".join([prefix, *(f"{name}{value_text(value)}" for name, value in values.items())])


def value_text(value: Any) -> str:
    """A value as written in a label: numbers and strings as they read, anything else as compact JSON."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, int | float | str):
        return str(value)
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def expand_entry(entry: Mapping[str, Any], name: str, base_label: str, sweep: Mapping[str, list[Any]]) -> list[dict]:
    """The plain entries (name, label, params, seeds) a swept entry stands for."""
    base = dict(entry.get("params") or {})
    overlap = sorted(set(base) & set(sweep))
    if overlap:
        raise SweepError(f"{', '.join(overlap)} is both in params and in sweep; give it in one place")
    expanded = []
    for values in combinations(sweep):
        plain = {"name": name, "label": label(base_label, values), "params": {**base, **values}}
        if entry.get("seeds") is not None:
            plain["seeds"] = entry["seeds"]
        expanded.append(plain)
    return expanded
