"""Figures: one non-empty image per (map, problem) and metric at the documented size, in each format."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from support.results import CELLS, write_fixture_results

from slambench.analysis.load import load_results
from slambench.errors import SlambenchError
from slambench.report.plots import BOXPLOT_SIZE_IN, CURVE_SIZE_IN, boxplot_figure, plot_folder
from slambench.report.style import DPI, FALLBACK_COLORS, KNOWN_COLORS, algorithm_color, save_figure


def _png_size(path: Path) -> tuple[int, int]:
    header = path.read_bytes()[:24]
    assert header[:8] == b"\x89PNG\r\n\x1a\n" and header[12:16] == b"IHDR"
    return struct.unpack(">II", header[16:24])


def _pixels(size_in: tuple[float, float]) -> tuple[int, int]:
    return round(size_in[0] * DPI), round(size_in[1] * DPI)


@pytest.fixture(scope="module")
def one_cell_folder(tmp_path_factory) -> Path:
    # Format and option tests need one cell only: half the drawing time.
    return write_fixture_results(tmp_path_factory.mktemp("plots") / "one-cell", seeds=3, cells=CELLS[:1])


@pytest.mark.parametrize("metric", ["best", "best-so-far", "translation-error"])
def test_one_png_per_cell_and_metric_at_the_expected_size(results_folder, metric):
    paths = plot_folder(results_folder, metric=metric)
    curves = [results_folder / "plots" / f"{m}_{p}_{metric}_generation.png" for m, p in CELLS]
    boxes = [results_folder / "plots" / f"{m}_{p}_final_boxplot.png" for m, p in CELLS]
    assert paths == curves + boxes
    assert sorted(p.name for p in (results_folder / "plots").iterdir()) == sorted(p.name for p in paths)
    for path in curves:
        assert _png_size(path) == _pixels(CURVE_SIZE_IN)
    for path in boxes:
        assert _png_size(path) == _pixels(BOXPLOT_SIZE_IN)


@pytest.mark.parametrize(
    ("fmt", "magic"), [("svg", b"<?xml"), ("pdf", b"%PDF-")]
)  # fmt: skip
def test_vector_formats(one_cell_folder, fmt, magic):
    paths = plot_folder(one_cell_folder, fmt=fmt, x="evaluations", log=True)
    assert [p.suffix for p in paths] == [f".{fmt}", f".{fmt}"]
    assert paths[0].name == "artificial_global_best_evaluations." + fmt
    for path in paths:
        content = path.read_bytes()
        assert content.startswith(magic) and len(content) > 5000
        if fmt == "svg":
            assert b"<svg" in content[:2000]


def test_same_folder_draws_the_same_bytes(one_cell_folder):
    first = [p.read_bytes() for p in plot_folder(one_cell_folder, x="seconds")]
    second = [p.read_bytes() for p in plot_folder(one_cell_folder, x="seconds")]
    assert first == second


@pytest.mark.parametrize(
    ("option", "value"), [("x", "iterations"), ("metric", "worst"), ("fmt", "jpg")]
)  # fmt: skip
def test_bad_options_write_nothing(one_cell_folder, tmp_path, option, value):
    with pytest.raises(SlambenchError) as raised:
        plot_folder(tmp_path, **{option: value})  # the option is checked before the folder is read
    assert "\n" not in str(raised.value) and value in str(raised.value)
    assert not (tmp_path / "plots").exists()


def test_colours_are_fixed_and_distinct_for_the_built_in_methods_and_deterministic_otherwise():
    from slambench.algorithms import BUILTIN_MODULES, registered

    built_in = {name for name, cls in registered().items() if cls.__module__ in BUILTIN_MODULES}
    assert len(built_in) == 23 and built_in <= set(KNOWN_COLORS)  # every built-in method has its own colour
    assert len(set(KNOWN_COLORS.values())) == len(KNOWN_COLORS)
    assert algorithm_color("pso") == KNOWN_COLORS["pso"]
    assert algorithm_color("pso-fast") == algorithm_color("pso-fast") in FALLBACK_COLORS
    assert not set(FALLBACK_COLORS) & set(KNOWN_COLORS.values())
    assert len({algorithm_color(f"label-{i}") for i in range(50)}) > 1


def test_boxplot_of_an_algorithm_without_ok_runs(pristine_results, tmp_path):
    runs = load_results(pristine_results, generations=False).runs
    cell = runs[runs["map"] == "real"].copy()
    all_failed = cell["algorithm"] == "pso"
    cell.loc[all_failed, "status"] = "failed"
    cell.loc[all_failed, ["best_error", "translation_error_m"]] = np.nan
    figure = boxplot_figure(cell, "real", "local", truth_error=3.25)
    assert "pso\nn=0, 5 failed" in [tick.get_text() for tick in figure.axes[0].get_xticklabels()]
    assert _png_size(save_figure(figure, tmp_path / "box.png")) == _pixels(BOXPLOT_SIZE_IN)
