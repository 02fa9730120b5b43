"""The objective's kernel: E(q) = sum over the scan points of rho(d), d the distance to the nearest map point.

- `squared`: rho(d) = d^2, the paper's E, the default everywhere;
- `truncated` (c, metres): rho(d) = min(d, c)^2;
- `huber` (delta, metres): d^2 for d <= delta, else delta (2 d - delta);
- `cauchy` (c, metres): c^2 log(1 + (d / c)^2);
- `likelihood` (z_hit, z_rand, sigma_hit, max_range): AMCL's likelihood field model (Thrun et al.,
  Probabilistic Robotics 6.4; Nav2's defaults z_hit 0.5, z_rand 0.5, sigma_hit 0.2),
  rho(d) = -log(z_hit exp(-d^2 / (2 sigma^2)) + z_rand / max_range) with the constant dropped so that
  rho(0) = 0, i.e. -log1p(w expm1(-d^2 / (2 sigma^2))), w = z_hit / (z_hit + z_rand / max_range). Without
  `max_range` the map entry's sensor range is used (`resolved`).

Properties every backend relies on (tests/search/test_kernels.py checks them):
- rho is non-decreasing in d with rho(0) = 0: the distance field answers every kernel unchanged, and a
  rigorous lower bound of d over a node of bnb gives a rigorous lower bound of rho(d);
- rho(lambda d) <= lambda^2 rho(d) for lambda >= 1 (each rho is a concave function of d^2): a distance
  overestimated by the field by a factor lambda overestimates rho by at most lambda^2, so the field's relative
  error promise on E holds under every kernel;
- `weight(d)` = rho'(d) / (2 d), the weights of iteratively reweighted least squares (ICP): 1 everywhere for
  `squared`, so the weighted ICP is the plain one.

A kernel is `Kernel` (frozen, hashable), parsed once, at the grid's edge, from a `kernels:` item by
`parse_kernel` (a name or a mapping {name: truncated, c: 0.3}); everything downstream takes the value: its
`label` (`squared`, `truncated-0.3`, `likelihood`, `likelihood-sigma_hit0.1`) names it in rows, its `spec()` is
the canonical dict that run ids and caches hash. Compiled code gets `code` and `constants` and calls
`slambench.search.rho.rho_at(d, code, constants)`, kept apart so that parsing a grid does not load numba.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from slambench.store.schema import DEFAULT_KERNEL

SQUARED, TRUNCATED, HUBER, CAUCHY, LIKELIHOOD = range(5)
# name -> (code, {parameter: default}); None: no default (the map's, for likelihood's max_range)
KERNELS: dict[str, tuple[int, dict[str, float | None]]] = {
    "squared": (SQUARED, {}),
    "truncated": (TRUNCATED, {"c": 0.3}),
    "huber": (HUBER, {"delta": 0.3}),
    "cauchy": (CAUCHY, {"c": 0.3}),
    "likelihood": (LIKELIHOOD, {"z_hit": 0.5, "z_rand": 0.5, "sigma_hit": 0.2, "max_range": None}),
}
DEFAULT_MAX_RANGE_M = 30.0  # likelihood's max_range when neither the kernel nor the map entry gives one


class KernelError(ValueError):
    """A kernel spec that is not valid; `key` is the parameter at fault (None: the spec or its name)."""

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Kernel:
    """A validated kernel: its name and every parameter (defaults filled in, sorted by name)."""

    name: str = DEFAULT_KERNEL
    params: tuple[tuple[str, float | None], ...] = ()

    @property
    def code(self) -> int:
        return KERNELS[self.name][0]

    @property
    def is_squared(self) -> bool:
        return self.name == "squared"

    def param(self, key: str) -> float | None:
        return dict(self.params)[key]

    @property
    def label(self) -> str:
        """`squared`, `truncated-0.3`; several parameters: only those off their defaults, `-key<value>` each."""
        defaults = KERNELS[self.name][1]
        if len(defaults) == 1:
            return f"{self.name}-{_number(self.params[0][1])}"
        changed = [f"{key}{_number(value)}" for key, value in self.params if value != defaults[key]]
        return "-".join([self.name, *changed])

    def spec(self) -> dict[str, Any]:
        """The canonical dict, as a grid would give it: {name: ..., parameter: value, ...} (unset ones left out);
        what run ids, grid.yaml and caches hold of a kernel."""
        return {"name": self.name, **{key: value for key, value in self.params if value is not None}}

    def resolved(self, max_range: float | None) -> Kernel:
        """This kernel with likelihood's missing max_range set from the map (else DEFAULT_MAX_RANGE_M)."""
        if self.name != "likelihood" or self.param("max_range") is not None:
            return self
        value = float(max_range) if max_range is not None and max_range > 0 else DEFAULT_MAX_RANGE_M
        return Kernel(self.name, tuple((k, value if k == "max_range" else v) for k, v in self.params))

    @property
    def constants(self) -> np.ndarray:
        """The float64 constants of `rho_at` (unused entries 0)."""
        out = np.zeros(3)
        if self.name in ("truncated", "cauchy"):
            out[0] = self.param("c")
        elif self.name == "huber":
            out[0] = self.param("delta")
        elif self.name == "likelihood":
            z_hit, z_rand, sigma = self.param("z_hit"), self.param("z_rand"), self.param("sigma_hit")
            max_range = self.param("max_range") or DEFAULT_MAX_RANGE_M
            floor = z_rand / max_range
            out[0] = z_hit / (z_hit + floor)  # w
            out[1] = 1.0 / (2.0 * sigma * sigma)
        return out

    def rho(self, distances: np.ndarray) -> np.ndarray:
        """rho of each distance (any shape); `squared` is np.square itself (the paper's E to the bit)."""
        d = np.asarray(distances, dtype=float)
        if self.is_squared:
            return np.square(d)
        p = self.constants
        if self.name == "truncated":
            return np.square(np.minimum(d, p[0]))
        if self.name == "huber":
            return np.where(d <= p[0], np.square(d), p[0] * (2.0 * d - p[0]))
        if self.name == "cauchy":
            return p[0] * p[0] * np.log1p(np.square(d / p[0]))
        return -np.log1p(p[0] * np.expm1(-np.square(d) * p[1]))

    def weight(self, distances: np.ndarray) -> np.ndarray:
        """rho'(d) / (2 d): IRLS weights (1 for `squared`; the limit d -> 0 at d = 0)."""
        d = np.asarray(distances, dtype=float)
        if self.is_squared:
            return np.ones_like(d)
        p = self.constants
        if self.name == "truncated":
            return (d <= p[0]).astype(float)
        if self.name == "huber":
            return np.where(d <= p[0], 1.0, p[0] / np.maximum(d, p[0]))
        if self.name == "cauchy":
            return 1.0 / (1.0 + np.square(d / p[0]))
        # rho'(d) = w e^{-u} 2 d k / (1 + w (e^{-u} - 1)), u = k d^2, k = 1 / (2 sigma^2)
        decay = np.exp(-np.square(d) * p[1])
        return p[0] * p[1] * decay / (1.0 + p[0] * (decay - 1.0))


def _number(value: float | None) -> str:
    return "map" if value is None else f"{value:g}"


def parse_kernel(spec: Any) -> Kernel:
    """A Kernel from a grid's item: a name (`truncated`) or a mapping {name: truncated, c: 0.3}; else KernelError."""
    if isinstance(spec, Kernel):
        return spec
    if isinstance(spec, str):
        spec = {"name": spec}
    if not isinstance(spec, Mapping):
        raise KernelError(f"a kernel is a name or a mapping with a 'name', found {type(spec).__name__}")
    name = spec.get("name")
    if name not in KERNELS:
        known = ", ".join(KERNELS)
        raise KernelError(f"unknown kernel {name!r}; known: {known}", key="name")
    defaults = KERNELS[name][1]
    unknown = sorted(set(spec) - {"name"} - set(defaults))
    if unknown:
        known = ", ".join(defaults) or "none"
        raise KernelError(f"unknown parameter {unknown[0]!r} of kernel {name!r}; known: {known}", key=unknown[0])
    params: dict[str, float | None] = {}
    for key, default in defaults.items():
        value = spec.get(key, default)
        if value is not None:
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
                raise KernelError(f"kernel {name!r}: {key} must be a finite number (found {value!r})", key=key)
            value = float(value)
            least_ok = value >= 0.0 if key == "z_rand" else value > 0.0
            if not least_ok:
                bound = "at least 0" if key == "z_rand" else "greater than 0"
                raise KernelError(f"kernel {name!r}: {key} must be {bound} (found {value:g})", key=key)
        params[key] = value
    if name == "likelihood" and params["z_rand"] == 0.0:
        raise KernelError("kernel 'likelihood': z_rand must be greater than 0 (found 0)", key="z_rand")
    return Kernel(name, tuple(sorted(params.items())))


SQUARED_KERNEL = Kernel()
