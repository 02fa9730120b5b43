"""The optional extra `field`: the field's own libraries, imported on demand and refused in one line without it.

Methods that wrap a library (Open3D, small_gicp, OpenKarto's matcher, Nav2's AMCL) import it in their
constructor through `import_extra`, so that a grid naming such a method fails when it is loaded, with the
command that installs the extra, rather than in every run.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from slambench.errors import SlambenchError

EXTRA = "field"


def import_extra(module: str, methods: str) -> ModuleType:
    """The library `module`, or a one-line SlambenchError naming the extra that installs it for `methods`."""
    try:
        return importlib.import_module(module)
    except (ImportError, OSError) as error:  # OSError: a wheel whose system library is missing (libusb)
        raise SlambenchError(
            f'the {methods} need the optional extra {EXTRA!r}: pip install "slambench[{EXTRA}]" '
            f"(import {module} failed: {error})"
        ) from None
