"""`slambench report --side-by-side OURS,THEIRS`: two labels per cell, against the raw runs and scipy's Fisher test."""

from __future__ import annotations

import zlib

import pandas as pd
import pytest
from scipy.stats import fisher_exact
from support.results import set_run_columns

from slambench.errors import ResultsError
from slambench.report.side_by_side import parse_pair, side_by_side_rows
from slambench.report.summary import SIDE_BY_SIDE_FILE, report_folder


def with_cpu_seconds(folder):
    """The fixture's runs with a search CPU of their own (the fixture stores none): 1 to 2 s, from the run id."""
    return set_run_columns(folder, lambda run_id: {"cpu_s": 1.0 + (zlib.crc32(run_id.encode()) % 1000) / 1000.0})


def test_each_cell_shows_both_labels_numbers_and_fishers_test(results_folder):
    with_cpu_seconds(results_folder)
    text = report_folder(results_folder, "md", [("pso", "qiga")])
    written = (results_folder / SIDE_BY_SIDE_FILE).read_text()
    assert written in text and written.startswith("### pso against qiga")
    runs = pd.read_parquet(results_folder / "runs")
    summary = pd.read_csv(results_folder / "summary.csv")
    rows = side_by_side_rows(summary, "pso", "qiga")
    assert [(row["map"], row["problem"]) for row in rows] == [("artificial", "global"), ("real", "local")]
    for row in rows:
        cell = runs[(runs["map"] == row["map"]) & (runs["problem"] == row["problem"])]
        counts = []
        for label, side in (("pso", row["ours"]), ("qiga", row["theirs"])):
            group = cell[cell["algorithm"] == label]
            ok = group[group["status"] == "ok"]
            successes = int(ok["success"].sum())
            counts.append([successes, len(group) - successes])  # a failed run is an unsuccessful one
            assert (side["successes"], side["runs"]) == (successes, len(group))
            assert side["cpu_median_s"] == pytest.approx(ok["cpu_s"].median())
            assert side["translation_error_median_m"] == pytest.approx(ok["translation_error_m"].median())
            assert f"{successes}/{len(group)} (" in written
        assert row["p"] == pytest.approx(fisher_exact(counts).pvalue)


def test_bad_pairs_and_unknown_labels_are_refused_in_one_line(results_folder):
    for text in ("pso", "pso,pso", "pso,", "a,b,c"):
        with pytest.raises(ResultsError, match="two different labels"):
            parse_pair(text)
    with pytest.raises(ResultsError, match="no runs of karto in this folder") as refused:
        report_folder(results_folder, "md", [("pso", "karto")])
    assert "\n" not in str(refused.value) and not (results_folder / SIDE_BY_SIDE_FILE).exists()
