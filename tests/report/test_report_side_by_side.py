"""`slambench report --side-by-side OURS,THEIRS`: two labels per cell, judged by instance, against hand counts,
an exhaustive sign-flip enumeration and Holm's rule written out."""

from __future__ import annotations

import itertools
import zlib

import numpy as np
import pandas as pd
import pytest
from support.results import set_run_columns

from slambench.errors import ResultsError
from slambench.report.side_by_side import parse_pair, side_by_side_markdown, side_by_side_rows
from slambench.report.summary import SIDE_BY_SIDE_FILE, report_folder

# successes over 3 seeds per instance: a clear gap on the first map, none on the second
HITS = {
    ("m1", "ours"): [3, 3, 3, 2, 3, 3, 3, 3],
    ("m1", "theirs"): [0, 1, 0, 0, 1, 0, 0, 1],
    ("m2", "ours"): [2, 1, 3, 0, 1, 2],
    ("m2", "theirs"): [1, 2, 3, 0, 2, 1],
}


def made_runs() -> pd.DataFrame:
    rows = []
    for (map_name, label), hits in HITS.items():
        for instance, count in enumerate(hits):
            for seed in range(3):
                rows.append({"map": map_name, "problem": "local", "algorithm": label, "instance": f"q{instance}",
                             "seed": seed, "status": "ok", "success": seed < count,
                             "translation_error_m": 0.1 * (seed + 1), "cpu_s": 0.5 + instance})  # fmt: skip
    return pd.DataFrame(rows)


def exhaustive_sign_flip_p(deltas: np.ndarray) -> float:
    observed = abs(deltas.mean())
    means = [abs((deltas * signs).mean()) for signs in itertools.product((1, -1), repeat=len(deltas))]
    return float(np.mean(np.array(means) >= observed - 1e-12))


def test_each_cell_is_judged_by_instance_with_holm_over_the_file():
    runs = made_runs()
    rows = side_by_side_rows(runs, [("ours", "theirs")])
    assert [(row["map"], row["problem"]) for row in rows] == [("m1", "local"), ("m2", "local")]
    raw = []
    for row in rows:
        ours = np.array(HITS[(row["map"], "ours")]) / 3
        theirs = np.array(HITS[(row["map"], "theirs")]) / 3
        deltas = ours - theirs
        paired = row["paired"]
        assert paired.instances == len(deltas)
        assert paired.difference == pytest.approx(deltas.mean())
        assert paired.low <= paired.difference <= paired.high
        assert paired.p == pytest.approx(exhaustive_sign_flip_p(deltas))
        assert (row["ours"]["successes"], row["ours"]["runs"]) == (sum(HITS[(row["map"], "ours")]), 3 * len(deltas))
        raw.append(paired.p)
    # Holm over two: the smaller p doubled, the larger kept (not below the first)
    small, large = sorted(raw)
    expected = {small: min(1.0, 2 * small), large: max(min(1.0, 2 * small), large)}
    assert [row["holm"] for row in rows] == pytest.approx([expected[p] for p in raw])
    text = side_by_side_markdown(runs, [("ours", "theirs")])
    first, second = (line for line in text.splitlines() if line.startswith(("| m1 ", "| m2 ")))
    assert "differs" in first and "differs" not in second  # m1: 8 of 8 instances better, Holm p 2 x 2/256
    assert "+83 [" in first and "Holm's correction over the 2 rows" in text


def with_cpu_seconds(folder):
    """The fixture's runs with a search CPU of their own (the fixture stores none): 1 to 2 s, from the run id."""
    return set_run_columns(folder, lambda run_id: {"cpu_s": 1.0 + (zlib.crc32(run_id.encode()) % 1000) / 1000.0})


def test_the_report_writes_the_pairs_counted_from_the_stored_runs(results_folder):
    with_cpu_seconds(results_folder)
    text = report_folder(results_folder, "md", [("pso", "qiga"), ("pso", "icp")])
    written = (results_folder / SIDE_BY_SIDE_FILE).read_text()
    assert written in text and written.startswith("### pso against qiga") and "### pso against icp" in written
    runs = pd.read_parquet(results_folder / "runs")
    for map_name, problem in [("artificial", "global"), ("real", "local")]:
        cell = runs[(runs["map"] == map_name) & (runs["problem"] == problem)]
        for label in ("pso", "qiga"):
            group = cell[cell["algorithm"] == label]
            successes = int(group[group["status"] == "ok"]["success"].sum())  # a failed run is unsuccessful
            assert f"{successes}/{len(group)} (" in written
    rows = written.count("\n| artificial") + written.count("\n| real")
    assert f"over the {rows} rows of this file" in written


def test_bad_pairs_and_unknown_labels_are_refused_in_one_line(results_folder):
    for text in ("pso", "pso,pso", "pso,", "a,b,c"):
        with pytest.raises(ResultsError, match="two different labels"):
            parse_pair(text)
    with pytest.raises(ResultsError, match="no runs of karto in this folder") as refused:
        report_folder(results_folder, "md", [("pso", "karto")])
    assert "\n" not in str(refused.value) and not (results_folder / SIDE_BY_SIDE_FILE).exists()
