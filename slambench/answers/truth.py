"""A log's poses checked against its data: each instance's reference pose, its offset, and the rule that refuses it.

A log's corrected pose is the ground truth every run of a log instance is scored against. It is checked here, not
replaced: the reference pose of an instance is the certified optimum (answers.optimum.reference_pose, bnb) of a
robust objective, the truncated squared distance with c = 0.3 m (REFERENCE_KERNEL), over the instance's own map and
query scan in a small box around the log's pose (REFERENCE_HALF_WIDTH: +-0.5 m, +-5 degrees). Truncated rather than
squared: points the regional map lacks (doors opened since, people, the held-out pass's own corridor) pull E's
minimum off a correct pose, and each such point costs at most c^2 under the truncation, whatever its distance.

The instance's offset is the reference pose against the log's pose (translation in metres, rotation in radians);
the rule refuses an instance when
- the reference pose lies on the small box's boundary (within the certificate's resolution, rho: 5 cm or 0.5
  degrees, of a face): the robust alignment did not converge inside, the box holds no minimum of its own; or
- its offset exceeds MAX_OFFSET_M or MAX_OFFSET_RAD (`truth_refused`), bounds set from the measured distribution of
  the offsets over the nine registered datasets and Killian (docs/instances.md, "A ground truth checked against the
  data": there the instance measures the log's error, not the methods). The report counts refusals with them.

A map entry's `truth:` option (its `truth_mode`, maps.entries) says what is done with the check: `log` (the
default of `real` and `log:` entries: only the offset columns are added) or `checked` (the default of registered
datasets and bags: a suite's rule skips refused candidates, a refused explicit `scan:` is an error). maps.suites
cannot solve for a reference pose, so every caller that expands a checked suite passes `CheckedTruth()` to
`instances`. Success is always measured against the log's pose.

The kernel and the solver are imported where a check is solved, so that the report, which only counts with the
bounds, does not load numba.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slambench.errors import InputError
from slambench.geometry import pose_errors
from slambench.maps.suites import capacity, instances
from slambench.search.kernels import parse_kernel

REFERENCE_KERNEL = parse_kernel({"name": "truncated", "c": 0.3})  # the robust kernel of the rule
REFERENCE_HALF_WIDTH = np.array([0.5, 0.5, math.radians(5.0)])
REFERENCE_RHO_M = 0.05  # the certificate's resolution (answers.optimum's defaults): the boundary's thickness
REFERENCE_RHO_DEG = 0.5
# The bounds on an instance's offset: the 95th percentile of the offsets measured over the logs' instances lies
# near them (docs/instances.md, "A ground truth checked against the data"); beyond, the instance is refused.
MAX_OFFSET_M = 0.3
MAX_OFFSET_RAD = math.radians(3.0)
CHECK_VERSION = "truth-1"  # bump when the rule changes: suites built under another rule are rebuilt


def truth_refused(offset_m: float, offset_rad: float) -> bool:
    """Whether the rule refuses an instance of these offsets. A reference pose on the small box's boundary lies at
    least 0.45 m or 4.5 degrees from the log's pose: beyond these bounds too."""
    return bool(offset_m > MAX_OFFSET_M or offset_rad > MAX_OFFSET_RAD)


@dataclass(frozen=True)
class TruthCheck:
    """The check of one instance: its reference pose, the offset from the log's pose, and the rule's verdict."""

    pose: np.ndarray  # (3,) the reference pose
    offset_m: float
    offset_rad: float
    on_boundary: bool  # the robust alignment did not converge inside the small box
    certified: bool

    @property
    def refused(self) -> bool:
        return self.on_boundary or truth_refused(self.offset_m, self.offset_rad)

    @property
    def reason(self) -> str:
        if self.on_boundary:
            return "the robust alignment reached the box's boundary"
        return f"the reference pose lies {self.offset_m:.3f} m / {math.degrees(self.offset_rad):.2f} deg from the log's"


def check_problem(problem: Any) -> TruthCheck:
    """The check of a problem's (map, scan, truth): the truth's box and kernel are the rule's, not the problem's."""
    from slambench.answers.optimum import reference_pose

    optimum = reference_pose(
        problem, REFERENCE_HALF_WIDTH, REFERENCE_KERNEL, rho_m=REFERENCE_RHO_M, rho_deg=REFERENCE_RHO_DEG
    )
    truth = np.asarray(problem.truth, dtype=float)
    translation, rotation = pose_errors(optimum.pose, truth)
    thickness = np.array([REFERENCE_RHO_M, REFERENCE_RHO_M, math.radians(REFERENCE_RHO_DEG)])
    on_boundary = bool(np.any(np.abs(np.abs(optimum.pose - truth) - REFERENCE_HALF_WIDTH) <= thickness))
    return TruthCheck(optimum.pose, float(translation), float(rotation), on_boundary, optimum.certified)


def check_instance(entry: dict[str, Any], base_dir: str | Path = ".") -> TruthCheck:
    """The check of one instance entry (a log's scan)."""
    from slambench.search.problem import load_problem

    return check_problem(load_problem(entry, "local", objective="exact", base_dir=base_dir))


@dataclass(frozen=True)
class CheckedTruth:
    """maps.suites' instance check for `truth: checked` suites: accepts the candidates the rule does not refuse.

    Every caller that expands a checked suite passes one (the grid's map resolution, the report's figures,
    `slambench maps show`), so all of them see the instances the runs were made on."""

    key: str = CHECK_VERSION

    def __call__(self, entry: dict[str, Any], base_dir: str | Path) -> bool:
        return not check_instance(entry, base_dir).refused


def refuse_explicit(name: str, entry: dict[str, Any], base_dir: str | Path) -> None:
    """A `truth: checked` entry naming one scan: an InputError when the rule refuses it."""
    check = check_instance(entry, base_dir)
    if check.refused:
        raise InputError(
            f"truth: checked refuses scan {entry.get('scan')} of {name}: {check.reason} "
            f"(offset {check.offset_m:.3f} m, {math.degrees(check.offset_rad):.2f} deg; "
            f"bounds {MAX_OFFSET_M} m, {math.degrees(MAX_OFFSET_RAD):.0f} deg); give 'truth: log' to run it",
            key=f"maps.{name}.truth",
        )


@dataclass(frozen=True)
class LogTruth:
    """The check over every usable candidate of a log (what `slambench maps --truth` lists)."""

    checked: int
    refused: int
    median_offset_m: float
    median_offset_rad: float


def log_truth(entry: dict[str, Any], base_dir: str | Path = ".") -> LogTruth:
    """The check of each usable candidate of a log's entry (its `queries:` set to the rule's capacity, as
    `truth: log`): each reference pose is solved once and cached on disk, so a second listing reads them."""
    base = {key: value for key, value in entry.items() if key not in ("queries", "query_seed", "truth")}
    largest = capacity(base, base_dir) or 0
    if largest == 0:
        return LogTruth(0, 0, math.nan, math.nan)
    every = instances({**base, "queries": largest, "truth": "log"}, base_dir)  # every candidate, none skipped
    checks = [check_instance(i.entry, base_dir) for i in every]
    return LogTruth(
        len(checks),
        sum(check.refused for check in checks),
        float(np.median([check.offset_m for check in checks])),
        float(np.median([check.offset_rad for check in checks])),
    )
