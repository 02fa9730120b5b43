"""Every report says what made its numbers: when, with which slambench and method versions, at what calibration."""

from __future__ import annotations

import pandas as pd

from slambench.report.provenance import provenance_lines


def test_the_provenance_names_dates_versions_and_calibration():
    runs = pd.DataFrame(
        {
            "name": "benchmark",
            "algorithm": ["bnb", "bnb", "pso-fast"],
            "algorithm_name": ["bnb", "bnb", "pso"],
            "algorithm_version": ["4", "4", "2"],
            "slambench_version": "0.9.0",
            "created_at": ["2026-12-25T09:00:00Z", "2026-12-25T09:30:00Z", "2026-12-25T10:15:00Z"],
            "machine_calibration_s": [0.10, 0.12, 0.16],
        }
    )
    text = "\n".join(provenance_lines(runs, "folder"))
    assert "Grid `benchmark`: 3 runs made from 2026-12-25 09:00 to 2026-12-25 10:15 UTC, slambench 0.9.0." in text
    assert "median 0.12 s, 0.1 to 0.16 s over 3 runs" in text
    assert "Method versions: bnb v4, pso-fast (pso v2)." in text


def test_the_report_carries_it(results_folder):
    from slambench.report.summary import report_folder

    assert "## Provenance" in report_folder(results_folder) and "Method versions:" in report_folder(results_folder)
