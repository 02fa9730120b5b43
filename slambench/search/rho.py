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


@njit(cache=True, nogil=True)
def weight_at(d, code, constants):  # pragma: no cover - compiled
    """rho'(d) / (2 d), the IRLS weight of the kernel `code` (Kernel.weight): 1 for squared, the limit at d = 0."""
    if code == SQUARED:
        return 1.0
    if code == TRUNCATED:
        return 1.0 if d <= constants[0] else 0.0
    if code == HUBER:
        return 1.0 if d <= constants[0] else constants[0] / d
    if code == CAUCHY:
        return 1.0 / (1.0 + (d / constants[0]) ** 2)
    decay = math.exp(-(d * d) * constants[1])
    return constants[0] * constants[1] * decay / (1.0 + constants[0] * (decay - 1.0))
