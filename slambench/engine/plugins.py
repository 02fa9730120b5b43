"""Plugins: $SLAMBENCH_PLUGINS="pkg.module,other.module" names modules to import before a grid is validated and
in every worker process, so that the algorithms (or map sources) they register can be used in grid files.

Installed packages can also declare algorithms in the entry point group `slambench.algorithms`.
"""

from __future__ import annotations

import importlib
import os

from slambench.errors import SlambenchError

PLUGINS_VARIABLE = "SLAMBENCH_PLUGINS"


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
