"""ERT judged as the success rate is: a run that reached the target and left it is no success (hand fixture)."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from slambench.analysis.stats import expected_running_time
from slambench.analysis.targets import ert_of, final_success_hits


def test_a_run_that_hit_then_left_spends_all_it_ran_and_counts_no_success():
    hits = pd.DataFrame(
        {
            "hit": [True, True, False, False],
            "success": [True, False, False, True],  # the 2nd hit then left; the 4th succeeded with no hit row
            "spent": [100.0, 50.0, 400.0, 300.0],
            "end_evaluations": [400.0, 400.0, 400.0, 300.0],
            "spent_s": [0.1, 0.05, 0.4, 0.3],
            "end_cpu_s": [0.4, 0.4, 0.4, 0.3],
        }
    )
    judged = final_success_hits(hits)
    assert judged["hit"].tolist() == [True, False, False, True]
    assert judged["spent"].tolist() == [100.0, 400.0, 400.0, 300.0]
    assert judged["spent_s"].tolist() == pytest.approx([0.1, 0.4, 0.4, 0.3])
    ert, _, _ = ert_of(judged)
    assert ert == pytest.approx((100 + 400 + 400 + 300) / 2)  # all evaluations over the two final successes
    assert ert_of(hits)[0] == pytest.approx((100 + 50 + 400 + 300) / 2)  # touched-target ERT, for contrast
    none = final_success_hits(hits.assign(success=False))
    assert math.isinf(ert_of(none)[0]) and math.isinf(expected_running_time(none["spent"], none["hit"]))
