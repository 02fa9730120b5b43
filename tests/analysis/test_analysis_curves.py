"""Mean curves over seeds: the common horizon, carrying finished runs forward, and the stepwise common grid."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from support.results import FAILED_RUN

from slambench.analysis.curves import curves
from slambench.analysis.load import load_results
from slambench.errors import SlambenchError


@pytest.fixture(scope="module")
def results(pristine_results):
    return load_results(pristine_results)


def test_generation_curves_carry_finished_runs_to_the_common_horizon(results):
    table = curves(results, metric="best-so-far", x="generation")
    generations = results.generations
    assert not generations.empty
    for (map_name, problem), cell in generations.groupby(["map", "problem"]):
        horizon = cell["generation"].max()
        for algorithm, rows in cell.groupby("algorithm"):
            # Independent: pivot runs x generations, forward-fill the runs that stopped early, average.
            wide = rows.pivot(index="run_id", columns="generation", values="best_so_far_error")
            wide = wide.reindex(columns=range(1, horizon + 1)).ffill(axis=1)
            curve = table[
                (table["map"] == map_name) & (table["problem"] == problem) & (table["algorithm"] == algorithm)
            ]
            np.testing.assert_array_equal(curve["x"], np.arange(1, horizon + 1))
            np.testing.assert_allclose(curve["mean"], wide.mean(axis=0), rtol=1e-12)
            assert (curve["n_runs"] == len(wide)).all()
            last = rows.groupby("run_id")["generation"].max().to_numpy()
            np.testing.assert_array_equal(curve["n_running"], [(last >= g).sum() for g in range(1, horizon + 1)])
            assert (curve["low"] <= curve["mean"] + 1e-12).all() and (curve["mean"] <= curve["high"] + 1e-12).all()
    icp = generations[generations["algorithm"] == "icp"].groupby("run_id")["generation"].max()
    assert icp.max() < generations["generation"].max()  # the fixture's ICP does stop early


def test_failed_run_is_not_in_the_curves(results):
    map_name, problem, algorithm, _ = FAILED_RUN
    table = curves(results, metric="best", x="generation")
    curve = table[(table["map"] == map_name) & (table["problem"] == problem) & (table["algorithm"] == algorithm)]
    stored = results.runs
    n_ok = ((stored["map"] == map_name) & (stored["problem"] == problem) & (stored["algorithm"] == algorithm)
            & (stored["status"] == "ok")).sum()  # fmt: skip
    assert (curve["n_runs"] == n_ok).all() and curve["mean"].notna().all()


def test_evaluation_curves_are_stepwise_on_a_common_grid(results):
    table = curves(results, metric="best", x="evaluations")
    cell = table[(table["map"] == "real") & (table["problem"] == "local")]
    grid = np.unique(cell["x"])
    assert cell["algorithm"].nunique() > 1
    # Every algorithm is on the same grid: the union of the recorded evaluation counts of the cell.
    for _, curve in cell.groupby("algorithm"):
        np.testing.assert_array_equal(curve["x"], grid)
    pso = cell[cell["algorithm"] == "pso"].set_index("x")["mean"]
    assert pso.loc[pso.index < 30].isna().all()  # no pso run has a value before its first generation
    generations = results.generations
    pso_rows = generations[(generations["map"] == "real") & (generations["problem"] == "local")
                           & (generations["algorithm"] == "pso")]  # fmt: skip
    by_generation = pso_rows.groupby("generation")["best_error"].mean()
    np.testing.assert_allclose(pso.loc[[30, 60, 600]], by_generation.loc[[1, 2, 20]], rtol=1e-12)
    icp = cell[cell["algorithm"] == "icp"].set_index("x")["mean"]
    icp_final = generations[(generations["map"] == "real") & (generations["problem"] == "local")
                            & (generations["algorithm"] == "icp")].groupby("run_id")["best_error"].last()  # fmt: skip
    assert icp.iloc[-1] == pytest.approx(icp_final.mean())  # carried forward to the largest evaluation count


def test_seconds_curves_take_each_runs_previous_record(results):
    table = curves(results, metric="translation-error", x="seconds")
    generations = results.generations
    assert not table.empty
    for (map_name, problem), cell in table.groupby(["map", "problem"]):
        grids = [curve["x"].to_numpy() for _, curve in cell.groupby("algorithm")]
        assert len(grids) > 1 and all(np.array_equal(grids[0], grid) for grid in grids)
        grid = pd.DataFrame({"elapsed_s": grids[0]})
        for algorithm, curve in cell.groupby("algorithm"):
            rows = generations[(generations["map"] == map_name) & (generations["problem"] == problem)
                               & (generations["algorithm"] == algorithm)]  # fmt: skip
            # Independent: pandas' as-of join takes each run's last record at or before every grid time.
            per_run = [
                pd.merge_asof(grid, run.sort_values("elapsed_s"), on="elapsed_s")["translation_error_m"].to_numpy()
                for _, run in rows.groupby("run_id")
            ]
            expected = np.mean(per_run, axis=0)  # NaN until every run has a record
            np.testing.assert_allclose(curve["mean"].to_numpy(), expected, rtol=1e-12)
            assert np.isfinite(expected[-1])  # finished runs are carried forward to the cell's last time


def test_unknown_metric_or_axis(results):
    with pytest.raises(SlambenchError, match="--metric"):
        curves(results, metric="worst")
    with pytest.raises(SlambenchError, match="--x"):
        curves(results, x="iterations")


def test_the_vectorised_step_matrix_equals_each_runs_step_values():
    """curves' all-runs-at-once step matrix is the stack of the per-run reference, _step_values, in run order."""
    import numpy as np
    import pandas as pd

    from slambench.analysis.curves import _common_grid, _step_matrix, _step_values

    rng = np.random.default_rng(7)
    frames = []
    for run in range(40):
        n = int(rng.integers(1, 12))
        x = np.sort(rng.choice(np.arange(1.0, 60.0), size=n, replace=False)) * (1 + run % 3)
        frames.append(pd.DataFrame({"run_id": f"r{run:02d}", "x": x, "v": rng.normal(size=n)}))
    rows = pd.concat(frames).sample(frac=1.0, random_state=1)  # any order
    for integral in (True, False):
        grid = _common_grid(rows["x"].to_numpy(), integral=integral)
        grid = grid if integral else grid[::3]  # a coarser grid: several records per point, some past its end
        matrix, last_x = _step_matrix(rows, "x", "v", grid)
        expected = [
            _step_values(run["x"].to_numpy(), run["v"].to_numpy(), grid)
            for _, run in rows.sort_values("x").groupby("run_id", sort=True)
        ]
        np.testing.assert_array_equal(matrix, np.stack(expected))
        np.testing.assert_array_equal(last_x, rows.groupby("run_id", sort=True)["x"].max().to_numpy())


def test_a_method_that_counts_no_evaluations_has_no_curve_against_them_and_the_others_are_unchanged(results):
    import dataclasses

    uncounted = "pso"  # as if it were an open3d method: its generation rows carry no evaluations
    generations = results.generations.copy()
    generations["evaluations"] = generations["evaluations"].astype(float)
    generations.loc[generations["algorithm"] == uncounted, "evaluations"] = np.nan
    changed = dataclasses.replace(results, generations=generations)
    table = curves(changed, metric="best", x="evaluations")
    assert uncounted not in set(table["algorithm"]) and len(table)
    others = curves(
        dataclasses.replace(results, generations=results.generations[results.generations["algorithm"] != uncounted]),
        metric="best",
        x="evaluations",
    )
    pd.testing.assert_frame_equal(table.reset_index(drop=True), others.reset_index(drop=True))
    assert uncounted in set(curves(changed, metric="best", x="generation")["algorithm"])  # generations still plot
