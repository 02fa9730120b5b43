"""The YAML grid: pydantic models, `load_grid(path)` (read + validate everything) and `expand(grid)` (RunSpecs).

A grid is validated completely before anything runs: its YAML, its keys and types, every algorithm
(`create(name, params)` must succeed) and every map (it is loaded, so a missing or malformed file, an
empty scan or a NaN fails here). Errors are SlambenchErrors naming the grid file, the line and the key
path (`algorithms.2.params`), or the map file and its line.

Identity and randomness (DESIGN.md section 1):
- `run_id` is the first 16 hex digits of the sha256 of the canonical JSON of everything that could change a
  stored run row: the instance's map entry (file paths replaced by the sha256 of the files' contents, so the
  id is the same on any machine and changes when a file does; a built-in source's generator version) and its
  instance id, the problem, the algorithm's registry name, behaviour version (`Algorithm.version`), label
  and parameters after validation with every default filled in (so `{}` and the defaults written out are
  one run), the seed, population, generations (and the budget, the time budget when given), objective and
  success thresholds, and the kernel when it is not `squared` (absent for squared, so that grids without
  `kernels:` keep their ids). The grid's name and the folder the grid file lives in are not part of it.
- The run's Generator is `default_rng(SeedSequence(entropy=seed, spawn_key=(stream_key,)))` where
  `stream_key` is derived (sha256) from the computation alone: the instance's map entry (file contents
  hashed, no versions), problem, algorithm name, the parameters that differ from their defaults, population,
  objective (and budget, which methods with restarts or stages plan with). Label, success thresholds,
  generations, the time budget (no method plans with it: a run stopped by it is a prefix of the run without
  it) and versions are left out on purpose: renaming a label gives bit-identical numbers, a run with
  more generations extends the shorter run exactly, and the streams of existing grids never move (a new
  version changes a run's id, not its random numbers). The kernel is left out too: the runs of one seed under
  every kernel draw the same random numbers (the same ICP starts, the same first populations), a paired
  comparison of the kernels.

Kernels: `kernels:` (default [squared]) is an axis like `problems:`: each item a kernel name or a mapping
{name: truncated, c: 0.3} (slambench.search.kernels), or {name: truncated, sweep: {c: [0.1, 0.3]}} for one
kernel per value; load_grid parses and validates them and keeps their full specs (labels must be distinct).

Sweeps: an algorithm entry's `sweep: {param: [values...]}` stands for one entry per combination of the
values (slambench.engine.sweeps); load_grid expands them, so grid.yaml, the runs and the analysis see only plain
entries.

Plugins: SLAMBENCH_PLUGINS="pkg.module,other.module" names modules imported before a grid is validated
and in every worker process, so that algorithms (or map sources) they register can be used in grid files
(installed packages can also declare algorithms in the entry point group `slambench.algorithms`).
"""

from __future__ import annotations

import hashlib
import importlib
import json
import math
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    StrictInt,
    ValidationError,
    field_validator,
    model_validator,
)

from slambench.errors import InputError, SlambenchError, read_text
from slambench.search.kernels import DEFAULT_KERNEL, KernelError, parse_kernel
from slambench.search.objective import DEFAULT_OBJECTIVE, check_objective

PLUGINS_VARIABLE = "SLAMBENCH_PLUGINS"
FILE_KEYS = ("map", "scan", "log", "poses")  # the options of a file map or log entry that are paths
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"  # a grid name is a folder name under results/


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _seed_list(value: Any) -> Any:
    """A seed count n means the seeds 0..n-1."""
    if isinstance(value, int) and not isinstance(value, bool):
        if value <= 0:
            raise ValueError("a seed count must be at least 1 (or give a list of seeds)")
        return list(range(value))
    return value


def _checked_seeds(seeds: list[int]) -> list[int]:
    if any(seed < 0 for seed in seeds):
        raise ValueError("seeds must be non-negative integers")
    if len(set(seeds)) != len(seeds):
        raise ValueError("seeds must not repeat")
    return seeds


class AlgorithmEntry(_Strict):
    """One algorithm of a grid: a registry name, a label (unique in the grid; the name by default), params.

    `seeds` replaces the grid's seeds for this algorithm (a deterministic method such as `bnb` needs one).
    `sweep` ({param: [values...]}) makes it one entry per combination (slambench.engine.sweeps; load_grid expands
    it, so a loaded grid's entries have none, and grid.yaml lists the combinations).
    """

    name: str = Field(min_length=1)
    label: str = Field(min_length=1)
    params: dict[str, Any] = Field(default_factory=dict)
    seeds: list[StrictInt] | None = Field(None, min_length=1)
    sweep: dict[str, Annotated[list[Any], Field(min_length=1)]] | None = Field(None, min_length=1, exclude=True)

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_count(cls, value: Any) -> Any:
        return _seed_list(value)

    @field_validator("seeds")
    @classmethod
    def _seed_values(cls, seeds: list[int] | None) -> list[int] | None:
        return None if seeds is None else _checked_seeds(seeds)

    @classmethod
    def from_yaml(cls, value: Any) -> Any:
        if isinstance(value, str):
            return {"name": value, "label": value}
        if isinstance(value, Mapping) and "label" not in value and isinstance(value.get("name"), str):
            return {**value, "label": value["name"]}
        return value


class SuccessThresholds(_Strict):
    """A run succeeds when its best pose is within both thresholds of the ground truth."""

    translation_m: float = Field(0.2, gt=0, allow_inf_nan=False)
    rotation_deg: float = Field(2.0, gt=0, allow_inf_nan=False)


class Grid(_Strict):
    """A grid file, validated. `maps` entries are plain dicts (a bare name becomes {name: NAME})."""

    name: str = Field(pattern=NAME_PATTERN)
    seeds: list[StrictInt] = Field(min_length=1)
    generations: StrictInt | None = Field(None, gt=0)  # steps per run; follows from `budget` when that is given
    budget: StrictInt | None = Field(None, gt=0)  # evaluations per run, in place of `generations`
    # CPU seconds of search per run (setup not counted), checked after each generation: alone, or with
    # `generations` or `budget` (the run stops at whichever comes first). engine.loop.iterate.
    time_budget_s: float | None = Field(None, gt=0, allow_inf_nan=False)
    population: StrictInt = Field(gt=0)
    timeout_s: float | None = Field(None, gt=0, allow_inf_nan=False)  # per run: a run past it is stored as failed
    # The certified optimum E* of each (instance, problem), computed once by bnb and cached: the optimum_* and
    # outcome columns of the run rows. False leaves them null (and skips the branch and bound).
    optimum: bool = True
    objective: str = DEFAULT_OBJECTIVE  # a name registered in slambench.search.objective.OBJECTIVES
    maps: list[dict[str, Any]] = Field(min_length=1)
    problems: list[Literal["local", "global"]] = Field(min_length=1)
    # kernel specs (a name or {name, params..., sweep}); load_grid makes each a full spec {name, params...}
    kernels: list[str | dict[str, Any]] = Field(default_factory=lambda: [DEFAULT_KERNEL], min_length=1)
    algorithms: list[AlgorithmEntry] = Field(min_length=1)
    success: SuccessThresholds = Field(default_factory=SuccessThresholds)

    # The folder relative paths of built-in map sources resolve against (file maps are made absolute).
    _base_dir: str = PrivateAttr(default=".")

    @field_validator("seeds", mode="before")
    @classmethod
    def _seed_count(cls, value: Any) -> Any:
        return _seed_list(value)

    @field_validator("seeds")
    @classmethod
    def _seed_values(cls, seeds: list[int]) -> list[int]:
        return _checked_seeds(seeds)

    @model_validator(mode="after")
    def _generations_or_budget(self) -> Grid:
        if self.generations is not None and self.budget is not None:
            raise ValueError("give either 'generations' (steps per run) or 'budget' (evaluations per run), not both")
        if self.generations is None and self.budget is None and self.time_budget_s is None:
            raise ValueError("give 'generations' (steps per run), 'budget' (evaluations) or 'time_budget_s'")
        if self.generations is None and self.budget is not None:  # frozen model: the derived value is set once
            object.__setattr__(self, "generations", math.ceil(self.budget / self.population))
        return self

    @field_validator("objective")
    @classmethod
    def _known_objective(cls, objective: str) -> str:
        return check_objective(objective)

    @field_validator("maps", mode="before")
    @classmethod
    def _map_entries(cls, value: Any) -> Any:
        if isinstance(value, list):
            return [{"name": entry} if isinstance(entry, str) else entry for entry in value]
        return value

    @field_validator("problems")
    @classmethod
    def _distinct_problems(cls, problems: list[str]) -> list[str]:
        if len(set(problems)) != len(problems):
            raise ValueError("problems must not repeat")
        return problems

    @field_validator("algorithms", mode="before")
    @classmethod
    def _algorithm_entries(cls, value: Any) -> Any:
        return [AlgorithmEntry.from_yaml(entry) for entry in value] if isinstance(value, list) else value

    @property
    def base_dir(self) -> str:
        return self._base_dir

    def resolved(self) -> dict[str, Any]:
        """The grid as plain data (seeds listed, labels filled in, absolute file paths): grid.yaml.

        With a budget, the derived `generations` is left out, so that grid.yaml loads again as a grid; so are a
        time budget and `generations` when not given, and the default `kernels` ([squared]), so that grid.yaml of
        a grid without them is today's.
        """
        exclude = set()
        if self.budget is not None or self.generations is None:
            exclude.add("generations")
        if self.time_budget_s is None:  # grid.yaml of grids without it stays as it was
            exclude.add("time_budget_s")
        if self.kernels in ([DEFAULT_KERNEL], [{"name": DEFAULT_KERNEL}]):
            exclude.add("kernels")
        return self.model_dump(mode="json", exclude=exclude or None)

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.resolved(), sort_keys=False, allow_unicode=True, default_flow_style=None)


class RunSpec(_Strict):
    """Everything needed to execute one run, with its identity; built by `expand`."""

    run_id: str
    stream_key: int  # the spawn key of the run's SeedSequence
    grid_name: str
    map_label: str
    instance: str  # the instance's stable id within its map entry (a suite has many)
    map_entry: dict[str, Any]  # the instance's own entry; file paths absolute
    base_dir: str
    problem: str
    algorithm: str  # registry name
    algorithm_version: str  # the class's behaviour version (Algorithm.version), part of run_id
    label: str
    params: dict[str, Any]  # as given in the grid
    seed: int
    population: int
    generations: int | None  # None under a time budget alone
    budget: int | None  # evaluations per run when the grid gives a budget
    time_budget_s: float | None = None  # CPU seconds of search per run when the grid gives them
    timeout_s: float | None
    optimum: bool  # fill the optimum_* and outcome columns (slambench.engine.optimum)
    objective: str
    success: SuccessThresholds
    kernel: dict[str, Any] = Field(default_factory=lambda: {"name": DEFAULT_KERNEL})  # its full spec

    @property
    def kernel_label(self) -> str:
        """The kernel's label in rows (`squared`, `truncated-0.3`)."""
        return parse_kernel(self.kernel).label

    def rng(self) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence(entropy=self.seed, spawn_key=(self.stream_key,)))

    @property
    def cell(self) -> str:
        """A human name: map/problem[/kernel]/label/seed (the kernel when it is not squared)."""
        where = self.map_label if self.instance == self.map_label else f"{self.map_label}/{self.instance}"
        kernel = "" if self.kernel.get("name") == DEFAULT_KERNEL else f"/{self.kernel_label}"
        return f"{where}/{self.problem}{kernel}/{self.label}/seed {self.seed}"


# ---------------------------------------------------------------------------------------------- loading


def load_grid(path: str | Path) -> Grid:
    """Read, validate and resolve a grid file; any problem raises a SlambenchError naming file, line and key."""
    path = Path(path)
    data, root = _read_yaml(path)
    if not isinstance(data, Mapping):
        found = "an empty file" if data is None else f"a {type(data).__name__}"
        raise InputError(f"a grid file is a mapping (name, seeds, generations, ...), found {found}", source=path)
    _check_length_keys(data, path, root)
    try:
        grid = Grid.model_validate(data)
    except ValidationError as error:
        raise _validation_error(error, path, root) from None
    grid = grid.model_copy(update={"kernels": _parsed_kernels(grid.kernels, path, root)})
    import_plugins()
    _check_budget_multiple(grid, path, root)
    grid, origins = _expanded_sweeps(grid, path, root)
    _check_algorithms(grid, origins, path, root)
    base_dir = path.resolve().parent
    grid = grid.model_copy(update={"maps": _resolved_maps(grid, path, root, base_dir)})
    grid._base_dir = str(base_dir)
    return grid


def _check_length_keys(data: Mapping[str, Any], path: Path, root: yaml.Node | None) -> None:
    """A run's length is `generations` or `budget` (not both), or a time budget alone."""
    given = [key for key in ("generations", "budget") if data.get(key) is not None]
    if not given and data.get("time_budget_s") is None:
        raise InputError(
            "required key missing (or give 'budget', evaluations per run, or 'time_budget_s', CPU seconds)",
            source=path,
            line=_line_of(root, ()),
            key="generations",
        )
    if len(given) == 2:
        message = "give either 'generations' (steps per run) or 'budget' (evaluations per run), not both"
        raise InputError(message, source=path, line=_line_of(root, ("budget",)), key="budget")


def _parsed_kernels(items: list[Any], path: Path, root: yaml.Node | None) -> list[dict[str, Any]]:
    """The full specs of the grid's kernels, a swept item expanded; a bad one names `kernels.N[.param]`."""
    from slambench.engine.sweeps import SweepError, combinations

    specs: list[dict[str, Any]] = []
    labels: dict[str, str] = {}
    for index, item in enumerate(items):
        where = ("kernels", index)
        sweep = item.get("sweep") if isinstance(item, Mapping) else None
        if sweep is not None and not (
            isinstance(sweep, Mapping) and sweep and all(isinstance(v, list) and v for v in sweep.values())
        ):
            message = "a kernel's sweep is a mapping {parameter: [values...]}, each list non-empty"
            raise _grid_error(message, path, root, (*where, "sweep"), f"kernels.{index}.sweep")
        base = {k: v for k, v in item.items() if k != "sweep"} if isinstance(item, Mapping) else item
        try:
            values = combinations(sweep) if sweep else [{}]
        except SweepError as error:
            raise _grid_error(str(error), path, root, (*where, "sweep"), f"kernels.{index}.sweep") from None
        for combination in values:
            spec = {**base, **combination} if combination else base
            try:
                kernel = parse_kernel(spec)
            except KernelError as error:
                at_key = bool(error.key) and isinstance(item, Mapping)
                key = f"kernels.{index}" + (f".{error.key}" if at_key else "")
                inner = (*where, error.key) if at_key else where
                raise _grid_error(str(error), path, root, inner, key) from None
            if kernel.label in labels:
                message = f"kernel {kernel.label!r} is already given by {labels[kernel.label]}; kernels must not repeat"
                raise _grid_error(message, path, root, where, f"kernels.{index}")
            labels[kernel.label] = f"kernels.{index}"
            specs.append(kernel.spec())
    return specs


def _check_budget_multiple(grid: Grid, path: Path, root: yaml.Node | None) -> None:
    """A budget is whole populations: a population method spends one population per step, so with any other
    budget it would spend more than the budget (the last step is not cut) and the report's full budget would
    not be what the runs spent."""
    if grid.budget is not None and grid.budget % grid.population:
        lower = grid.budget // grid.population * grid.population
        choices = f"{lower} or {lower + grid.population}" if lower else str(grid.population)
        message = (
            f"budget {grid.budget} is not a multiple of the population {grid.population} "
            f"(population methods would spend {lower + grid.population}); give {choices}"
        )
        raise InputError(message, source=path, line=_line_of(root, ("budget",)), key="budget")


def import_plugins() -> list[str]:
    """Import the modules named in $SLAMBENCH_PLUGINS (comma-separated); returns their names."""
    names = [name.strip() for name in os.environ.get(PLUGINS_VARIABLE, "").split(",") if name.strip()]
    for name in names:
        try:
            importlib.import_module(name)
        except Exception as error:  # a plugin's own bug (ValueError at import, ...) is one line too
            raise SlambenchError(
                f"cannot import plugin module {name!r} named in ${PLUGINS_VARIABLE}: {type(error).__name__}: {error}"
            ) from None
    return names


class _GridLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (YAML itself keeps the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                continue  # an unhashable key: the base class reports it
            if duplicate:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def _read_yaml(path: Path) -> tuple[Any, yaml.Node | None]:
    text = read_text(path, "grid file")
    loader = _GridLoader(text)
    try:
        root = loader.get_single_node()
        return (None if root is None else loader.construct_document(root)), root
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        context = getattr(error, "context", None)
        message = f"YAML syntax error: {problem}" + (f" ({context})" if context else "")
        raise InputError(message, source=path, line=None if mark is None else mark.line + 1) from None
    finally:
        loader.dispose()


def _line_of(root: yaml.Node | None, location: tuple[Any, ...]) -> int | None:
    """1-based line of the deepest YAML node on the key path `location` that exists."""
    node, line = root, None if root is None else root.start_mark.line + 1
    for part in location:
        child = None
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                if key_node.value == str(part):
                    child, line = value_node, key_node.start_mark.line + 1
                    break
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value):
            child = node.value[part]
            line = child.start_mark.line + 1
        if child is None:
            break
        node = child
    return line


_KNOWN_KEYS = {
    (): list(Grid.model_fields),
    ("algorithms",): list(AlgorithmEntry.model_fields),
    ("success",): list(SuccessThresholds.model_fields),
}


def _validation_error(error: ValidationError, path: Path, root: yaml.Node | None) -> InputError:
    first = error.errors()[0]
    location = tuple(first["loc"])
    key = ".".join(str(part) for part in location) or None
    message = first["msg"]
    if first["type"] == "extra_forbidden":
        parent = tuple(part for part in location[:-1] if not isinstance(part, int))
        message = "unknown key" + (f"; known keys: {', '.join(_KNOWN_KEYS[parent])}" if parent in _KNOWN_KEYS else "")
    elif first["type"] == "missing":
        message = "required key missing"
    elif first["type"] not in ("value_error",) and "input" in first and not isinstance(first["input"], dict | list):
        message += f" (found {first['input']!r})"
    message = message.removeprefix("Value error, ")
    if len(error.errors()) > 1:
        message += f" (and {len(error.errors()) - 1} more problem(s))"
    return InputError(message, source=path, line=_line_of(root, location), key=key)


def _grid_error(
    message: str,
    path: Path,
    root: yaml.Node | None,
    where: tuple[Any, ...],
    key: str,
    kind: type[SlambenchError] = InputError,
) -> SlambenchError:
    """An error at the entry `where` of the grid file, naming the file, the entry's line and the key path."""
    return kind(message, source=path, line=_line_of(root, where), key=key)


def _expanded_sweeps(grid: Grid, path: Path, root: yaml.Node | None) -> tuple[Grid, list[tuple[int, bool]]]:
    """The grid with every swept entry replaced by its combinations, and where each entry came from:
    (index in the file, whether it came from a sweep)."""
    from slambench.engine.sweeps import SweepError, expand_entry

    if all(entry.sweep is None for entry in grid.algorithms):
        return grid, [(index, False) for index in range(len(grid.algorithms))]
    entries: list[AlgorithmEntry] = []
    origins: list[tuple[int, bool]] = []
    for index, entry in enumerate(grid.algorithms):
        if entry.sweep is None:
            entries.append(entry)
            origins.append((index, False))
            continue
        try:
            expanded = expand_entry(entry.model_dump(), entry.name, entry.label, entry.sweep)
        except SweepError as error:
            where, key = ("algorithms", index, "sweep"), f"algorithms.{index}.sweep"
            raise _grid_error(str(error), path, root, where, key) from None
        entries.extend(AlgorithmEntry.model_validate(plain) for plain in expanded)
        origins.extend((index, True) for _ in expanded)
    return grid.model_copy(update={"algorithms": entries}), origins


def _check_algorithms(grid: Grid, origins: list[tuple[int, bool]], path: Path, root: yaml.Node | None) -> None:
    """Every entry can be built; labels are unique; no two entries are the same algorithm and parameters."""
    from slambench.algorithms.base import canonical_params, create

    labels: dict[str, str] = {}
    configurations: dict[str, str] = {}
    for entry, (index, swept) in zip(grid.algorithms, origins, strict=True):
        where = ("algorithms", index, "sweep") if swept else ("algorithms", index)
        key = f"algorithms.{index}" + (".sweep" if swept else "")
        try:
            create(entry.name, entry.params)
        except SlambenchError as error:
            raise _grid_error(error.message, path, root, where, key) from None
        if entry.label in labels:
            raise _grid_error(
                f"label {entry.label!r} is already used by {labels[entry.label]}; labels must be unique",
                path,
                root,
                where,
                key if swept else f"{key}.label",
            )
        labels[entry.label] = key
        # Compared after validation with the defaults filled in: `{}` and the defaults written out are one run.
        configuration = canonical_json({"name": entry.name, "params": canonical_params(entry.name, entry.params)})
        if configuration in configurations:
            raise _grid_error(
                f"the same algorithm and parameters as {configurations[configuration]} (label {entry.label!r})",
                path,
                root,
                where,
                key,
            )
        configurations[configuration] = key


def _resolved_maps(grid: Grid, path: Path, root: yaml.Node | None, base_dir: Path) -> list[dict[str, Any]]:
    """The map entries with absolute file paths, each loaded once to prove it usable."""
    from slambench.engine.truth import CheckedTruth, refuse_explicit
    from slambench.maps.suites import instances, is_suite, truth_mode
    from slambench.search.problem import load_problem

    resolved: list[dict[str, Any]] = []
    names: dict[str, int] = {}
    for index, entry in enumerate(grid.maps):
        where = ("maps", index)
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise _grid_error("a map entry needs a 'name'", path, root, where, f"maps.{index}")
        if name in names:
            raise _grid_error(
                f"map name {name!r} is already used by maps.{names[name]}; map names must be unique",
                path,
                root,
                where,
                f"maps.{index}.name",
            )
        names[name] = index
        entry = _absolute_paths(entry, base_dir)
        try:
            # The exact objective only builds a KD-tree: this proves each instance's map and scan usable,
            # cheaply, and leaves the parsed maps in load_problem's per-process cache for the runs. A suite
            # is built here (or read from the disk cache) once.
            for instance in instances(entry, base_dir, CheckedTruth()):
                load_problem(instance.entry, grid.problems[0], objective="exact", base_dir=base_dir)
            if truth_mode(entry) == "checked" and not is_suite(entry):
                refuse_explicit(name, instance.entry, base_dir)
        except SlambenchError as error:
            if error.source is not None:
                raise
            key = f"maps.{index}" if error.key in (None, "maps") else error.key
            key = _entry_key(key, name, index)
            raise _grid_error(error.message, path, root, where, key, kind=type(error)) from None
        except (ValueError, TypeError, OSError) as error:
            message = f"cannot load map {name!r}: {type(error).__name__}: {error}"
            raise _grid_error(message, path, root, where, f"maps.{index}") from None
        resolved.append(entry)
    return resolved


def _entry_key(key: str, name: str, index: int) -> str:
    """A source's key (maps.real.queries, maps.NAME.log) as the grid's (maps.0.queries)."""
    from slambench.maps import builtin_maps

    for prefix in {name, *builtin_maps()}:
        if key == f"maps.{prefix}" or key.startswith(f"maps.{prefix}."):
            return f"maps.{index}" + key[len(f"maps.{prefix}") :]
    return key


def _path_keys(entry: Mapping[str, Any]) -> tuple[str, ...]:
    """The keys of a map entry whose values are paths: a file map's or a log's FILE_KEYS; a bag and, when it is a
    map_server file rather than an OccupancyGrid topic, its `map` (maps.bags' rule: a .yaml or .yml name)."""
    if "bag" in entry:
        is_file = isinstance(entry.get("map"), str) and entry["map"].endswith((".yaml", ".yml"))
        return ("bag", "map") if is_file else ("bag",)
    return FILE_KEYS if "map" in entry or "log" in entry else ()


def _absolute_paths(entry: dict[str, Any], base_dir: Path) -> dict[str, Any]:
    keys = _path_keys(entry)
    if not keys:
        return dict(entry)
    entry = dict(entry)

    def absolute(value: str) -> str:
        return str((base_dir / Path(value).expanduser()).resolve())

    for key in keys:
        if isinstance(entry.get(key), str):
            entry[key] = absolute(entry[key])
    if isinstance(entry.get("scans"), list):
        entry["scans"] = [absolute(scan) if isinstance(scan, str) else scan for scan in entry["scans"]]
    return entry


# ---------------------------------------------------------------------------------------------- expansion


def expand(grid: Grid) -> list[RunSpec]:
    """The grid's runs, map x instance x problem x algorithm x seed, in that nesting order (a worker reuses a map).

    An algorithm entry's own `seeds` replace the grid's for it. Kernels nest between problems and algorithms.
    """
    specs = []
    for block in _run_blocks(grid):
        first: RunSpec | None = None
        for seed in block.seeds:
            run_id = block.run_id(seed)
            if first is None:
                first = RunSpec(run_id=run_id, seed=seed, **block.fields)
                specs.append(first)
            else:
                # The seeds of an entry differ in run_id and seed only (both already validated): a copy, not a
                # validation per run (a second per 20,000 runs).
                specs.append(first.model_copy(update={"run_id": run_id, "seed": seed}))
    return specs


def run_ids(grid: Grid) -> list[str]:
    """The run ids of `expand(grid)`, in its order, without building the RunSpecs (`slambench status`)."""
    return [block.run_id(seed) for block in _run_blocks(grid) for seed in block.seeds]


@dataclass(frozen=True)
class _RunBlock:
    """The runs of one (instance, problem, kernel, algorithm entry): its seeds, which alone tell its runs apart."""

    seeded: _SeededDigest
    seeds: list[int]
    fields: dict[str, Any]  # every RunSpec field but run_id and seed

    def run_id(self, seed: int) -> str:
        return self.seeded.digest(seed).hex()[:16]


def _run_blocks(grid: Grid) -> Iterator[_RunBlock]:
    from slambench.algorithms.base import algorithm_version, canonical_params, explicit_params
    from slambench.engine.truth import CheckedTruth
    from slambench.maps.suites import instances

    for map_entry in grid.maps:
        for instance in instances(map_entry, grid.base_dir, CheckedTruth()):
            computed_map = _map_contents(instance.entry)
            identity = map_identity(instance.entry)
            for problem, kernel_item in ((p, k) for p in grid.problems for k in grid.kernels):
                kernel = parse_kernel(kernel_item).spec()
                for algorithm in grid.algorithms:
                    computation = {
                        "map": computed_map,  # the instance's own entry: instances of a suite differ here
                        "problem": problem,
                        "algorithm": algorithm.name,
                        "params": explicit_params(algorithm.name, algorithm.params),
                        "population": grid.population,
                        "objective": grid.objective,
                    }
                    if grid.budget is not None:  # absent otherwise, so that grids without a budget keep their ids
                        computation["budget"] = grid.budget
                    stream_key = int.from_bytes(_digest(computation)[:16], "little")
                    version = algorithm_version(algorithm.name)
                    params = canonical_params(algorithm.name, algorithm.params)  # the same for every seed
                    run = {
                        **computation,
                        "map": identity,
                        "params": params,
                        "algorithm_version": version,
                        "instance": instance.id,
                        "label": algorithm.label,
                        "seed": _SEED_MARK,
                        "generations": grid.generations,
                        "success": grid.success.model_dump(),
                    }
                    if not grid.optimum:  # absent by default, so that the ids of grids that have it keep
                        run["optimum"] = False
                    if kernel["name"] != DEFAULT_KERNEL:  # absent for squared: today's ids are kept
                        run["kernel"] = kernel
                    if grid.time_budget_s is not None:  # it changes the result; absent, ids stay as they were
                        run["time_budget_s"] = grid.time_budget_s
                    fields = {
                        "stream_key": stream_key,
                        "grid_name": grid.name,
                        "map_label": str(map_entry["name"]),
                        "instance": instance.id,
                        "map_entry": instance.entry,
                        "base_dir": grid.base_dir,
                        "problem": problem,
                        "algorithm": algorithm.name,
                        "algorithm_version": version,
                        "label": algorithm.label,
                        "params": algorithm.params,
                        "population": grid.population,
                        "generations": grid.generations,
                        "budget": grid.budget,
                        "time_budget_s": grid.time_budget_s,
                        "timeout_s": grid.timeout_s,
                        "optimum": grid.optimum,
                        "objective": grid.objective,
                        "success": grid.success,
                        "kernel": kernel,
                    }
                    yield _RunBlock(_SeededDigest(run), list(algorithm.seeds or grid.seeds), fields)


def map_identity(entry: Mapping[str, Any]) -> dict[str, Any]:
    """What a run id knows of its map: the entry with file contents hashed and, for a built-in source, the
    generator version (`register_source(..., version=)`): a new generator gives new ids, as an edited file does."""
    from slambench.maps import source_version

    identity = _map_contents(entry)
    if "map" not in entry:
        version = source_version(str(entry.get("name")))
        if version is not None:
            identity["source_version"] = version
    return identity


def _map_contents(entry: Mapping[str, Any]) -> dict[str, Any]:
    """The map entry with each file path replaced by the sha256 of the file's bytes (the random stream's view)."""
    identity = dict(entry)
    for key in _path_keys(entry):
        if isinstance(entry.get(key), str):
            identity[key] = "sha256:" + _content_sha256(Path(entry[key]))
    return identity


def _content_sha256(path: Path) -> str:
    """A file's sha256; a folder's (a ROS 2 bag) over its files' relative names and bytes, in name order."""
    digest = hashlib.sha256()
    if not path.is_dir():
        digest.update(path.read_bytes())
        return digest.hexdigest()
    for member in sorted(p for p in path.rglob("*") if p.is_file()):
        digest.update(member.relative_to(path).as_posix().encode() + b"\0" + member.read_bytes())
    return digest.hexdigest()


def canonical_json(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False, default=str)


def _digest(value: Any) -> bytes:
    return hashlib.sha256(canonical_json(value).encode()).digest()


_SEED_MARK = "\x00seed\x00"  # stands for the seed in a run's identity while its canonical JSON is made


class _SeededDigest:
    """_digest of a run's identity for each seed, from one canonical JSON text: the identities of an entry's
    seeds differ in the seed only, and an int's JSON is its decimal text (tests pin the ids this gives)."""

    def __init__(self, run: dict[str, Any]) -> None:
        mark = json.dumps(_SEED_MARK)
        head, *rest = canonical_json(run).split(mark)
        if len(rest) != 1:
            raise ValueError("the seed mark must occur once in a run's identity")
        self._head, self._tail = head, rest[0]

    def digest(self, seed: int) -> bytes:
        if type(seed) is not int:  # bool is an int whose JSON is not its decimal text
            raise TypeError(f"a seed is an int, not {type(seed).__name__}")
        return hashlib.sha256(f"{self._head}{seed}{self._tail}".encode()).digest()
