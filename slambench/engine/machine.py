"""The machine a run ran on: its CPU model, its cores, and a calibration figure measured once per process.

CPU seconds compare only on one machine. Every run row names its machine (`machine_cpu`, `machine_cores`) and
carries `machine_calibration_s`: the CPU seconds this process took for a fixed reference workload, measured the
first time a row asks for it, so that `slambench report --per-reference-second` can divide a run's CPU seconds
by it and folders merged from two machines compare (slambench.analysis.machines).

The reference workload is fixed for good (a calibration must not move with slambench's own code): E, the sum
of squared nearest distances, at REFERENCE_EVALUATIONS poses of a 180-point scan in a 10 m x 6 m room sampled
every 5 cm (800 map points), through scipy's KD-tree on one thread, the exact objective's reference; the least
of REFERENCE_REPEATS timings (the run's own clock, engine.cpu_time), so a moment of contention is not kept.
"""

from __future__ import annotations

import functools
import os
import platform
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from slambench.engine.cpu_time import cpu_clock

REFERENCE_EVALUATIONS = 1000
REFERENCE_REPEATS = 2
CPUINFO = Path("/proc/cpuinfo")


@dataclass(frozen=True)
class Machine:
    cpu: str
    cores: int
    calibration_s: float

    def columns(self) -> dict[str, object]:
        return {"machine_cpu": self.cpu, "machine_cores": self.cores, "machine_calibration_s": self.calibration_s}


def cpu_model(cpuinfo: Path = CPUINFO) -> str:
    """The CPU's model name (Linux's /proc/cpuinfo), else what the platform says, else "unknown"."""
    try:
        for line in cpuinfo.read_text(errors="replace").splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Hardware", "Processor") and value.strip():
                return " ".join(value.split())
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def reference_workload() -> float:
    """E at the reference poses (their sum): the fixed workload the calibration times."""
    from scipy.spatial import cKDTree  # imported on use: scipy is slow to import (`slambench status`)

    side = np.linspace(0.0, 1.0, 201)[:-1]
    zero = np.zeros_like(side)
    room = np.concatenate(
        [
            np.column_stack([10.0 * side, zero]),
            np.column_stack([zero + 10.0, 6.0 * side]),
            np.column_stack([10.0 - 10.0 * side, zero + 6.0]),
            np.column_stack([zero, 6.0 - 6.0 * side]),
        ]
    )
    rng = np.random.default_rng(0)
    bearings = np.linspace(-np.pi, np.pi, 180, endpoint=False)
    scan = np.column_stack([np.cos(bearings), np.sin(bearings)]) * rng.uniform(1.0, 4.0, (180, 1))
    count = REFERENCE_EVALUATIONS
    poses = np.column_stack([rng.uniform(2, 8, count), rng.uniform(2, 4, count), rng.uniform(-np.pi, np.pi, count)])
    cos, sin = np.cos(poses[:, 2:3]), np.sin(poses[:, 2:3])
    world_x = cos * scan[:, 0] - sin * scan[:, 1] + poses[:, 0:1]
    world_y = sin * scan[:, 0] + cos * scan[:, 1] + poses[:, 1:2]
    distances, _ = cKDTree(room).query(np.column_stack([world_x.ravel(), world_y.ravel()]), workers=1)
    return float(np.sum(distances**2))


def calibrate() -> float:
    """CPU seconds of the reference workload on this machine, now: the least of REFERENCE_REPEATS timings."""
    clock = cpu_clock()
    timings = []
    for _ in range(REFERENCE_REPEATS):
        started = clock()
        reference_workload()
        timings.append(clock() - started)
    return max(min(timings), 1e-9)


@functools.cache
def this_machine() -> Machine:
    """The machine of this process, its calibration measured on the first call (once per process)."""
    return Machine(cpu=cpu_model(), cores=os.cpu_count() or 1, calibration_s=calibrate())
