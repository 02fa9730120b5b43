"""A run's identity: `expand(grid)` (the RunSpecs), `run_ids(grid)`, and the hashing they share.

- `run_id` is the first 16 hex digits of the sha256 of the canonical JSON of everything that could change a
  stored run row: the instance's map entry (file paths replaced by the sha256 of the files' contents, so the id
  is the same on any machine and changes when a file does; a built-in source's generator version) and its
  instance id, the problem, the algorithm's registry name, behaviour version (`Algorithm.version`), label and
  parameters after validation with every default filled in (so `{}` and the defaults written out are one run),
  the seed, population, generations, budget, time budget, objective, success thresholds, whether the optimum
  is computed, the kernel, and for the local and tracking problems the rule that drew their box
  (maps.priors.prior_identity: none for a truth-centred box, so the runs made before the rule keep their ids).
  An entry's `prior` and `prior_seed` keys are left out of the map's part: they change the local box only. The
  grid's name and the folder the grid file lives in are not part of it.
- The run's Generator is `default_rng(SeedSequence(entropy=seed, spawn_key=(stream_key,)))` where `stream_key`
  is derived (sha256) from the computation alone: the instance's map entry (file contents hashed, no versions),
  problem, algorithm name, the parameters that differ from their defaults, population, objective and budget
  (which methods with restarts or stages plan with). Label, success thresholds, generations, the time budget (no
  method plans with it: a run stopped by it is a prefix of the run without it) and versions are left out on
  purpose: renaming a label gives bit-identical numbers, a run with more generations extends the shorter run
  exactly, and a new version changes a run's id, not its random numbers. The kernel is left out too: the runs
  of one seed under every kernel draw the same random numbers (the same ICP starts, the same first
  populations), a paired comparison of the kernels.
- A key at its default is left out of both (`LEFT_OUT_AT_DEFAULT`, applied by `without_defaults`): a key added
  to the grid keeps the ids of every grid that does not use it.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from slambench.engine.grid import Grid, RunSpec
from slambench.engine.grid_maps import map_contents, map_identity
from slambench.search.kernels import SQUARED_KERNEL

# The identity keys that are left out while at their default (no budget, no time budget, the optimum computed,
# the squared kernel), so that the ids of grids written before the key existed stay as they were.
LEFT_OUT_AT_DEFAULT: dict[str, Any] = {
    "budget": None,
    "time_budget_s": None,
    "optimum": True,
    "kernel": SQUARED_KERNEL.spec(),
    "prior": None,
}
# The problems whose box is the prior's (maps.priors): their ids name the rule that drew it.
PRIOR_PROBLEMS = ("local", "tracking")


def without_defaults(identity: dict[str, Any]) -> dict[str, Any]:
    """`identity` without the keys of LEFT_OUT_AT_DEFAULT that hold their default."""
    return {
        key: value
        for key, value in identity.items()
        if key not in LEFT_OUT_AT_DEFAULT or value != LEFT_OUT_AT_DEFAULT[key]
    }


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
    from slambench.answers.truth import CheckedTruth
    from slambench.maps.priors import prior_identity
    from slambench.maps.suites import instances

    # Per algorithm entry, the same for every instance, problem, kernel and seed.
    explicit = [explicit_params(algorithm.name, algorithm.params) for algorithm in grid.algorithms]
    canonical = [canonical_params(algorithm.name, algorithm.params) for algorithm in grid.algorithms]
    versions = [algorithm_version(algorithm.name) for algorithm in grid.algorithms]
    for map_entry in grid.maps:
        for instance in instances(map_entry, grid.base_dir, CheckedTruth()):
            computed_map = map_contents(instance.entry)
            identity = map_identity(instance.entry)
            prior = prior_identity(instance.entry)
            for problem, kernel in ((p, k) for p in grid.problems for k in grid.kernels):
                for index, algorithm in enumerate(grid.algorithms):
                    if algorithm.problems is not None and problem not in algorithm.problems:
                        continue
                    computation = without_defaults(
                        {
                            "map": computed_map,  # the instance's own entry: instances of a suite differ here
                            "problem": problem,
                            "algorithm": algorithm.name,
                            "params": explicit[index],
                            "population": grid.population,
                            "objective": grid.objective,
                            "budget": grid.budget,
                        }
                    )
                    stream_key = int.from_bytes(_digest(computation)[:16], "little")
                    run = without_defaults(
                        {
                            **computation,
                            "map": identity,
                            "params": canonical[index],
                            "algorithm_version": versions[index],
                            "instance": instance.id,
                            "label": algorithm.label,
                            "seed": _SEED_MARK,
                            "generations": grid.generations,
                            "success": grid.success.model_dump(),
                            "optimum": grid.optimum,
                            "kernel": kernel.spec(),
                            "time_budget_s": grid.time_budget_s,
                            "prior": prior if problem in PRIOR_PROBLEMS else None,
                        }
                    )
                    fields = {
                        "stream_key": stream_key,
                        "grid_name": grid.name,
                        "map_label": str(map_entry["name"]),
                        "instance": instance.id,
                        "map_entry": instance.entry,
                        "base_dir": grid.base_dir,
                        "problem": problem,
                        "algorithm": algorithm.name,
                        "algorithm_version": versions[index],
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
