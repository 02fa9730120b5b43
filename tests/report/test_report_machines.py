"""The machines in the report: machines.csv, the section of summary.md, and `--per-reference-second`."""

from __future__ import annotations

import pandas as pd
import pytest
from support.results import set_run_columns

from slambench.errors import ResultsError
from slambench.report.summary import MACHINES_FILE, report_folder


def on_two_machines(folder):
    """The fixture's runs on two machines, the slow one twice the fast one's calibration and CPU seconds."""

    def columns(run_id: str) -> dict:
        slow = run_id.endswith(("-1", "-3"))  # seeds 1 and 3
        calibration = 0.2 if slow else 0.1
        return {
            "machine_cpu": "slow cpu" if slow else "fast cpu",
            "machine_cores": 2,
            "machine_calibration_s": calibration,
            "cpu_s": 30.0 * calibration,
        }

    return set_run_columns(folder, columns)


def test_the_report_names_each_cells_machines_and_flags_different_speeds(results_folder):
    text = report_folder(on_two_machines(results_folder))
    machines = pd.read_csv(results_folder / MACHINES_FILE)
    assert set(machines["machine_cpu"]) == {"fast cpu", "slow cpu"} and machines["flagged"].all()
    assert "- artificial, global: fast cpu (2 cores, calibration 0.1 s, " in text
    assert "**flagged: calibrations (between machines, or between processes of one) differ by more than 20%**" in text


def test_reference_seconds_make_the_two_machines_runs_equal(results_folder):
    on_two_machines(results_folder)
    report_folder(results_folder)
    before = (results_folder / "summary.md").read_text()
    seconds = pd.read_csv(results_folder / "summary.csv")
    text = report_folder(results_folder, per_reference_second=True)
    reference = pd.read_csv(results_folder / "summary-ref.csv")  # its own files: the CPU-seconds ones stay
    assert (results_folder / "summary.md").read_text() == before and (results_folder / "summary-ref.md").exists()
    assert set(seconds["cpu_median_s"].dropna()) != {30.0}  # 3 s and 6 s runs: their medians vary by cell
    assert set(reference["cpu_median_s"].dropna()) == {30.0}  # every run: 30 reference seconds
    assert "| ERT (CPU ref. s) |" in text and "| CPU (ref. s) |" in text and "| ERT (CPU s) |" not in text


def test_reference_seconds_of_runs_without_a_calibration_are_refused_in_one_line(results_folder):
    with pytest.raises(ResultsError, match="runs have no machine calibration") as refused:
        report_folder(results_folder, per_reference_second=True)
    assert "\n" not in str(refused.value)
