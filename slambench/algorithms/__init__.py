"""Pose-search algorithms: the contract in base.py, one module per method, a registry of YAML names.

The registry fills on first use (base.registered) from three places, each imported once per process:
BUILTIN_MODULES below (one line per method module), the entry point group `slambench.algorithms` of
installed packages (each entry point names a module, or an object in it, that registers algorithms), and
$SLAMBENCH_PLUGINS (config.import_plugins). A module that fails to import is one line naming it.
"""

from __future__ import annotations

import importlib
from importlib.metadata import entry_points

from slambench.algorithms.base import Algorithm, StepReport, create, register, registered
from slambench.errors import SlambenchError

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
)

__all__ = ["BUILTIN_MODULES", "Algorithm", "StepReport", "create", "load_algorithms", "register", "registered"]

_loaded = False


def load_algorithms() -> None:
    """Import the built-in method modules and the installed entry points (once; later calls do nothing)."""
    global _loaded
    if _loaded:
        return
    for module in BUILTIN_MODULES:
        importlib.import_module(module)
    for point in entry_points(group=ENTRY_POINT_GROUP):
        try:
            point.load()
        except Exception as error:  # a broken plugin package is one line, not a traceback
            raise SlambenchError(
                f"cannot load algorithm plugin {point.name!r} ({point.value}) of the entry point group "
                f"{ENTRY_POINT_GROUP!r}: {type(error).__name__}: {error}"
            ) from None
    _loaded = True
