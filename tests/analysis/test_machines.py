"""The machines of a folder (analysis.machines): each cell's machines, the flag, reference seconds."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from slambench.analysis.load import with_optional_columns
from slambench.analysis.machines import CALIBRATION_TOLERANCE, machine_table, per_reference_seconds
from slambench.errors import ResultsError


def runs(*machines: tuple[str, float], cpu: list[float] | None = None) -> pd.DataFrame:
    """One run per (cpu model, calibration) on one cell; its cpu_s `cpu` (default: the calibration x 3)."""
    cpu = cpu or [3.0 * calibration for _, calibration in machines]
    return pd.DataFrame(
        {
            "run_id": [f"r{k}" for k in range(len(machines))],
            "map": "real",
            "problem": "global",
            "machine_cpu": [name for name, _ in machines],
            "machine_cores": 2,
            "machine_calibration_s": [calibration for _, calibration in machines],
            "cpu_s": cpu,
            "setup_s": [0.5 * value for value in cpu],
            "hit_cpu_s_success": [np.nan if k % 2 else 0.1 * value for k, value in enumerate(cpu)],
        }
    )


def test_runs_of_two_machines_compare_in_reference_seconds():
    # the same work on a machine twice as slow: twice the CPU seconds, the same reference seconds
    normalised = per_reference_seconds(runs(("fast", 0.5), ("slow", 1.0)))
    assert normalised["cpu_s"].tolist() == [3.0, 3.0] and normalised["setup_s"].tolist() == [1.5, 1.5]
    hits = normalised["hit_cpu_s_success"]
    assert hits.iloc[0] == pytest.approx(0.3) and np.isnan(hits.iloc[1])


def test_a_cell_is_flagged_when_its_machines_differ_by_more_than_the_tolerance():
    within = machine_table(runs(("a", 1.0), ("a", 1.1), ("b", 1.0 + CALIBRATION_TOLERANCE - 0.01)))
    assert within["machine_cpu"].tolist() == ["a", "b"] and within["runs"].tolist() == [2, 1]
    assert within["calibration_s"].tolist() == [1.05, 1.19] and not within["flagged"].any()  # medians per machine
    assert within["calibration_min_s"].tolist() == [1.0, 1.19] and within["calibration_max_s"].tolist() == [1.1, 1.19]
    beyond = machine_table(runs(("a", 1.0), ("b", 1.0 + CALIBRATION_TOLERANCE + 0.01)))
    assert beyond["flagged"].all()


def test_a_machine_whose_processes_differ_by_more_than_the_tolerance_is_flagged():
    """One median per model would hide it: two processes of one machine at 1.0 and 1.6 s (a 1.6x spread)."""
    table = machine_table(runs(("a", 1.0), ("a", 1.6), ("b", 1.3)))
    spread = table.set_index("machine_cpu")
    assert spread.loc["a", ["calibration_min_s", "calibration_s", "calibration_max_s"]].tolist() == [1.0, 1.3, 1.6]
    assert bool(spread.loc["a", "flagged"]) and not bool(spread.loc["b", "flagged"])


def test_reference_seconds_convert_the_time_budget_too():
    """A run's time budget is CPU seconds of its machine: in reference seconds it is divided like its cpu_s, so
    that 'within the budget' means the same in both units."""
    normalised = per_reference_seconds(runs(("fast", 0.5), ("slow", 1.0)).assign(time_budget_s=0.3))
    assert normalised["time_budget_s"].tolist() == pytest.approx([0.6, 0.3])


def test_runs_stored_without_a_machine_are_unknown_and_refused_in_reference_seconds():
    old = with_optional_columns(
        runs(("a", 1.0), ("b", 2.0)).drop(columns=["machine_cpu", "machine_cores", "machine_calibration_s"])
    )  # as analysis.load reads rows stored without them
    table = machine_table(old)
    assert table["machine_cpu"].tolist() == ["unknown"] and table["runs"].tolist() == [2] and not table["flagged"].any()
    with pytest.raises(ResultsError, match="2 of 2 runs have no machine calibration") as refused:
        per_reference_seconds(old)
    assert "\n" not in str(refused.value)
