"""The algorithm contract and the registry of YAML names.

An algorithm is built in three stages and closed, in the spirit of pymoo and Nevergrad:

1. `Algorithm(**params)` only validates and stores the parameters (as given: the results folder
   records `algorithm.params`, and `registry.create(name, params)` rebuilds the same algorithm).
   Each class declares its parameters as a pydantic model `Params` (extra keys forbidden); a
   parameter whose default depends on the problem (PSO's vmax) is None until `setup`.
2. `setup(problem, rng, population=30)` creates all state (population, velocities, qubits...),
   spending no evaluations unless the method must (none of the paper's do). The population size
   comes from the grid, not from the parameters (ICP, a single-pose method, ignores it). `budget` is the
   run's evaluation budget when the grid gives one (`budget:`), else generations x population; a
   method that can use it (restarts, a switch between stages) plans with it, the others ignore it.
3. `step()` advances one generation (ICP: one iteration) and returns a StepReport: that generation's
   best and mean error, the best-so-far pose and error, and the cumulative evaluations. When the
   method has stopped early (ICP's tolerance) `finished` becomes True and the runner stops calling.
   One step spends at most one population of evaluations beyond what is left of the budget, so a run
   stopped at the first step that reaches the budget spends it to within one population.
4. `close()` releases what a run holds beyond its own objects (a method driven in a helper thread,
   `de`, ends that thread). The loop calls it when a run ends, however it ends; calling it twice, or
   on a run that already finished, does nothing.

`counts_evaluations` is False for a method that never evaluates E while it searches (Open3D's registration
pipelines optimise their own correspondences): its StepReports say 0 evaluations, the rows store `evaluations`
as null (it is compared in time only), and the E it reports at its poses is computed for the rows, uncounted.

Under a time budget (the grid's `time_budget_s`) the loop stops a run after the first step whose CPU time
brings the search's to the budget, so a run overruns it by at most one step. A method one of whose steps
can take far longer than a generation of the paper's methods (a whole registration in one call, a search
that cannot yield before it ends) declares `long_steps = True`: `slambench run` names it in a note when a
grid gives a time budget, and its `cpu_s` may exceed the budget by that step.

A method that computes in threads of its own (`de`'s scipy loop, driven from a helper thread) reports their
CPU seconds so far in `helper_cpu_s()` (0 by default): where the engine's clock counts only the run's thread
(a Dask worker thread, engine.cpu_time) it adds them, so that a run's cpu_s is the method's whole CPU time.

`population_method` is False for a method that searches from one pose at a time (ICP and its
restarts) or nests other methods (hybrid): those cannot be hybrid's global stage.

An algorithm sees only the Problem (bounds, `error(poses)` over a whole population) and one numpy
Generator; all randomness comes from that Generator, so a run is a pure function of its seed. A
method that uses no randomness at all (`deterministic`, bnb) gives the same run for every seed.

Every registered class declares `version`, a short string naming its behaviour: bump it whenever the same
parameters, problem and seed could give another result (a fixed bug, a changed operator). It is part of each
run's id and stored in the run row (`algorithm_version`), so a results folder never mixes runs of two
behaviours: runs of the old version are another grid's ("foreign") until `--force` replaces them. It is not
part of the random stream: a version bump alone leaves every draw as it was.

The registry fills from the modules listed in BUILTIN_MODULES below, from the
entry point group `slambench.algorithms` of installed packages, and from $SLAMBENCH_PLUGINS.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, SerializerFunctionWrapHandler, ValidationError, model_serializer

from slambench.errors import SlambenchError

if TYPE_CHECKING:  # an annotation only: listing a grid's run ids must not load the problem's machinery
    from slambench.search.problem import Problem


@dataclass(frozen=True)
class StepReport:
    best_error: float  # best error of this generation's population (the paper's curve)
    mean_error: float  # mean error of this generation's population
    best_so_far_error: float
    best_so_far_pose: np.ndarray  # (3,)
    evaluations: int  # cumulative, since setup


class AlgorithmParams(BaseModel):
    """Base of every algorithm's parameter model: unknown or mistyped parameters are refused.

    `added_later` names the options a method gained after runs of it were stored: at their default they are left
    out of the serialised parameters (so of a run's id), the rule engine.identity applies to grid keys, so that a
    grid that does not use them keeps its ids. Set one to any other value and it is written out like the rest.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)
    added_later: ClassVar[tuple[str, ...]] = ()

    @model_serializer(mode="wrap")
    def _added_later_left_out_at_default(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data = handler(self)
        for name in self.added_later:
            if name in data and getattr(self, name) == type(self).model_fields[name].default:
                del data[name]
        return data


class Algorithm(ABC):
    name: ClassVar[str]  # the YAML name, set by @register
    version: ClassVar[str]  # the behaviour version; see the module docstring
    Params: ClassVar[type[AlgorithmParams]] = AlgorithmParams
    population_method: ClassVar[bool] = True
    # True when every pose this method reports lies within the problem's box (binary codings do); a method
    # for which it depends on a parameter (pso's variant) overrides it with a property.
    stays_in_box: bool = False
    deterministic: ClassVar[bool] = False  # True: the rng changes nothing, every seed gives the same run
    counts_evaluations: ClassVar[bool] = True  # False: never evaluates E (Open3D); rows store evaluations null
    long_steps: ClassVar[bool] = False  # True: one step may overrun a time budget by far (module docstring)
    # True: starts from the prior's estimate (`problem.prior`, slambench.search.prior: a filter's initial Gaussian,
    # a matcher's window) rather than searching the box; refused on a truth-centred prior (the paper's boxes).
    takes_estimate: ClassVar[bool] = False
    # Set with `finished` by a method that stops because its next step would overrun the evaluation budget (csm,
    # bnb): the run was cut by the grid's limit, not done (its stop is `budget`, censored: engine.loop).
    budget_spent: bool = False

    def __init__(self, **params: Any) -> None:
        self.params = dict(params)
        self.config = validate_params(type(self), params)
        self.finished = False

    @abstractmethod
    def setup(
        self, problem: Problem, rng: np.random.Generator, population: int = 30, budget: int | None = None
    ) -> None: ...

    @abstractmethod
    def step(self) -> StepReport: ...

    def helper_cpu_s(self) -> float:
        """CPU seconds spent so far in threads this method started (none, for most methods)."""
        return 0.0

    def close(self) -> None:  # noqa: B027 (a hook: most methods hold nothing outside themselves)
        """Release what the run holds outside this object (nothing, for most methods)."""


def validate_params(cls: type[Algorithm], params: dict[str, Any]) -> AlgorithmParams:
    """The parameter model of `cls` from `params`, or a SlambenchError listing what is known."""
    try:
        return cls.Params(**params)
    except ValidationError as error:
        # A field spelt differently in YAML than in Python (hybrid's `global`) is listed as YAML spells it.
        known = ", ".join(
            f"{field.alias or name}={field.get_default(call_default_factory=True)!r}"
            for name, field in cls.Params.model_fields.items()
        )
        problems = "; ".join(
            f"{'.'.join(str(part) for part in item['loc']) or 'params'}: {item['msg']}" for item in error.errors()
        )
        raise SlambenchError(f"bad parameter for {cls.name!r}: {problems} (known: {known or 'none'})") from None


AlgorithmClass = TypeVar("AlgorithmClass", bound=type[Algorithm])
_REGISTRY: dict[str, type[Algorithm]] = {}


def register(name: str) -> Callable[[AlgorithmClass], AlgorithmClass]:
    """Class decorator: make `cls` available under the YAML name `name`; a duplicate name is refused."""

    def decorator(cls: AlgorithmClass) -> AlgorithmClass:
        if name in _REGISTRY:
            raise ValueError(f"algorithm name {name!r} is already registered (by {_REGISTRY[name].__name__})")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return decorator


def unregister(name: str) -> None:
    """Remove a name (for test doubles registered by tests)."""
    _REGISTRY.pop(name, None)


def registered() -> dict[str, type[Algorithm]]:
    load_algorithms()
    return dict(sorted(_REGISTRY.items()))


def algorithm_class(name: str) -> type[Algorithm]:
    """The class registered as `name`, or a SlambenchError listing the known names."""
    if name not in _REGISTRY:  # a built-in's own module first: `slambench status` needs no other (bnb's numba)
        module = f"slambench.algorithms.{_MODULE_OF.get(name, name.replace('-', '_'))}"
        if module in BUILTIN_MODULES:
            importlib.import_module(module)
    if name in _REGISTRY:
        return _REGISTRY[name]
    algorithms = registered()
    if name not in algorithms:
        raise SlambenchError(f"unknown algorithm {name!r}; known: {', '.join(algorithms)}")
    return algorithms[name]


def create(name: str, params: dict[str, Any] | None = None) -> Algorithm:
    """A new algorithm from its YAML name and parameters (as stored in the results)."""
    return algorithm_class(name)(**(params or {}))


def algorithm_version(name: str) -> str:
    """The behaviour version the class registered as `name` declares ("unversioned" for a plugin without one)."""
    return str(getattr(algorithm_class(name), "version", "unversioned"))


def canonical_params(name: str, params: dict[str, Any]) -> dict[str, Any]:
    """The parameters after validation, every default filled in (JSON values): what a run id knows of them."""
    return validate_params(algorithm_class(name), params).model_dump(mode="json")


def explicit_params(name: str, params: dict[str, Any]) -> dict[str, Any]:
    """The validated parameters that differ from their defaults: what the random stream knows of them.

    Dropping defaults (rather than filling them in) keeps the streams of grids written before parameters were
    canonicalised: `{}` was hashed as `{}` and still is.
    """
    return validate_params(algorithm_class(name), params).model_dump(mode="json", exclude_defaults=True)


# ------------------------------------------------------------------------------------- what fills the registry

ENTRY_POINT_GROUP = "slambench.algorithms"

BUILTIN_MODULES = (
    "slambench.algorithms.icp",
    "slambench.algorithms.sga",
    "slambench.algorithms.pso",
    "slambench.algorithms.qiga",
    "slambench.algorithms.gaqpr",
    "slambench.algorithms.random_search",
    "slambench.algorithms.cmaes",
    "slambench.algorithms.de",
    "slambench.algorithms.multistart_icp",
    "slambench.algorithms.hybrid",
    "slambench.algorithms.bnb",
    "slambench.algorithms.plicp",
    "slambench.algorithms.csm",
    "slambench.algorithms.mcl",
    "slambench.algorithms.open3d_registration",
    "slambench.algorithms.karto",
    "slambench.algorithms.gicp",
    "slambench.algorithms.nav2_amcl",
    "slambench.algorithms.mcl_seq",
    "slambench.algorithms.amcl_seq",
    "slambench.algorithms.relocalise_track",
)

_MODULE_OF = {
    "random": "random_search",
    "open3d-ransac": "open3d_registration",
    "open3d-fgr": "open3d_registration",
    "vgicp": "gicp",
    "amcl": "nav2_amcl",
    "mcl-seq": "mcl_seq",
    "amcl-seq": "amcl_seq",
    "relocalise-track": "relocalise_track",
}
_loaded = False


def load_algorithms() -> None:
    """Import the built-in method modules and the installed entry points (once; later calls do nothing)."""
    global _loaded
    if _loaded:
        return
    for module in BUILTIN_MODULES:
        importlib.import_module(module)
    from importlib.metadata import entry_points  # only when plugins are looked for: a slow import

    for point in entry_points(group=ENTRY_POINT_GROUP):
        try:
            point.load()
        except Exception as error:  # a broken plugin package is one line, not a traceback
            raise SlambenchError(
                f"cannot load algorithm plugin {point.name!r} ({point.value}) of the entry point group "
                f"{ENTRY_POINT_GROUP!r}: {type(error).__name__}: {error}"
            ) from None
    _loaded = True
