"""slambench: benchmark pose-search algorithms on 2D laser scan-to-map localization.

`Problem`, `load_problem` and `__version__` are loaded on first use (module __getattr__): they pull in scipy,
the map sources and importlib.metadata, which `import slambench`, `--help` and `status` should not pay for.
"""

from typing import Any

from slambench.errors import InputError, SlambenchError

_LAZY = {"Problem": "slambench.search.problem", "load_problem": "slambench.search.problem"}

__all__ = ["InputError", "Problem", "SlambenchError", "__version__", "load_problem"]


def __getattr__(name: str) -> Any:
    if name == "__version__":  # read from the installed metadata on first use: importlib.metadata is slow to import
        from importlib.metadata import PackageNotFoundError, version

        try:
            value = version("slambench")
        except PackageNotFoundError:  # running from a source tree without an install
            value = "0.0.0"
        globals()["__version__"] = value
        return value
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # looked up once
        return value
    raise AttributeError(f"module 'slambench' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
