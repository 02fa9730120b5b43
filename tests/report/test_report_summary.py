"""The summary (summary.csv, summary.md, report.html of `slambench report`) against an independent computation on
the fixture folder, and its sections on the suite fixture."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import mannwhitneyu
from support.results import FAILED_RUN

from slambench.errors import SlambenchError
from slambench.report.summary import report_folder

KEYS = ["map", "problem", "algorithm"]


def _expected_summary(folder: Path) -> pd.DataFrame:
    """The report's numbers, computed here from the raw runs table in plain pandas and Python."""
    runs = pd.read_parquet(folder / "runs")
    rows = []
    for (map_name, problem, algorithm), group in runs.groupby(KEYS):
        ok = group[group["status"] == "ok"]
        rows.append(
            {
                "map": map_name,
                "problem": problem,
                "algorithm": algorithm,
                "runs_ok": len(ok),
                "runs_failed": len(group) - len(ok),
                "best_error_mean": ok["best_error"].mean(),
                "best_error_std": ok["best_error"].std(ddof=1),
                "best_error_median": ok["best_error"].median(),
                "exact_best_error_median": ok["exact_best_error"].median(),
                "truth_error": runs.loc[(runs["map"] == map_name) & (runs["problem"] == problem), "truth_error"].iloc[
                    0
                ],
                "successes": int(ok["success"].sum()),
                "success": f"{int(ok['success'].sum())}/{len(ok)}",
                "success_rate": ok["success"].mean(),
                "translation_error_median_m": ok["translation_error_m"].median(),
                "rotation_error_median_deg": np.median(ok["rotation_error_rad"]) * 180.0 / np.pi,
                "evaluations_mean": ok["evaluations"].mean(),
                "elapsed_median_s": ok["elapsed_s"].median(),
                "errors": ok["best_error"].to_numpy(),
            }
        )
    expected = pd.DataFrame(rows)
    ranked = []
    for _, cell in expected.groupby(["map", "problem"]):
        order = sorted(cell.index, key=lambda i: (cell.at[i, "best_error_median"], cell.at[i, "best_error_mean"]))
        cell = cell.loc[order].assign(rank=range(1, len(order) + 1))
        best = cell["errors"].iloc[0]
        raw = [np.nan] + [mannwhitneyu(best, other, alternative="two-sided").pvalue for other in cell["errors"][1:]]
        # Holm by its definition, written as a loop: the i-th smallest p times (m - i), then made monotone.
        m = len(raw) - 1
        adjusted = [np.nan] * len(raw)
        running = 0.0
        for step, index in enumerate(sorted(range(1, len(raw)), key=lambda i: raw[i])):
            running = max(running, min(1.0, (m - step) * raw[index]))
            adjusted[index] = running
        a12 = [np.nan] + [
            np.mean([1.0 if x < y else 0.5 if x == y else 0.0 for x in best for y in other])
            for other in cell["errors"][1:]
        ]
        ranked.append(cell.assign(p_value=raw, p_value_holm=adjusted, a12=a12))
    return pd.concat(ranked, ignore_index=True).drop(columns="errors")


def test_report_numbers_equal_an_independent_computation(results_folder):
    report_folder(results_folder, fmt="md")
    # Read back the CSV: it must carry the numbers at full precision.
    # The final-E statistics (the paper's measure) sit beside the ranking; their rank is `error_rank`.
    actual = pd.read_csv(results_folder / "summary.csv").sort_values(KEYS, ignore_index=True)
    expected = _expected_summary(results_folder).rename(columns={"rank": "error_rank"})
    expected = expected.sort_values(KEYS, ignore_index=True)
    # The csv's success columns are the ranking's, over every run (a failed run is an unsuccessful one); the final-E
    # table's own "k/ok" text is not in it.
    expected["success_rate"] = expected["successes"] / (expected["runs_ok"] + expected["runs_failed"])
    expected = expected.drop(columns="success")
    assert list(actual[KEYS].itertuples(index=False)) == list(expected[KEYS].itertuples(index=False))
    for column in expected.columns:
        if column in KEYS:
            continue
        if not pd.api.types.is_numeric_dtype(expected[column]):
            assert actual[column].tolist() == expected[column].tolist(), column
        else:
            np.testing.assert_allclose(actual[column].to_numpy(dtype=float), expected[column].to_numpy(dtype=float),
                                       rtol=1e-12, err_msg=column)  # fmt: skip


def test_failed_run_is_counted_and_excluded(results_folder):
    map_name, problem, algorithm, _ = FAILED_RUN
    report_folder(results_folder, fmt="csv")
    table = pd.read_csv(results_folder / "summary.csv")
    row = table[(table["map"] == map_name) & (table["problem"] == problem) & (table["algorithm"] == algorithm)]
    runs = pd.read_parquet(results_folder / "runs")
    cell = runs[(runs["map"] == map_name) & (runs["problem"] == problem) & (runs["algorithm"] == algorithm)]
    assert (row["runs_ok"].item(), row["runs_failed"].item()) == (len(cell) - 1, 1)
    assert cell["best_error"].isna().sum() == 1  # the failed run's numbers are NaN, and they are skipped:
    assert row["best_error_mean"].item() == pytest.approx(cell.loc[cell["status"] == "ok", "best_error"].mean())
    successes = int(cell["success"].fillna(False).astype(bool).sum())
    assert row["success_rate"].item() == successes / len(cell)  # the failed run is an unsuccessful one
    markdown = report_folder(results_folder)
    assert f"| {successes}/{len(cell) - 1} |" in markdown  # the final-E table: over the ok runs
    assert f"| {algorithm} | {successes}/{len(cell)} | 1 |" in markdown  # the ranking: all runs, 1 failed


def test_report_writes_both_files_and_returns_the_requested_format(results_folder):
    csv_text = report_folder(results_folder, fmt="csv")
    assert csv_text == (results_folder / "summary.csv").read_text()
    markdown = report_folder(results_folder)
    assert markdown == (results_folder / "summary.md").read_text()
    assert not [p.name for p in results_folder.iterdir() if p.name.startswith(".")]  # no temporary files left
    # One section per (map, problem) cell, the notes explain A12's direction, the best's test cells are blank.
    assert "## artificial map, global problem" in markdown and "## real map, local problem" in markdown
    assert "P(X < Y) + 0.5 P(X = Y)" in markdown and "lower is better" in markdown
    # The final-E tables: the best by E has blank test cells.
    e_header = next(line for line in markdown.splitlines() if line.startswith("| rank | algorithm | ok |"))
    e_rows = [line for line in markdown.splitlines() if line.count("|") == e_header.count("|")]
    first_rows = [line for line in e_rows if line.startswith("| 1 |")]
    assert len(first_rows) == 2 and all(line.endswith("|  |  |") for line in first_rows)
    assert "| 2 | pso | 5 | 0 |" in markdown


def test_report_bad_format_writes_nothing(results_folder):
    with pytest.raises(SlambenchError, match="--format") as raised:
        report_folder(results_folder, fmt="pdf")
    assert raised.value.exit_code == 2
    assert not (results_folder / "summary.md").exists() and not (results_folder / "summary.csv").exists()


def test_header_names_the_grids_success_thresholds(results_folder):
    (results_folder / "grid.yaml").write_text("name: fixture\nsuccess: {translation_m: 0.5, rotation_deg: 5.0}\n")
    assert "within 0.5 m and 5 degrees (as the grid sets)" in report_folder(results_folder)
    (results_folder / "grid.yaml").write_text(": not yaml [")
    assert "within the grid's thresholds" in report_folder(results_folder)


def _with_cpu_seconds(folder: Path) -> None:
    """Give every generation row cpu_s = 0.8 x elapsed_s, as a folder of this version has one."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    for path in sorted((folder / "generations").glob("*.parquet")):
        table = pq.read_table(path)
        seconds = pc.multiply(table.column("elapsed_s"), pa.scalar(0.8))
        if "cpu_s" in table.column_names:
            table = table.set_column(table.schema.get_field_index("cpu_s"), "cpu_s", seconds)
        else:
            table = table.append_column("cpu_s", seconds)
        pq.write_table(table, path)


def test_summary_has_ert_s_next_to_ert_equal_to_a_count_by_hand(results_folder):
    report_folder(results_folder, fmt="csv")
    older = pd.read_csv(results_folder / "summary.csv")
    assert older["ert_s"].isna().all() and older["success_median_s"].isna().all()  # stored without cpu_s
    _with_cpu_seconds(results_folder)
    report_folder(results_folder, fmt="md")
    table = pd.read_csv(results_folder / "summary.csv")
    assert list(table.columns).index("ert_s") == list(table.columns).index("ert") + 1
    runs = pd.read_parquet(results_folder / "runs")
    generations = pd.read_parquet(results_folder / "generations")
    for _, row in table.iterrows():
        ok = runs[(runs[KEYS] == row[KEYS]).all(axis=1) & (runs["status"] == "ok")]
        total, hit_seconds = 0.0, []
        for run_id in ok["run_id"]:  # CPU seconds to the first generation within 0.2 m and 2 deg, else the end
            rows = generations[generations["run_id"] == run_id].sort_values("evaluations")
            met = rows[(rows["translation_error_m"] <= 0.2) & (rows["rotation_error_rad"] <= np.radians(2.0))]
            seconds = met["cpu_s"].iloc[0] if len(met) else rows["cpu_s"].iloc[-1]
            total += seconds
            if len(met):
                hit_seconds.append(seconds)
        # A failed run counts too (issue 18), with the CPU seconds it stored; the fixture's stored none: unknown.
        failed = runs[(runs[KEYS] == row[KEYS]).all(axis=1) & (runs["status"] != "ok")]
        total += failed["cpu_s"].astype(float).sum(min_count=1) if len(failed) else 0.0
        expected = total / len(hit_seconds) if hit_seconds else np.inf if np.isfinite(total) else np.nan
        if np.isnan(expected):
            assert np.isnan(row["ert_s"]), tuple(row[KEYS])
            continue
        assert row["ert_s"] == pytest.approx(expected, rel=1e-12), tuple(row[KEYS])
        assert (
            np.isnan(row["success_median_s"])
            if not hit_seconds
            else row["success_median_s"] == pytest.approx(np.median(hit_seconds), rel=1e-12)
        )
    assert "| ERT (CPU s) | CPU s to success (median) |" in (results_folder / "summary.md").read_text()


@pytest.mark.slow
def test_report_md_csv_html_from_the_suite(suite_folder):
    markdown = report_folder(suite_folder, "md")
    for heading in ("### Ranking: success, then ERT", "### Pairwise tests", "### ERT per target", "### Fixed budgets",
                    "### Final E (the paper's measure, over the ok runs)", "### Success per instance"):  # fmt: skip
        assert heading in markdown
    assert markdown.index("### Ranking") < markdown.index("### Final E")  # the paper's measure below
    summary = pd.read_csv(suite_folder / "summary.csv")
    assert list(summary.columns[:6]) == ["map", "problem", "algorithm", "rank", "success_rate", "ert"]
    assert len(summary) == len(summary[["map", "problem", "algorithm"]].drop_duplicates()) == 8
    assert summary["success_rate"].between(0, 1).all() and (summary["ert"] >= 0).all()
    assert np.isinf(summary["ert"]).any()  # "inf" without a hit, read back as a float
    page = report_folder(suite_folder, "html")
    assert page == (suite_folder / "report.html").read_text()
    assert page.count("data:image/png;base64,") >= 3 * 2 + 1 + 3 * 2  # ECDF, curves, box plot per cell; poses
    assert "http://" not in page and "https://" not in page and 'src="file' not in page  # self-contained
