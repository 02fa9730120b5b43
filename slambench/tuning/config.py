"""A tuning file: a grid (its methods, budget, success thresholds) with a `tuning:` section that says where to tune
and where to judge.

    tuning:
      trials: 24                      # Optuna trials per method and sampler seed (slambench tune --trials overrides)
      training_runs: 600              # optional: the effort, in training runs, every method and seed gets
      train: {maps: [{name: real, queries: 10, query_skip: 30}], seeds: [0]}   # grid keys replaced for training
      test: {maps: [{name: real, queries: 30}]}                                  # ... for the held-out verdict
      space: {pso: {c1: [0.5, 3.5]}}  # per label: ranges or choices in place of the class's (algorithms.space)
      sampler_seeds: [0, 1, 2]        # one study per TPE seed (or sampler_seed: 0 for one)
      startup_trials: 5               # TPE's random trials, and the trials the pruner waits for
      steps: 5                        # a trial's training instances in this many groups: the pruner's steps
      sweep_points: 5                 # the sensitivity sweep: values of each of the two most important numbers

`train` and `test` replace the grid's `maps`, `seeds` or `problems` (nothing else: a verdict is only comparable
under the grid's one budget). Their instances must be disjoint by source identity (a log's content digest and
scan index, a scene's options and query pose, a file map's contents: whatever options their entries carry), and
no training instance may lie within `min_separation_m` (5 m) of a test instance of the same source; either is
refused, with the first ones named; a split of one suite is `query_skip` (the suite of N after the rule's first
K, whose instances the rule keeps 5 m apart). `slambench run` on the file runs the grid as written, without this
section.

Effort. A study ends after `trials` trials, or, where `training_runs` is given, as soon as its trials have run that
many training runs (a pruned trial counts the runs it ran), whichever comes first: so every method gets the same
effort in runs however its pruning and its space go. A finite space smaller than that is enumerated once (each
point one trial) and says so. Each sampler seed is a study of its own, with the same effort; the held-out verdict
is given for each seed's tuned entry (tuning.held_out), so that a gain one seed found is told from one all find.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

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
    sampler_seed: int | None = Field(None, ge=0)  # one seed: the same as sampler_seeds: [seed]
    sampler_seeds: list[int] | None = Field(None, min_length=1)
    training_runs: int | None = Field(None, gt=0)
    startup_trials: int = Field(5, ge=1)
    steps: int = Field(5, ge=1)
    sweep_points: int = Field(5, ge=0)
    # No training instance within this distance of a test instance of the same log or scene (metres): the suite
    # rule keeps a suite's instances 5 m apart, so a query_skip split passes; a closer pair sees the same place.
    min_separation_m: float = Field(5.0, ge=0.0)
    # Fewer completed trials than this per parameter of the space: no importances (a forest on 12 trials of nine
    # parameters is noise).
    min_trials_per_dimension: int = Field(4, ge=1)

    @model_validator(mode="after")
    def _one_way_to_give_seeds(self) -> TuningSection:
        if self.sampler_seed is not None and self.sampler_seeds is not None:
            raise ValueError("give sampler_seed or sampler_seeds, not both")
        if self.sampler_seeds is not None and (
            len(set(self.sampler_seeds)) != len(self.sampler_seeds) or min(self.sampler_seeds) < 0
        ):
            raise ValueError("sampler_seeds are distinct seeds >= 0")
        return self

    @property
    def seeds(self) -> list[int]:
        """The sampler seeds, one study each."""
        if self.sampler_seeds is not None:
            return list(self.sampler_seeds)
        return [self.sampler_seed if self.sampler_seed is not None else 0]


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
    _check_disjoint(train, test, section, path, root)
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


def source_identities(grid: Grid) -> dict[str, tuple[str, np.ndarray, str]]:
    """Each instance of the grid by its source identity, with its name (map/instance) and its truth's position.

    The identity is what the instance *is*, whatever options its entry carries: a log's scan is its log's
    content digest and the scan's index (so that `{name: real, queries: 5, exclude: 11}` and `{name: real,
    queries: 30}` share the scans they both pick); a scene query is the scene's options and its pose; any other
    entry its map and scan files' contents."""
    from slambench.answers.truth import CheckedTruth
    from slambench.engine.grid_maps import map_contents
    from slambench.maps import parse_entry
    from slambench.maps.suites import instances
    from slambench.search.problem import load_problem

    found: dict[str, tuple[str, np.ndarray, str]] = {}
    for entry in grid.maps:
        for instance in instances(entry, grid.base_dir, CheckedTruth()):
            parsed = parse_entry(instance.entry)
            # Positions in the source's own frame (a log's, the scene's), where instances of one source compare.
            if parsed.is_log:
                _, raw = parsed.log_source(Path(grid.base_dir))
                scan = int(instance.entry["scan"])
                identity: Any = ["log", raw.digest, scan]
                position = np.asarray(raw.graph().scans.pose[scan][:2], dtype=float)
            elif parsed.kind == "scene":
                options = {k: v for k, v in parsed.scene_options().items() if k != "query"}
                identity = ["scene", options, instance.entry.get("query")]
                position = np.asarray(instance.entry["query"][:2], dtype=float)
            else:
                identity = ["files", {k: v for k, v in map_contents(instance.entry).items() if k != "name"}]
                truth = load_problem(instance.entry, "global", objective="exact", base_dir=grid.base_dir).truth
                position = np.asarray(truth[:2], dtype=float)
            key = json.dumps(identity, sort_keys=True, default=str)
            source = json.dumps(identity[:2], sort_keys=True, default=str)
            found[key] = (f"{entry['name']}/{instance.id}", position, source)
    return found


def _check_disjoint(train: Grid, test: Grid, section: TuningSection, path: Path, root: yaml.Node | None) -> None:
    """Train and test share no instance (by source identity), and no training instance lies within
    `min_separation_m` of a test instance of the same source (a scan a few metres from a test scan sees much of
    what it sees)."""
    train_keys, test_keys = source_identities(train), source_identities(test)
    shared = [train_keys[key][0] for key in train_keys if key in test_keys]
    if shared:
        names = ", ".join(shared[:SHOWN_OVERLAPS]) + (", ..." if len(shared) > SHOWN_OVERLAPS else "")
        message = (
            f"train and test share {len(shared)} instances ({names}); split one suite with query_skip, or draw"
            " the two from different maps"
        )
        raise _error(message, path, root, "train")
    close = [
        f"{name} ({distance:.1f} m)"
        for name, distance in nearest_test(train_keys, test_keys)
        if distance < section.min_separation_m
    ]
    if close:
        names = ", ".join(close[:SHOWN_OVERLAPS]) + (", ..." if len(close) > SHOWN_OVERLAPS else "")
        message = (
            f"{len(close)} training instances lie within min_separation_m = {section.min_separation_m:g} m of a "
            f"test instance of the same log or scene ({names}); draw them farther apart or lower min_separation_m"
        )
        raise _error(message, path, root, "train")


def separations(train: Grid, test: Grid) -> list[float]:
    """Each training instance's distance to the nearest test instance of the same source (inf: none), metres."""
    return [distance for _, distance in nearest_test(source_identities(train), source_identities(test))]


def nearest_test(train_keys: dict, test_keys: dict) -> list[tuple[str, float]]:
    """(name, metres to the nearest test instance of the same source, inf without one) of each training instance
    (source_identities of both grids)."""
    result = []
    for name, position, source in train_keys.values():
        same = [p for _, p, s in test_keys.values() if s == source]
        result.append((name, float(np.min(np.hypot(*(np.array(same) - position).T))) if same else math.inf))
    return result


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
