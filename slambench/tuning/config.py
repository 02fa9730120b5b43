"""A tuning file: a grid (its methods, budget, success thresholds) with a `tuning:` section that says where to tune
and where to judge.

    tuning:
      trials: 24                      # Optuna trials per method (slambench tune --trials overrides)
      train: {maps: [{name: real, queries: 10, query_skip: 30}], seeds: [0]}   # grid keys replaced for training
      test: {maps: [{name: real, queries: 30}]}                                  # ... for the held-out verdict
      space: {pso: {c1: [0.5, 3.5]}}  # per label: ranges or choices in place of the class's (algorithms.space)
      sampler_seed: 0                 # TPE's seed
      startup_trials: 5               # TPE's random trials, and the trials the pruner waits for
      steps: 5                        # a trial's training instances in this many groups: the pruner's steps
      sweep_points: 5                 # the sensitivity sweep: values of each of the two most important numbers

`train` and `test` replace the grid's `maps`, `seeds` or `problems` (nothing else: a verdict is only comparable
under the grid's one budget). Their instances must be disjoint: an instance (the same scan of the same source, or
the same query pose) in both is refused, with the first ones named; a split of one suite is `query_skip` (the
suite of N after the rule's first K). `slambench run` on the file runs the grid as written, without this section.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from slambench.algorithms.base import algorithm_class
from slambench.algorithms.space import Dimension, SpaceError, space_with
from slambench.engine.grid import AlgorithmEntry, Grid
from slambench.engine.grid_file import TUNING_KEY, grid_from_mapping
from slambench.engine.grid_yaml import grid_error, node_at, read_yaml
from slambench.errors import InputError

OVERRIDE_KEYS = ("maps", "seeds", "problems")


def _error(message: str, path: Path, root: yaml.Node | None, *location: Any) -> InputError:
    """An error at `tuning.<location>` of the file: its line and its key path."""
    where = (TUNING_KEY, *location)
    return grid_error(message, path, root, where, ".".join(map(str, where)))  # type: ignore[return-value]


SHOWN_OVERLAPS = 3


class TuningSection(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    trials: int = Field(20, gt=0)
    train: dict[str, Any]
    test: dict[str, Any]
    space: dict[str, dict[str, Any]] = Field(default_factory=dict)
    sampler_seed: int = Field(0, ge=0)
    startup_trials: int = Field(5, ge=1)
    steps: int = Field(5, ge=1)
    sweep_points: int = Field(5, ge=0)


@dataclass(frozen=True)
class TuningPlan:
    """A tuning file, validated: its name, the training and test grids (every algorithm of the file in each), the
    section, and each label's parameter space."""

    path: Path
    name: str
    train: Grid
    test: Grid
    section: TuningSection
    spaces: dict[str, dict[str, Dimension]]

    @property
    def entries(self) -> dict[str, AlgorithmEntry]:
        return {entry.label: entry for entry in self.train.algorithms}

    def entry(self, label: str) -> AlgorithmEntry:
        """The algorithm entry of `label`, or an InputError listing the file's labels."""
        if label not in self.entries:
            raise InputError(
                f"no algorithm labelled {label!r}; its labels: {', '.join(self.entries)}", source=self.path
            )
        return self.entries[label]


def load_tuning(path: str | Path) -> TuningPlan:
    """Read and validate a tuning file; one SlambenchError naming the file, line and key otherwise."""
    path = Path(path)
    data, root = read_yaml(path)
    if not isinstance(data, Mapping) or TUNING_KEY not in data:
        raise InputError(f"a tuning file is a grid with a '{TUNING_KEY}:' section (train, test, trials)", source=path)
    try:
        section = TuningSection.model_validate(data[TUNING_KEY])
    except ValidationError as error:
        first = error.errors()[0]
        message = "unknown key" if first["type"] == "extra_forbidden" else first["msg"]
        raise _error(message, path, root, *first["loc"]) from None
    base = {key: value for key, value in data.items() if key != TUNING_KEY}
    train = _split_grid(base, root, section.train, "train", path)
    test = _split_grid(base, root, section.test, "test", path)
    _check_disjoint(train, test, path, root)
    spaces = _spaces(train, section, path, root)
    return TuningPlan(path, str(base.get("name")), train, test, section, spaces)


def _split_grid(base: dict[str, Any], root: yaml.Node | None, override: dict[str, Any], part: str, path: Path) -> Grid:
    """The grid with `override`'s keys in place of its own; its errors point at the lines they come from."""
    unknown = [key for key in override if key not in OVERRIDE_KEYS]
    if unknown:
        message = f"{part} may replace {', '.join(OVERRIDE_KEYS)} only (one budget for every verdict)"
        raise _error(message, path, root, part, unknown[0])
    merged = {**base, **override}
    return grid_from_mapping(merged, path, _merged_node(root, override, part))


def _merged_node(root: yaml.Node | None, override: dict[str, Any], part: str) -> yaml.Node | None:
    """The file's top mapping node with the override's value nodes in place of the grid's (for error lines)."""
    if not isinstance(root, yaml.MappingNode):
        return root
    replaced = {key: node_at(root, (TUNING_KEY, part, key)) for key in override}
    values = [(key, replaced.get(key.value, value)) for key, value in root.value if key.value not in replaced]
    values += [
        (yaml.ScalarNode("tag:yaml.org,2002:str", key, node.start_mark, node.end_mark), node)
        for key, node in replaced.items()
        if node is not None
    ]
    return yaml.MappingNode(root.tag, values, root.start_mark, root.end_mark)


def instance_keys(grid: Grid) -> dict[str, str]:
    """Each instance of the grid by what makes it that instance (its own entry, without the suite's keys), with
    a name a person reads (map/instance)."""
    from slambench.answers.truth import CheckedTruth
    from slambench.maps.suites import instances

    found = {}
    for entry in grid.maps:
        for instance in instances(entry, grid.base_dir, CheckedTruth()):
            found[json.dumps(instance.entry, sort_keys=True, default=str)] = f"{entry['name']}/{instance.id}"
    return found


def _check_disjoint(train: Grid, test: Grid, path: Path, root: yaml.Node | None) -> None:
    train_keys, test_keys = instance_keys(train), instance_keys(test)
    shared = [train_keys[key] for key in train_keys if key in test_keys]
    if shared:
        names = ", ".join(shared[:SHOWN_OVERLAPS]) + (", ..." if len(shared) > SHOWN_OVERLAPS else "")
        message = (
            f"train and test share {len(shared)} instances ({names}); split one suite with query_skip, or draw"
            " the two from different maps"
        )
        raise _error(message, path, root, "train")


def _spaces(train: Grid, section: TuningSection, path: Path, root: yaml.Node | None) -> dict[str, dict]:
    labels = {entry.label: entry for entry in train.algorithms}
    for label in section.space:
        if label not in labels:
            raise _error(
                f"no algorithm labelled {label!r}; its labels: {', '.join(labels)}", path, root, "space", label
            )
    spaces = {}
    for label, entry in labels.items():
        cls = algorithm_class(entry.name)
        try:
            space = space_with(cls, section.space.get(label, {}))
        except SpaceError as error:
            raise _error(error.message, path, root, "space", label, error.key) from None
        fixed = [name for name in space if name in entry.params]
        if fixed:
            message = f"{label} sets {', '.join(fixed)} in its params: a parameter is either given or tuned"
            raise _error(message, path, root, "space", label)
        spaces[label] = space
    return spaces
