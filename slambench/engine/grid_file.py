"""`load_grid(path)`: a grid file read and validated completely before anything runs.

Its YAML, its keys and types, its kernels (each parsed once into a Kernel, a swept item `{name: truncated,
sweep: {c: [0.1, 0.3]}}` expanded into one kernel per value, labels distinct), every algorithm (`create(name,
params)` must succeed; a `sweep:` entry stands for one entry per combination, slambench.engine.sweeps, so
grid.yaml, the runs and the analysis see plain entries) and every map (slambench.engine.grid_maps loads it, so a
missing or malformed file, an empty scan or a NaN fails here). Errors are SlambenchErrors naming the grid file,
the line and the key path (`algorithms.2.params`), or the map file and its line.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from slambench.engine.grid import AlgorithmEntry, Grid, SuccessThresholds
from slambench.engine.grid_maps import resolved_maps
from slambench.engine.grid_yaml import grid_error, line_of, read_yaml
from slambench.engine.identity import canonical_json
from slambench.engine.plugins import import_plugins
from slambench.engine.problems import SEQUENCE_KINDS
from slambench.engine.sweeps import SweepError, combinations, expand_entry
from slambench.errors import InputError, SlambenchError
from slambench.search.kernels import Kernel, KernelError, parse_kernel

TUNING_KEY = "tuning"  # a tuning file's own section (slambench.tuning): `slambench run` runs the grid beside it


def load_grid(path: str | Path) -> Grid:
    """Read, validate and resolve a grid file; any problem raises a SlambenchError naming file, line and key."""
    path = Path(path)
    data, root = read_yaml(path)
    if not isinstance(data, Mapping):
        found = "an empty file" if data is None else f"a {type(data).__name__}"
        raise InputError(f"a grid file is a mapping (name, seeds, generations, ...), found {found}", source=path)
    return grid_from_mapping({key: value for key, value in data.items() if key != TUNING_KEY}, path, root)


def grid_from_mapping(data: Mapping[str, Any], path: Path, root: yaml.Node | None) -> Grid:
    """A grid from a file's parsed mapping (`root`: the YAML node whose lines the errors name)."""
    _check_length_keys(data, path, root)
    if isinstance(data.get("kernels"), list) and data["kernels"]:  # else the model names what is wrong
        data = {**data, "kernels": _parsed_kernels(data["kernels"], path, root)}
    try:
        grid = Grid.model_validate(data)
    except ValidationError as error:
        raise _validation_error(error, path, root) from None
    import_plugins()
    _check_budget_multiple(grid, path, root)
    grid, origins = _expanded_sweeps(grid, path, root)
    _check_algorithms(grid, origins, path, root)
    base_dir = path.resolve().parent
    _check_priors(grid, path, root)
    grid = grid.model_copy(update={"maps": resolved_maps(grid, path, root, base_dir)})
    grid._base_dir = str(base_dir)
    return grid


def _check_priors(grid: Grid, path: Path, root: yaml.Node | None) -> None:
    """A method that starts from the prior's estimate (Algorithm.takes_estimate) never meets a local or tracking box
    centred on the truth (`prior: truth`, the paper's boxes): its estimate would be the answer (maps.priors)."""
    from slambench.algorithms.base import algorithm_class

    truth_centred = [
        (index, entry) for index, entry in enumerate(grid.maps) if isinstance(entry, Mapping) and _is_truth(entry)
    ]
    if not truth_centred:
        return
    for entry in grid.algorithms:
        problems = entry.problems if entry.problems is not None else grid.problems
        boxed = [problem for problem in problems if problem in ("local", "tracking")]
        if not boxed or not algorithm_class(entry.name).takes_estimate:
            continue
        map_index, map_entry = truth_centred[0]
        raise grid_error(
            f"{entry.name!r} takes an initial estimate, and map {map_entry['name']!r} has 'prior: truth' (its "
            f"{boxed[0]} box centred on the truth, the paper's): the estimate would be the answer; leave 'prior' out "
            f"(the box centred on a start drawn by rule, docs/instances.md) or give {entry.label!r} the problem "
            "global only",
            path,
            root,
            ("maps", map_index, "prior"),
            f"maps.{map_index}.prior",
        )


def _is_truth(entry: Mapping[str, Any]) -> bool:
    from slambench.maps.priors import prior_mode

    try:
        return prior_mode(entry) == "truth"
    except SlambenchError:
        return False  # a bad value is refused with its map, by resolved_maps


def _check_length_keys(data: Mapping[str, Any], path: Path, root: yaml.Node | None) -> None:
    """A run's length is `generations` or `budget` (not both), or a time budget alone; a sequential grid's run is
    its window (it may give none)."""
    given = [key for key in ("generations", "budget") if data.get(key) is not None]
    problems = data.get("problems")
    sequential = isinstance(problems, list) and any(problem in SEQUENCE_KINDS for problem in problems)
    if not given and data.get("time_budget_s") is None and not sequential:
        raise InputError(
            "required key missing (or give 'budget', evaluations per run, or 'time_budget_s', CPU seconds)",
            source=path,
            line=line_of(root, ()),
            key="generations",
        )
    if len(given) == 2:
        message = "give either 'generations' (steps per run) or 'budget' (evaluations per run), not both"
        raise InputError(message, source=path, line=line_of(root, ("budget",)), key="budget")


def _parsed_kernels(items: list[Any], path: Path, root: yaml.Node | None) -> list[Kernel]:
    """The grid's kernels, a swept item expanded; a bad one names `kernels.N[.param]`."""
    kernels: list[Kernel] = []
    labels: dict[str, str] = {}
    for index, item in enumerate(items):
        where = ("kernels", index)
        sweep = item.get("sweep") if isinstance(item, Mapping) else None
        if sweep is not None and not (
            isinstance(sweep, Mapping) and sweep and all(isinstance(v, list) and v for v in sweep.values())
        ):
            message = "a kernel's sweep is a mapping {parameter: [values...]}, each list non-empty"
            raise grid_error(message, path, root, (*where, "sweep"), f"kernels.{index}.sweep")
        base = {k: v for k, v in item.items() if k != "sweep"} if isinstance(item, Mapping) else item
        try:
            values = combinations(sweep) if sweep else [{}]
        except SweepError as error:
            raise grid_error(str(error), path, root, (*where, "sweep"), f"kernels.{index}.sweep") from None
        for combination in values:
            spec = {**base, **combination} if combination else base
            try:
                kernel = parse_kernel(spec)
            except KernelError as error:
                at_key = bool(error.key) and isinstance(item, Mapping)
                key = f"kernels.{index}" + (f".{error.key}" if at_key else "")
                inner = (*where, error.key) if at_key else where
                raise grid_error(str(error), path, root, inner, key) from None
            if kernel.label in labels:
                message = f"kernel {kernel.label!r} is already given by {labels[kernel.label]}; kernels must not repeat"
                raise grid_error(message, path, root, where, f"kernels.{index}")
            labels[kernel.label] = f"kernels.{index}"
            kernels.append(kernel)
    return kernels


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
        raise InputError(message, source=path, line=line_of(root, ("budget",)), key="budget")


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
    return InputError(message, source=path, line=line_of(root, location), key=key)


def _expanded_sweeps(grid: Grid, path: Path, root: yaml.Node | None) -> tuple[Grid, list[tuple[int, bool]]]:
    """The grid with every swept entry replaced by its combinations, and where each entry came from:
    (index in the file, whether it came from a sweep)."""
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
            raise grid_error(str(error), path, root, where, key) from None
        entries.extend(AlgorithmEntry.model_validate(plain) for plain in expanded)
        origins.extend((index, True) for _ in expanded)
    return grid.model_copy(update={"algorithms": entries}), origins


def _check_algorithms(grid: Grid, origins: list[tuple[int, bool]], path: Path, root: yaml.Node | None) -> None:
    """Every entry can be built; labels are unique; no two entries are the same algorithm and parameters."""
    from slambench.algorithms.base import canonical_params, create
    from slambench.algorithms.sequential import is_sequential

    labels: dict[str, str] = {}
    configurations: dict[str, str] = {}
    for entry, (index, swept) in zip(grid.algorithms, origins, strict=True):
        where = ("algorithms", index, "sweep") if swept else ("algorithms", index)
        key = f"algorithms.{index}" + (".sweep" if swept else "")
        try:
            algorithm = create(entry.name, entry.params)
        except SlambenchError as error:
            raise grid_error(error.message, path, root, where, key) from None
        if is_sequential(type(algorithm)) != grid.sequential:
            message = (
                f"{entry.name!r} localises from one scan: the problems tracking and kidnapped need a sequential "
                "method (mcl-seq, amcl-seq, relocalise-track)"
                if grid.sequential
                else f"{entry.name!r} localises from a sequence of scans: give it the problems tracking or kidnapped"
            )
            raise grid_error(message, path, root, where, f"{key}.name")
        if entry.label in labels:
            raise grid_error(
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
            raise grid_error(
                f"the same algorithm and parameters as {configurations[configuration]} (label {entry.label!r})",
                path,
                root,
                where,
                key,
            )
        configurations[configuration] = key
