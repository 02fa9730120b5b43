"""The report's comparisons (issue 15, section 3): the p-value matrix and the critical-difference diagram as
files under plots/ linked from summary.md, the significant pairs only in Markdown and every pair in pairwise.csv,
and the HTML page with palette PNGs and the pose figures of the worst-solved instances only."""

from __future__ import annotations

import base64
import io
import re

import pandas as pd
import pytest
from PIL import Image

from slambench.analysis.tables import build_report
from slambench.report.comparisons import SIGNIFICANCE
from slambench.report.html_page import POSES_SHOWN, worst_solved_instances
from slambench.report.plots import plot_folder
from slambench.report.summary import report_folder


def test_report_links_the_comparison_figures_and_keeps_every_pair_in_pairwise_csv(suite_folder):
    markdown = report_folder(suite_folder)
    links = re.findall(r"!\[[^]]*\]\((plots/[^)]+\.png)\)", markdown)
    assert links and all((suite_folder / link).is_file() for link in links)
    assert {"plots/artificial_global_pairwise.png", "plots/artificial_global_critical_difference.png"} <= set(links)
    pairs = pd.read_csv(suite_folder / "pairwise.csv")
    report = build_report(suite_folder)
    assert len(pairs) == len(report.pairwise) and list(pairs.columns) == list(report.pairwise.columns)
    significant = (pairs["p_success_holm"] < SIGNIFICANCE) | (pairs["p_hitting_holm"] < SIGNIFICANCE)
    listed = [line for line in markdown.splitlines() if re.match(r"\| \S+ vs \S+ \|", line)]
    assert len(listed) == int(significant.sum())  # the Markdown lists the significant pairs only
    assert "Friedman p = " in markdown and "| algorithm | average rank |" in markdown


def test_plot_kind_comparisons_writes_the_same_figures(suite_folder):
    paths = plot_folder(suite_folder, kind="comparisons", fmt="svg")
    names = {path.name for path in paths}
    assert {"artificial_global_pairwise.svg", "real_local_critical_difference.svg"} <= names


def test_the_page_shows_the_worst_solved_instances_poses_and_links_the_others(suite_folder):
    runs = build_report(suite_folder).results.runs
    shown, linked = worst_solved_instances(runs)
    ok = runs[runs["status"] == "ok"]
    rate = runs.assign(s=runs["success"].fillna(False).astype(bool)).groupby(["map", "problem", "instance"])["s"].mean()
    for (map_name, problem), cell in ok[shown].groupby(["map", "problem"]):
        chosen = set(cell["instance"])
        assert len(chosen) <= POSES_SHOWN
        others = rate[(map_name, problem)].drop(list(chosen))
        assert others.empty or others.min() >= rate[(map_name, problem)][list(chosen)].max()
    assert (
        sum(len(stems) for stems in linked.values())
        == rate.size - ok[shown].groupby(["map", "problem", "instance"]).ngroups
    )


@pytest.mark.slow
def test_the_page_embeds_palette_pngs(suite_folder):
    report_folder(suite_folder, fmt="html")
    page = (suite_folder / "report.html").read_text()
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert images and "critical-difference" in page.lower()
    assert all(Image.open(io.BytesIO(base64.b64decode(data))).mode == "P" for data in images)
