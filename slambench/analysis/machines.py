"""The machines of a folder's runs: which ran each cell, whether their speeds compare, and CPU seconds in units of
the reference workload.

Every run row names its machine (`machine_cpu`, `machine_cores`) and the CPU seconds its process took for the fixed
reference workload (`machine_calibration_s`, slambench.engine.machine); rows stored before slambench recorded
them have nulls there ("unknown"; analysis.load fills the columns of such rows).
- `machine_table`: per (map, problem) and machine, the runs and their calibrations' minimum, median and maximum;
  a row is `flagged` when its machine's calibrations spread by more than CALIBRATION_TOLERANCE (the slowest
  process over the fastest: processes of one machine model need not run at one speed), or the medians of the
  cell's machines differ by more than that;
- `per_reference_seconds`: every CPU-seconds column of the runs, the time budget included, divided by the run's
  own calibration, so that runs of two machines compare (`slambench report --per-reference-second`, whose files
  are its own: summary-ref.md, ...): one reference second is the time the run's machine took for the reference
  workload.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from slambench.analysis.load import CELL
from slambench.errors import ResultsError
from slambench.store.schema import HIT_CPU_COLUMNS

CALIBRATION_TOLERANCE = 0.20
UNKNOWN = "unknown"
CPU_SECONDS_COLUMNS = ("cpu_s", "setup_s", "time_budget_s", "localise_cpu_s", *HIT_CPU_COLUMNS)
MACHINE_TABLE_COLUMNS = [*CELL, "machine_cpu", "machine_cores", "runs", "calibration_min_s", "calibration_s"]
MACHINE_TABLE_COLUMNS += ["calibration_max_s", "flagged"]


def machine_table(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (map, problem) and machine (CPU model and cores): runs, the calibrations' min, median (calibration_s)
    and max, and the flag (module docstring).

    `runs` as analysis.load gives them: the machine columns present, null where unknown."""
    named = runs.assign(
        machine_cpu=runs["machine_cpu"].fillna(UNKNOWN).astype(str),
        machine_cores=runs["machine_cores"].astype(float).fillna(0).astype(int),
    )
    keys = [*CELL, "machine_cpu", "machine_cores"]
    table = named.groupby(keys, sort=True).agg(
        runs=("run_id", "size"),
        calibration_min_s=("machine_calibration_s", "min"),
        calibration_s=("machine_calibration_s", "median"),
        calibration_max_s=("machine_calibration_s", "max"),
    )
    table = table.reset_index()
    spread = table.groupby(CELL)["calibration_s"].agg(lambda values: _spread(values.dropna()))
    between = table.set_index(CELL).index.map(spread > CALIBRATION_TOLERANCE).to_numpy(dtype=bool)
    within = (table["calibration_max_s"] / table["calibration_min_s"] - 1.0 > CALIBRATION_TOLERANCE).to_numpy()
    table["flagged"] = between | within
    return table[MACHINE_TABLE_COLUMNS]


def _spread(calibrations: pd.Series) -> float:
    """The slowest machine's calibration over the fastest's, less 1 (0 for one machine or none known)."""
    if len(calibrations) < 2:
        return 0.0
    return float(calibrations.max() / calibrations.min() - 1.0)


def per_reference_seconds(runs: pd.DataFrame, source: object = None) -> pd.DataFrame:
    """The runs with every CPU-seconds column divided by the run's machine calibration; ResultsError (one line)
    when some run has none (stored before slambench recorded its machine)."""
    runs = runs.copy()
    calibration = runs["machine_calibration_s"].astype(float)
    missing = int((~np.isfinite(calibration) | (calibration <= 0)).sum())
    if missing:
        raise ResultsError(
            f"--per-reference-second: {missing} of {len(runs)} runs have no machine calibration "
            "(stored before slambench recorded it); report them in CPU seconds",
            source=source,
        )
    for column in CPU_SECONDS_COLUMNS:
        if column in runs.columns:
            runs[column] = runs[column].astype(float) / calibration
    return runs


def machines_markdown(table: pd.DataFrame) -> list[str]:
    """The machines section: one line per cell, its machines, and the flag."""
    lines = []
    for (map_name, problem), cell in table.groupby(CELL, sort=True):
        machines = "; ".join(
            f"{row.machine_cpu} ({row.machine_cores} cores, calibration {row.calibration_s:.3g} s, from "
            f"{row.calibration_min_s:.3g} to {row.calibration_max_s:.3g} s over its processes, {row.runs} runs)"
            if np.isfinite(row.calibration_s)
            else f"unknown ({row.runs} runs stored before slambench recorded the machine)"
            for row in cell.itertuples()
        )
        flag = (
            f" **flagged: calibrations (between machines, or between processes of one) differ by more than "
            f"{CALIBRATION_TOLERANCE:.0%}**"
            if cell["flagged"].any()
            else ""
        )
        lines.append(f"- {map_name}, {problem}: {machines}{flag}")
    return lines
