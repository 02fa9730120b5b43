"""The final-E summary table (the paper's measure) of runs changed in memory: a method whose runs all failed."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from slambench.analysis.final_error import summary_table
from slambench.analysis.load import load_results


def test_an_algorithm_without_ok_runs_is_listed_unranked_and_untested(pristine_results):
    runs = load_results(pristine_results, generations=False).runs.copy()
    all_failed = (runs["map"] == "real") & (runs["algorithm"] == "pso")
    runs.loc[all_failed, "status"] = "failed"
    runs.loc[all_failed, ["best_error", "translation_error_m", "elapsed_s"]] = np.nan
    table = summary_table(runs)
    cell = table[table["map"] == "real"]
    row = cell[cell["algorithm"] == "pso"].iloc[0]
    assert (row["runs_ok"], row["runs_failed"], row["success"]) == (0, 5, "0/0")
    assert pd.isna(row["rank"]) and np.isnan(row["p_value_holm"]) and np.isnan(row["best_error_mean"])
    assert cell["algorithm"].iloc[-1] == "pso"  # listed last
    assert sorted(cell["rank"].dropna().astype(int)) == [1, 2, 3]
    # Holm corrects over the two comparisons that can be made.
    low, high = sorted(cell["p_value"].dropna())
    assert sorted(cell["p_value_holm"].dropna()) == pytest.approx([min(1, 2 * low), max(min(1, 2 * low), high)])
