"""A results folder under several kernels (issue 19): every table of the report splits by (map, problem, kernel),
each kernel's rows equal the report of that kernel's runs alone, the ceiling section and figure cover every
kernel, and a folder under one kernel is left exactly as it was."""

from __future__ import annotations

import shutil
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from support.results import write_fixture_results

from slambench.analysis.kernel_cells import cell_problem, kernel_columns, kernel_labels, split_by_kernel
from slambench.analysis.load import load_results
from slambench.analysis.tables import build_report
from slambench.report.ceiling import ceiling_figures
from slambench.report.ceiling_tables import ceiling_rows, reach_rows
from slambench.report.html_page import ceiling_html
from slambench.report.ioh import export_ioh
from slambench.report.markdown import to_markdown
from slambench.report.plots import plot_folder
from slambench.report.summary import CEILING_FILE, report_folder
from slambench.store.schema import GENERATION_SCHEMA, GENERATIONS_DIR, RUN_SCHEMA, RUNS_DIR

ROBUST = "truncated-0.3"
LEFT_OUT = "icp"  # not run under the robust kernel: its cells rank three methods, the squared ones four


def _add_kernel(folder: Path, kernel: str, *, drop: str) -> None:
    """Store a copy of every run of the folder (but `drop`'s) under `kernel`, with its own run ids."""
    for path in sorted((folder / RUNS_DIR).glob("*.parquet")):
        row = pq.read_table(path).to_pylist()[0]
        if row["algorithm"] == drop:
            continue
        run_id = f"{row['run_id']}-{kernel}"
        pq.write_table(pa.Table.from_pylist([row | {"run_id": run_id, "kernel": kernel}], schema=RUN_SCHEMA),
                       folder / RUNS_DIR / f"{run_id}.parquet")  # fmt: skip
        generations = folder / GENERATIONS_DIR / path.name
        if generations.exists():
            rows = [g | {"run_id": run_id, "kernel": kernel} for g in pq.read_table(generations).to_pylist()]
            pq.write_table(pa.Table.from_pylist(rows, schema=GENERATION_SCHEMA),
                           folder / GENERATIONS_DIR / f"{run_id}.parquet")  # fmt: skip


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> tuple[Path, Path]:
    """(the suite fixture under the squared kernel, the same with a copy of its runs under ROBUST)."""
    root = tmp_path_factory.mktemp("kernels")
    squared = write_fixture_results(root / "squared", seeds=6, suite=True)
    both = Path(shutil.copytree(squared, root / "both"))
    _add_kernel(both, ROBUST, drop=LEFT_OUT)
    return squared, both


def _only(folder: Path, kernel: str, target: Path) -> Path:
    """A copy of `folder` holding the runs of `kernel` only."""
    target = Path(shutil.copytree(folder, target, dirs_exist_ok=False))
    for path in (target / RUNS_DIR).glob("*.parquet"):
        row = pq.read_table(path).to_pylist()[0]
        if (row["kernel"] or "squared") != kernel:
            path.unlink()
            (target / GENERATIONS_DIR / path.name).unlink(missing_ok=True)
    return target


def test_one_kernel_is_left_as_it_is(folders):
    squared, _ = folders
    results = load_results(squared)
    assert kernel_labels(results.runs) == {}
    assert split_by_kernel(results) is results
    table = pd.DataFrame({"problem": ["global"], "x": [1]})
    assert kernel_columns(table, {}) is table


def test_several_kernels_split_every_table_and_each_kernel_reads_as_alone(folders, tmp_path):
    _, both = folders
    report = build_report(both)
    assert set(report.kernel_labels.values()) == {(p, k) for p in ("global", "local") for k in ("squared", ROBUST)}
    summary = report.summary
    assert list(summary.columns[:4]) == ["map", "problem", "kernel", "algorithm"]
    assert set(summary["kernel"]) == {"squared", ROBUST}
    assert LEFT_OUT not in set(summary.loc[summary["kernel"] == ROBUST, "algorithm"])
    for kernel in ("squared", ROBUST):
        alone = build_report(_only(both, kernel, tmp_path / kernel)).summary
        mine = summary[summary["kernel"] == kernel].drop(columns="kernel").reset_index(drop=True)
        pd.testing.assert_frame_equal(mine, alone.reset_index(drop=True), check_dtype=False)
    for table in (report.erts, report.budgets, report.pairwise, report.errors, report.instances):
        assert set(table["problem"]) == set(report.kernel_labels), table.columns[:4]


def test_the_markdown_has_a_section_per_kernel_cell_and_the_ceiling_of_each(folders):
    _, both = folders
    report = build_report(both)
    text = to_markdown(report)
    for problem, kernel in report.kernel_labels.values():
        assert f"map, {cell_problem(problem, kernel)} problem\n" in text
    assert "## The ceiling of each objective" in text
    assert " (map, problem, kernel) cells;" in text
    assert set(report.ceiling["kernel"]) == {"squared", ROBUST}
    # the same runs under both kernels: the same ceiling
    squared = report.ceiling[report.ceiling["kernel"] == "squared"].drop(columns="kernel").reset_index(drop=True)
    robust = report.ceiling[report.ceiling["kernel"] == ROBUST].drop(columns="kernel").reset_index(drop=True)
    pd.testing.assert_frame_equal(squared, robust)


def test_ceiling_csv_is_written_where_an_optimum_is_known_and_only_there(folders, tmp_path):
    squared, _ = folders
    suite = Path(shutil.copytree(squared, tmp_path / "suite"))
    report_folder(suite, "csv")
    table = pd.read_csv(suite / CEILING_FILE)
    assert list(table.columns[:9]) == [
        "map", "problem", "kernel", "instances", "reachable", "ceiling", "ceiling_low", "ceiling_high", "algorithm",
    ]  # fmt: skip
    assert len(table) == table[["map", "problem", "kernel", "algorithm"]].drop_duplicates().shape[0] == 8
    plain = write_fixture_results(tmp_path / "plain")  # no certified optimum
    report_folder(plain, "csv")
    assert not (plain / CEILING_FILE).exists()


def test_no_optimum_no_ceiling_section_nor_figure(pristine_results):
    report = build_report(pristine_results)
    assert report.ceiling.empty and report.within_reach.empty
    assert ceiling_figures(report.ceiling, report.within_reach) == []
    assert ceiling_html(report) == [] and "The ceiling" not in to_markdown(report)


def test_plot_kind_ceiling_draws_one_figure_and_the_page_embeds_it(folders, tmp_path):
    _, both = folders
    folder = Path(shutil.copytree(both, tmp_path / "both"))
    paths = plot_folder(folder, kind="ceiling")
    assert [path.name for path in paths] == ["ceiling.png"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    section = "\n".join(ceiling_html(build_report(folder)))
    assert 'id="ceiling"' in section and section.count('<img alt="ceiling"') == 1


def test_the_ioh_export_has_one_function_per_kernel_cell(folders, tmp_path):
    _, both = folders
    export_ioh(both, tmp_path / "ioh")
    functions = {algorithm: sorted(p.name for p in (tmp_path / "ioh" / algorithm).glob("*.json"))
                 for algorithm in ("pso", LEFT_OUT)}  # fmt: skip
    assert len(functions["pso"]) == 4 and len(functions[LEFT_OUT]) == 2
    assert any("truncated-0.3" in name for name in functions["pso"])
    assert not any("truncated-0.3" in name for name in functions[LEFT_OUT])


def test_reach_rows_word_the_counts_of_a_hand_built_table():
    columns = ["map", "problem", "kernel", "instances", "reachable", "ceiling", "low", "high"]
    ceiling = pd.DataFrame([("aces", "local", "squared", 4, 2, 0.5, 0.15, 0.85)], columns=columns)
    within = pd.DataFrame([{
        "map": "aces", "problem": "local", "kernel": "squared", "algorithm": "pso", "runs": 8, "successes": 3,
        "success": 3 / 8, "low": 0.137, "high": 0.694, "runs_in_reach": 4, "successes_in_reach": 3,
        "within_reach": 0.75, "within_low": 0.301, "within_high": 0.954, "solved": 3, "optimum-elsewhere": 4,
        "not-converged": 1,
    }])  # fmt: skip
    assert ceiling_rows(ceiling) == [["aces", "local", "squared", "4", "2", "0.50", "[0.15, 0.85]"]]
    assert reach_rows(ceiling, within) == [
        ["aces", "local", "squared", "pso", "0.50", "3/8", "[0.14, 0.69]", "3/4", "[0.30, 0.95]", "3 / 4 / 1"]
    ]
    no_reach = within.assign(runs_in_reach=0, successes_in_reach=0, within_reach=float("nan"))
    assert reach_rows(ceiling, no_reach)[0][7:9] == ["", ""]
