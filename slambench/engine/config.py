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
import os
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from pydantic import (
    ValidationError,
)

from slambench.engine.grid import AlgorithmEntry, Grid, RunSpec, SuccessThresholds
from slambench.engine.grid_maps import map_contents, map_identity, resolved_maps
from slambench.engine.grid_yaml import grid_error, line_of, read_yaml
from slambench.errors import InputError, SlambenchError
from slambench.search.kernels import DEFAULT_KERNEL, KernelError, parse_kernel

PLUGINS_VARIABLE = "SLAMBENCH_PLUGINS"


# ---------------------------------------------------------------------------------------------- loading


def load_grid(path: str | Path) -> Grid:
    """Read, validate and resolve a grid file; any problem raises a SlambenchError naming file, line and key."""
    path = Path(path)
    data, root = read_yaml(path)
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
    grid = grid.model_copy(update={"maps": resolved_maps(grid, path, root, base_dir)})
    grid._base_dir = str(base_dir)
    return grid


def _check_length_keys(data: Mapping[str, Any], path: Path, root: yaml.Node | None) -> None:
    """A run's length is `generations` or `budget` (not both), or a time budget alone."""
    given = [key for key in ("generations", "budget") if data.get(key) is not None]
    if not given and data.get("time_budget_s") is None:
        raise InputError(
            "required key missing (or give 'budget', evaluations per run, or 'time_budget_s', CPU seconds)",
            source=path,
            line=line_of(root, ()),
            key="generations",
        )
    if len(given) == 2:
        message = "give either 'generations' (steps per run) or 'budget' (evaluations per run), not both"
        raise InputError(message, source=path, line=line_of(root, ("budget",)), key="budget")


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
        raise InputError(message, source=path, line=line_of(root, ("budget",)), key="budget")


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
            raise grid_error(str(error), path, root, where, key) from None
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
            raise grid_error(error.message, path, root, where, key) from None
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
            computed_map = map_contents(instance.entry)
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
