"""The report's truth-check lines (report.markdown.truth_lines): per map, instances checked, refused, median offset."""

from __future__ import annotations

import math

import pandas as pd

from slambench.report.markdown import truth_lines


def test_one_line_per_checked_map_counting_each_instance_once():
    rows = [
        # two runs of one instance count once; 0.4 m is beyond the bound, 4 degrees too
        {"map": "intel", "instance": "scan-1", "truth_offset_m": 0.02, "truth_offset_rad": math.radians(0.2)},
        {"map": "intel", "instance": "scan-1", "truth_offset_m": 0.02, "truth_offset_rad": math.radians(0.2)},
        {"map": "intel", "instance": "scan-2", "truth_offset_m": 0.4, "truth_offset_rad": 0.0},
        {"map": "intel", "instance": "scan-3", "truth_offset_m": 0.06, "truth_offset_rad": math.radians(4.0)},
        {"map": "artificial", "instance": "q00", "truth_offset_m": 0.0, "truth_offset_rad": 0.0},
        {"map": "old", "instance": "scan-9", "truth_offset_m": None, "truth_offset_rad": None},
    ]
    lines = truth_lines(pd.DataFrame(rows))
    assert lines == [
        "- Truth check, intel: 3 instances checked, 2 refused by the rule; median offset 0.060 m / 0.20 deg (a "
        "`truth: checked` suite skips the candidates the rule refuses before they become instances: `slambench "
        "maps --truth` counts those per log).",
        "",
    ]


def test_no_lines_without_offsets():
    assert truth_lines(pd.DataFrame({"map": ["a"], "instance": ["x"]})) == []
