"""The grid's pydantic models: a grid file's keys and types (`Grid`, `AlgorithmEntry`, `SuccessThresholds`) and
`RunSpec`, everything one run needs. Reading and validating a file is slambench.engine.grid_file's job, a run's
identity slambench.engine.identity's.

A kernel is held as the parsed `Kernel` value (slambench.search.kernels), dumped as its canonical dict.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PlainSerializer,
    PlainValidator,
    PrivateAttr,
    StrictInt,
    field_validator,
    model_validator,
)

from slambench.engine.problems import SEQUENCE_KINDS
from slambench.search.kernels import SQUARED_KERNEL, Kernel, parse_kernel
from slambench.search.objective import DEFAULT_OBJECTIVE, check_objective

NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]*$"  # a grid name is a folder name under results/

# A Kernel field: a Kernel passes as it is, a name or mapping (grid.yaml, a grid built in code) is parsed once.
KernelValue = Annotated[Kernel, PlainValidator(parse_kernel), PlainSerializer(Kernel.spec, return_type=dict)]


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

    `seeds` replaces the grid's seeds for this algorithm (a deterministic method such as `bnb` needs one);
    `problems` (some of the grid's) restricts it to those (a method too slow for the others under the grid's
    stopping rule); neither is part of a run's id.
    `sweep` ({param: [values...]}) makes it one entry per combination (slambench.engine.sweeps; load_grid expands
    it, so a loaded grid's entries have none, and grid.yaml lists the combinations).
    """

    name: str = Field(min_length=1)
    label: str = Field(min_length=1)
    params: dict[str, Any] = Field(default_factory=dict)
    seeds: list[StrictInt] | None = Field(None, min_length=1)
    problems: list[Literal["local", "global", "tracking", "kidnapped"]] | None = Field(None, min_length=1)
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
    # Poses per generation of a population method; a sequential grid (problems tracking, kidnapped) needs none.
    population: StrictInt | None = Field(None, gt=0)
    timeout_s: float | None = Field(None, gt=0, allow_inf_nan=False)  # per run: a run past it is stored as failed
    # The certified optimum E* of each (instance, problem), computed once by bnb and cached: the optimum_* and
    # outcome columns of the run rows. False leaves them null (and skips the branch and bound).
    optimum: bool = True
    objective: str = DEFAULT_OBJECTIVE  # a name registered in slambench.search.objective.OBJECTIVES
    maps: list[dict[str, Any]] = Field(min_length=1)
    problems: list[Literal["local", "global", "tracking", "kidnapped"]] = Field(min_length=1)
    # load_grid parses the file's items (a name or {name, params..., sweep}), a swept item expanded
    kernels: list[KernelValue] = Field(default_factory=lambda: [SQUARED_KERNEL], min_length=1)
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

    @property
    def sequential(self) -> bool:
        """Whether the grid's problems are sequential (tracking, kidnapped): a run is a window of a log's scans,
        and neither a population nor a stopping rule applies (a sequential method's budgets are per scan)."""
        return any(problem in SEQUENCE_KINDS for problem in self.problems)

    @model_validator(mode="after")
    def _generations_or_budget(self) -> Grid:
        if self.sequential:
            if any(problem not in SEQUENCE_KINDS for problem in self.problems):
                raise ValueError(
                    "a grid's problems are single-scan (local, global) or sequential (tracking, kidnapped), not both"
                )
            if self.population is None:  # frozen model: the derived value is set once
                object.__setattr__(self, "population", 1)
            return self
        if self.population is None:
            raise ValueError("give 'population' (poses per generation)")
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

    @model_validator(mode="after")
    def _algorithm_problems(self) -> Grid:
        for entry in self.algorithms:
            unknown = [problem for problem in entry.problems or () if problem not in self.problems]
            if unknown:
                raise ValueError(
                    f"algorithm {entry.label!r}: problems {unknown} are not among the grid's {self.problems}"
                )
        return self

    @property
    def base_dir(self) -> str:
        return self._base_dir

    def resolved(self) -> dict[str, Any]:
        """The grid as plain data (seeds listed, labels filled in, absolute file paths): grid.yaml.

        With a budget, the derived `generations` is left out, so that grid.yaml loads again as a grid; so are a
        time budget and `generations` when not given, and the default `kernels` ([squared]), so that grid.yaml of
        a grid without them is unchanged.
        """
        exclude = set()
        if self.budget is not None or self.generations is None:
            exclude.add("generations")
        if self.time_budget_s is None:  # grid.yaml of grids without it stays as it was
            exclude.add("time_budget_s")
        if self.kernels == [SQUARED_KERNEL]:
            exclude.add("kernels")
        resolved = self.model_dump(mode="json", exclude=exclude or None)
        for entry in resolved["algorithms"]:  # grid.yaml of entries without `problems` stays as it was
            if entry.get("problems") is None:
                entry.pop("problems", None)
        return resolved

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
    optimum: bool  # fill the optimum_* and outcome columns (slambench.answers.optimum)
    objective: str
    success: SuccessThresholds
    kernel: KernelValue = SQUARED_KERNEL

    @property
    def kernel_label(self) -> str:
        """The kernel's label in rows (`squared`, `truncated-0.3`)."""
        return self.kernel.label

    def rng(self) -> np.random.Generator:
        return np.random.default_rng(np.random.SeedSequence(entropy=self.seed, spawn_key=(self.stream_key,)))

    @property
    def cell(self) -> str:
        """A human name: map/problem[/kernel]/label/seed (the kernel when it is not squared)."""
        where = self.map_label if self.instance == self.map_label else f"{self.map_label}/{self.instance}"
        kernel = "" if self.kernel == SQUARED_KERNEL else f"/{self.kernel_label}"
        return f"{where}/{self.problem}{kernel}/{self.label}/seed {self.seed}"
