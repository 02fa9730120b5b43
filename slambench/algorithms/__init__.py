"""Pose-search algorithms: the contract in base.py, one module per method, a registry of YAML names.

The registry (in base.py, with the contract) fills on first use (base.registered) from three places, each imported
once per process: BUILTIN_MODULES (one line per method module), the entry point group `slambench.algorithms` of
installed packages (each entry point names a module, or an object in it, that registers algorithms), and
$SLAMBENCH_PLUGINS (engine.plugins.import_plugins). A module that fails to import is one line naming it.

May import: search, maps, store, and the shared leaves (slambench.geometry, slambench.errors); an algorithm
sees a Problem and a numpy Generator, nothing of the engine.
"""

from __future__ import annotations

from slambench.algorithms.base import (
    BUILTIN_MODULES,
    ENTRY_POINT_GROUP,
    Algorithm,
    StepReport,
    create,
    load_algorithms,
    register,
    registered,
)

__all__ = [
    "BUILTIN_MODULES",
    "ENTRY_POINT_GROUP",
    "Algorithm",
    "StepReport",
    "create",
    "load_algorithms",
    "register",
    "registered",
]
