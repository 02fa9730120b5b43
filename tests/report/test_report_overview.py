"""overview.md: the verdict tables a paper quotes, equal to the report's own tables cell by cell."""

from __future__ import annotations

from dataclasses import replace

import pandas as pd

from slambench.analysis.tables import build_report
from slambench.report.overview import overview_markdown
from slambench.report.summary import OVERVIEW_FILE, report_folder


def table_rows(text: str, title: str) -> list[list[str]]:
    """The rows of the first Markdown table after `## title`, header first."""
    section = text.split(f"## {title}", 1)[1]
    lines = [line for line in section.split("\n## ", 1)[0].splitlines() if line.startswith("|")]
    return [[cell.strip() for cell in line.strip("|").split("|")] for line in lines if not line.startswith("|---")]


def test_the_success_table_is_the_summarys_counts_and_ranks_in_mean_rank_order(results_folder):
    report_folder(results_folder, "md")
    text = (results_folder / OVERVIEW_FILE).read_text()
    summary = pd.read_csv(results_folder / "summary.csv")
    header, *rows = table_rows(text, "Success")
    maps_per_problem = summary.groupby("problem", sort=False)["map"].nunique()
    problems = [problem for problem, count in maps_per_problem.items() if count > 1]
    assert header[1 : 1 + len(problems)] == [f"all {maps_per_problem[p]} maps, {p}" for p in problems]  # pooled first
    cells = [tuple(name.split(", ")) for name in header[1 + len(problems) :]]
    assert set(cells) == set(summary[["map", "problem"]].itertuples(index=False, name=None))
    mean_rank = summary.groupby("algorithm")["rank"].mean()
    assert [row[0] for row in rows] == sorted(mean_rank.index, key=lambda name: (mean_rank[name], name))
    for row in rows:
        for problem, entry in zip(problems, row[1:], strict=False):
            own = summary[(summary["problem"] == problem) & (summary["algorithm"] == row[0])]
            assert entry.startswith(f"{own['successes'].sum()}/{own['runs'].sum()} (") and "#" not in entry
        for (map_name, problem), entry in zip(cells, row[1 + len(problems) :], strict=True):
            match = summary[(summary["map"] == map_name) & (summary["problem"] == problem)]
            match = match[match["algorithm"] == row[0]]
            if match.empty:
                assert entry == "-"
                continue
            line = match.iloc[0]
            assert entry.startswith(f"{line['successes']}/{line['runs']} (")
            assert entry.endswith(f"#{line['rank']}")
    assert "## Within fixed CPU times" not in text  # no time budget in this grid
    assert "## Provenance" in text


def test_a_time_budgeted_folder_adds_the_fixed_time_table_with_censored_bounds(results_folder):
    report = build_report(results_folder)
    runs = report.results.runs.assign(time_budget_s=1.0)
    times = pd.DataFrame(
        [
            {"map": "real", "problem": "local", "algorithm": "pso", "t_s": 0.1, "runs": 10, "successes": 4,
             "stopped": 1, "censored": 0, "running": 5, "success_low": 0.4, "success_high": 0.4, "success_km": 0.4},
            {"map": "real", "problem": "local", "algorithm": "pso", "t_s": 1.0, "runs": 10, "successes": 6,
             "stopped": 1, "censored": 3, "running": 0, "success_low": 0.6, "success_high": 0.9,
             "success_km": float("nan")},
        ]
    )  # fmt: skip
    timed = replace(report, results=replace(report.results, runs=runs), fixed_times=times)
    text = overview_markdown(timed, "timed")
    header, first, second = table_rows(text, "Within fixed CPU times")
    column = header.index("pso")
    assert first[0] == "real local, 0.1 s" and first[column] == "40%"
    assert second[0] == "real local, 1 s" and second[column] == "60% (60-90%)"
    assert header.index("icp") and first[header.index("icp")] == "-"


def test_several_maps_add_columns_and_rows_pooled_over_them():
    from slambench.report.overview import _pooled_success, _with_pooled_times

    summary = pd.DataFrame(
        {"map": ["a", "b", "a", "b", "c"], "problem": ["local"] * 4 + ["global"],
         "algorithm": ["m", "m", "n", "n", "m"], "successes": [3, 5, 0, 2, 1], "runs": [10, 10, 10, 10, 4]}
    )  # fmt: skip
    pooled = _pooled_success(summary, ["m", "n"])
    assert list(pooled.columns) == ["all 2 maps, local"]  # global has one map: its own column says it
    assert pooled.loc["m", "all 2 maps, local"].startswith("8/20 (40%, [0.22, 0.61])")
    assert pooled.loc["n", "all 2 maps, local"].startswith("2/20 (10%")
    times = pd.DataFrame(
        {"map": ["a", "b"], "problem": ["local", "local"], "algorithm": ["m", "m"], "t_s": [1.0, 1.0],
         "runs": [10, 10], "successes": [3, 5], "stopped": [1, 1], "censored": [2, 0], "running": [4, 4],
         "success_low": [0.3, 0.5], "success_high": [0.5, 0.5]}
    )  # fmt: skip
    first = _with_pooled_times(times).iloc[0]
    assert first["map"] == "all 2 maps" and (first["successes"], first["runs"], first["censored"]) == (8, 20, 2)
    assert (first["success_low"], first["success_high"]) == (0.4, 0.5)
