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
    cells = [tuple(name.split(", ")) for name in header[1:]]
    assert set(cells) == set(summary[["map", "problem"]].itertuples(index=False, name=None))
    mean_rank = summary.groupby("algorithm")["rank"].mean()
    assert [row[0] for row in rows] == sorted(mean_rank.index, key=lambda name: (mean_rank[name], name))
    for row in rows:
        for (map_name, problem), entry in zip(cells, row[1:], strict=True):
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
