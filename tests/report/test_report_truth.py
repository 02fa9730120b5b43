"""The report tells the truth about failures, early stops and ties, on a grid of scripted test-double
methods run by the engine, against values computed by hand.

Budget 60, population 10 (six steps of 10 evaluations), seeds 0..3; tests/support/report_doubles.py scripts each
seed. The success target's hitting times, by hand ("-": no hit; a failed run spends the budget, 60):

  label       plan for seeds 0..3                 success  failed  spent            hits  ERT
  steady      hit@1 x4                            4/4      0       10 10 10 10      4     40/4 = 10
  twin        hit@1 x4                            4/4      0       10 10 10 10      4     10
  single      hit@2, seed 0 only                  1/1      0       20               1     20
  flaky       hit@1 raise@2 hit@1 raise@2         2/4      2       10 60 10 60      2     140/2 = 70
  timing-out  hit@2 hang hit@2 hang               2/4      2       20 60 20 60      2     160/2 = 80
  leaver      leave@1@3 hit@2 miss miss           1/4      0       10 20 60 60      2     150/2 = 75
  quitter     stop@2 stop@2 hit@3 stop@2          1/4      0       20 20 30 20      1     90/1 = 90
  lost-a      miss x4                             0/4      0       60 x4            0     inf
  lost-b      stop@1 x4                           0/4      0       10 x4            0     inf

Counting only ok runs, flaky would read 2/2 with ERT 10 and tie steady for first place; timing-out 2/2 with ERT 20.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy.stats import chi2, norm
from support.engine import write_room
from support.target_columns import assert_same_tables, rewritten

from slambench.analysis.tables import build_report
from slambench.engine.grid_file import load_grid
from slambench.engine.runner import run_grid
from slambench.errors import ResultsError
from slambench.report.markdown import pairwise_rows, ranking_rows, to_markdown

DOUBLES = "support.report_doubles"
PLANS = {
    "steady": ["hit@1"],
    "twin": ["hit@1", "hit@1"],  # the same runs as steady, under other parameters
    "single": ["hit@2"],
    "flaky": ["hit@1", "raise@2"],
    "timing-out": ["hit@2", "hang"],
    "leaver": ["leave@1@3", "hit@2", "miss", "miss"],
    "quitter": ["stop@2", "stop@2", "hit@3", "stop@2"],
    "lost-a": ["miss"],
    "lost-b": ["stop@1"],
}
EXPECTED = {  # label: (successes, runs, failed, hits, ERT, rank, hit then left)
    "steady": (4, 4, 0, 4, 10.0, 1, 0),
    "twin": (4, 4, 0, 4, 10.0, 1, 0),
    "single": (1, 1, 0, 1, 20.0, 3, 0),
    "flaky": (2, 4, 2, 2, 70.0, 4, 0),
    "timing-out": (2, 4, 2, 2, 80.0, 5, 0),
    "leaver": (1, 4, 0, 2, 75.0, 6, 1),
    "quitter": (1, 4, 0, 1, 90.0, 7, 0),
    "lost-a": (0, 4, 0, 0, math.inf, 8, 0),
    "lost-b": (0, 4, 0, 0, math.inf, 8, 0),
}
Z = norm.ppf(0.975)


@pytest.fixture(scope="module")
def scripted_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The grid above, run once in this process (timeouts need the main thread's alarm)."""
    from slambench.algorithms import base

    room = tmp_path_factory.mktemp("scripted")
    write_room(room)
    algorithms = [{"name": "report-script", "label": label, "params": {"plan": plan}} for label, plan in PLANS.items()]
    algorithms[list(PLANS).index("single")]["seeds"] = [0]
    grid = {
        "name": "scripted", "seeds": 4, "budget": 60, "population": 10, "timeout_s": 1.0, "optimum": False,
        "objective": "exact", "maps": [{"name": "room", "map": "room.txt", "scan": "room-scan.txt"}],
        "problems": ["local"], "algorithms": algorithms,
    }  # fmt: skip
    path = room / "grid.yaml"
    path.write_text(yaml.safe_dump(grid, sort_keys=False))
    patch = pytest.MonkeyPatch()
    patch.setenv("SLAMBENCH_PLUGINS", DOUBLES)
    try:
        run_grid(load_grid(path), room / "out", workers=1)
    finally:
        base.unregister("report-script")
        sys.modules.pop(DOUBLES, None)
        patch.undo()
    return room / "out"


@pytest.fixture(scope="module")
def report(scripted_folder: Path):
    return build_report(scripted_folder)


def test_the_engine_stored_the_scripted_runs(scripted_folder):
    runs = pd.read_parquet(scripted_folder / "runs").set_index(["algorithm", "seed"])
    assert runs.loc[("flaky", 1), "message"] == "RuntimeError: deliberate crash of the test double"
    assert runs.loc[("timing-out", 1), "message"] == "timed out after 1 s"
    assert runs.loc[("quitter", 0), "evaluations"] == 20 and runs.loc[("lost-a", 0), "evaluations"] == 60


def test_failed_runs_count_as_unsuccessful_and_ties_share_a_rank(report):
    ranking = report.ranking.set_index("algorithm")
    for label, (successes, runs, failed, _, ert, rank, left) in EXPECTED.items():
        row = ranking.loc[label]
        assert (row["successes"], row["runs"], row["runs_failed"]) == (successes, runs, failed), label
        assert row["success_rate"] == successes / runs and row["ert"] == ert, label
        assert (row["rank"], row["hit_then_left"]) == (rank, left), label
    # Competition ranking, listed by label within a tie.
    assert list(report.ranking["algorithm"]) == list(EXPECTED)
    assert list(report.ranking["rank"]) == [1, 1, 3, 4, 5, 6, 7, 8, 8]
    assert ranking.loc[["steady", "twin", "lost-a", "lost-b"], "rank_tied"].all()
    assert not ranking.loc[["single", "flaky", "leaver"], "rank_tied"].any()
    # The final-E table keeps its ok-only statistics.
    errors = report.errors.set_index("algorithm")
    assert errors.loc["flaky", "success"] == "2/2" and errors.loc["timing-out", "runs_failed"] == 2


def test_ert_hits_and_intervals(report):
    erts = report.erts[report.erts["target"] == report.success.name].set_index("algorithm")
    for label, (_, runs, _, hits, ert, _, _) in EXPECTED.items():
        assert (erts.loc[label, "runs"], erts.loc[label, "hits"], erts.loc[label, "ert"]) == (runs, hits, ert), label
    # No hit in 4 runs: Wilson's upper bound of 0/4 is z^2 / (4 + z^2), so (1 - p_u) / p_u = 4 / z^2.
    assert erts.loc["lost-a", "ert_low"] == pytest.approx(60.0 * 4 / Z**2, rel=1e-12)
    assert erts.loc["lost-b", "ert_low"] == pytest.approx(10.0 * 4 / Z**2, rel=1e-12)
    assert erts.loc["lost-a", "ert_high"] == math.inf
    assert erts.loc["steady", ["ert_low", "ert_high"]].tolist() == [10.0, 10.0]  # every resample the same
    rows = dict(zip(report.ranking["algorithm"], ranking_rows(report.ranking), strict=True))
    assert rows["single"][6] == "one run" and rows["lost-a"][6] == f"[{60 * 4 / Z**2:.0f}, inf]"
    assert rows["flaky"][2:4] == ["2/4", "2"] and rows["leaver"][7] == "1"  # success, failed; hit, then left


def test_log_rank_censors_at_the_budget_and_pairs_say_which_is_faster(report):
    pairs = report.pairwise.set_index(["algorithm_a", "algorithm_b"])
    # lost-b stops at 10 evaluations without a hit; censored at the budget (60) it is at risk when timing-out hits
    # twice at 20: n = 8 at risk (4 and 4), d = 2, E = 2 * 4 / 8 = 1 for timing-out against O = 2, variance
    # 4 * 4 * 2 * 6 / (8^2 * 7) = 3/7, so chi^2 = 7/3. Censored at its stop it would not be at risk: no test.
    assert pairs.loc[("timing-out", "lost-b"), "p_hitting"] == pytest.approx(chi2.sf(7 / 3, 1), rel=1e-9)
    # Identical hitting times: nothing to tell apart, p = 1; neither hit: no test (blank), and the direction says so.
    assert pairs.loc[("steady", "twin"), "p_hitting"] == 1.0 and pairs.loc[("steady", "twin"), "faster"] == "equal"
    assert (
        np.isnan(pairs.loc[("lost-a", "lost-b"), "p_hitting"])
        and pairs.loc[("lost-a", "lost-b"), "faster"] == "neither"
    )
    # Listed first (more successes) is not faster: timing-out's ERT 80 against the leaver's 75.
    assert pairs.loc[("timing-out", "leaver"), "ert_ratio"] == 80 / 75
    assert pairs.loc[("timing-out", "leaver"), "faster"] == "leaver"
    assert pairs.loc[("flaky", "lost-a"), "ert_ratio"] == 0.0 and pairs.loc[("flaky", "lost-a"), "faster"] == "flaky"
    # Fisher over all runs: steady 4/4 against flaky 2/4 (not 2/2): the two-sided p is (15 + 15) / 70 = 3/7.
    assert pairs.loc[("steady", "flaky"), "success_b"] == "2/4"
    assert pairs.loc[("steady", "flaky"), "p_success"] == pytest.approx(3 / 7, rel=1e-12)
    row = pairwise_rows(report.pairwise[(report.pairwise["algorithm_a"] == "timing-out")
                                        & (report.pairwise["algorithm_b"] == "leaver")])[0]  # fmt: skip
    assert row[4:] == ["1.07", "leaver"]


def test_the_full_fixed_budget_is_what_the_runs_spent_and_agrees_with_the_ranking(report):
    full = report.budgets[report.budgets["budget"] == "full"].set_index("algorithm")
    assert set(full["evaluations"]) == {60.0}
    for label, (successes, runs, *_) in EXPECTED.items():
        assert (full.loc[label, "successes"], full.loc[label, "runs"]) == (successes, runs), label
    assert list(report.budgets["budget"].unique()) == ["full"]  # 100 and 1000 exceed the budget


def test_the_notes_say_how_intervals_and_ties_are_built(report):
    markdown = to_markdown(report)
    for phrase in ("competition\n  ranking: 1 2 2 4", "Wilson\n  upper bound", "seed-to-seed variation",
                   "censored at the cell's budget", "**hit, then left**", "over the ok runs"):  # fmt: skip
        assert phrase in markdown, phrase


def test_the_engines_run_rows_give_the_tables_the_generations_give(scripted_folder, report, tmp_path):
    assert report.results.generations.empty  # the engine stored the target columns: one row per run
    older = build_report(rewritten(scripted_folder, tmp_path / "older", success=None))
    assert_same_tables(report, older)


def test_an_ok_run_without_generation_rows_is_a_damaged_store(scripted_folder, tmp_path):
    # A folder stored before the target columns, whose report needs the generations (with them it reads none).
    folder = rewritten(scripted_folder, tmp_path / "damaged", success=None)
    runs = pd.read_parquet(folder / "runs")
    victim = runs.loc[(runs["algorithm"] == "steady") & (runs["seed"] == 0), "run_id"].item()
    # The victim's generation rows lost from the segment that holds them (or from its own file, in an older folder).
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    for path in (folder / "generations").glob("*.parquet"):
        table = pq.read_table(path)
        kept = table.filter(pc.not_equal(table["run_id"], victim))
        if kept.num_rows < table.num_rows:
            pq.write_table(kept, path) if kept.num_rows else path.unlink()
    with pytest.raises(ResultsError) as raised:
        build_report(folder)
    message = str(raised.value)
    assert "damaged store: 1 ok run(s) have no generation rows" in message and victim in message
    assert "\n" not in message and str(folder) in message
