"""rho(d) of every kernel as one compiled function, for the compiled objectives and bounds (field, bnb).

It lives apart from slambench.search.kernels so that parsing and labelling kernels (a grid, `slambench status`)
does not load numba.
"""

from __future__ import annotations

import math

from numba import njit

from slambench.search.kernels import CAUCHY, HUBER, SQUARED, TRUNCATED


@njit(cache=True, nogil=True)
def rho_at(d, code, constants):  # pragma: no cover - compiled
    """rho(d) of the kernel `code` with its `constants` (Kernel.code, Kernel.constants), as Kernel.rho."""
    if code == SQUARED:
        return d * d
    if code == TRUNCATED:
        m = min(d, constants[0])
        return m * m
    if code == HUBER:
        delta = constants[0]
        return d * d if d <= delta else delta * (2.0 * d - delta)
    if code == CAUCHY:
        c = constants[0]
        return c * c * math.log1p((d / c) ** 2)
    return -math.log1p(constants[0] * math.expm1(-(d * d) * constants[1]))
