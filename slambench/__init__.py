"""slambench: benchmark pose-search algorithms on 2D laser scan-to-map localization.

`Problem` and `load_problem` are loaded on first use (module __getattr__): they pull in scipy and the
map sources, which `import slambench` and `slambench --help` should not pay for.
"""

from importlib.metadata import PackageNotFoundError, version
from typing import Any

try:
    __version__ = version("slambench")
except PackageNotFoundError:  # running from a source tree without an install
    __version__ = "0.0.0"

from slambench.errors import InputError, SlambenchError  # noqa: E402

_LAZY = {"Problem": "slambench.search.problem", "load_problem": "slambench.search.problem"}

__all__ = ["InputError", "Problem", "SlambenchError", "__version__", "load_problem"]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value  # looked up once
        return value
    raise AttributeError(f"module 'slambench' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
