"""Mean curves over seeds with 95% bootstrap bands, on a common x grid (generations, evaluations or seconds)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from slambench.analysis.load import CELL, METRICS, X_AXES, Results, check_option
from slambench.analysis.stats import bootstrap_mean_band

MAX_GRID_POINTS = 500  # evaluations / seconds axes: at most this many points on the common grid


def curves(results: Results, *, metric: str = "best", x: str = "generation") -> pd.DataFrame:
    """Every algorithm's mean curve over seeds with its 95% bootstrap band, per (map, problem).

    Returns one row per (map, problem, algorithm, x point): n_runs, x, n_running (runs whose last record is at or
    after x: the others contribute their carried-forward final value), mean, low, high.

    Every run's curve is first put on a grid common to its (map, problem) cell, stepwise: the value at a grid
    point is the run's value at its last record at or before that point, so that seeds (and algorithms) are
    averaged at the same x.
    - x = generation: the grid is 1 .. the cell's largest generation. ICP stops early (once its error stops
      changing) and so has fewer generations; its last value is carried forward to the common horizon, because
      that pose is what the run delivers at every later generation, and because averaging only the seeds still
      running would make the mean jump each time one stops.
    - x = evaluations or seconds: the records of different runs fall at different x (ICP spends 2 evaluations per
      generation, the others a population; wall time varies), so each run is interpolated onto a common grid
      (the union of the recorded x values, or MAX_GRID_POINTS evenly spaced ones when that is larger), again
      stepwise and carried forward after the run ends. Before a run's first record it has no value, and the
      algorithm's mean starts where all its runs have one. Rows without an x (the evaluations of a method that
      counts none) are left out.
    """
    column = check_option(metric, METRICS, "--metric")
    x_column = check_option(x, X_AXES, "--x")
    frames = []
    # A method that counts no evaluations (Algorithm.counts_evaluations) has none to plot against: no curve there.
    generations = results.generations[results.generations[x_column].notna()]
    for cell_key, cell in generations.groupby(CELL, sort=True):
        grid = _common_grid(cell[x_column].to_numpy(dtype=float), integral=(x == "generation"))
        for algorithm, rows in cell.groupby("algorithm", sort=True):
            matrix, last_x = _step_matrix(rows, x_column, column, grid)
            mean, low, high = bootstrap_mean_band(matrix)
            frames.append(
                pd.DataFrame(
                    {
                        "map": cell_key[0],
                        "problem": cell_key[1],
                        "algorithm": algorithm,
                        "n_runs": matrix.shape[0],
                        "x": grid,
                        "n_running": (last_x[:, None] >= grid[None, :]).sum(axis=0),
                        "mean": mean,
                        "low": low,
                        "high": high,
                    }
                )
            )
    return pd.concat(frames, ignore_index=True)


def _common_grid(x_values: np.ndarray, *, integral: bool) -> np.ndarray:
    if integral:
        return np.arange(1.0, x_values.max() + 1.0)
    unique = np.unique(x_values)
    if unique.size <= MAX_GRID_POINTS:
        return unique
    return np.linspace(unique[0], unique[-1], MAX_GRID_POINTS)


def _step_matrix(rows: pd.DataFrame, x_column: str, column: str, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Every run's _step_values on `grid`, one row per run in run_id order, and each run's last x; computed for
    all runs at once (a Python loop over the runs costs 40 s for 20,000 of them): each record goes to the first
    grid point at or after its x (the last record wins where several do), then values are carried forward."""
    rows = rows.sort_values(["run_id", x_column], kind="stable")
    run_ids, run_index = np.unique(rows["run_id"].to_numpy(), return_inverse=True)
    x_values = rows[x_column].to_numpy(dtype=float)
    point = np.searchsorted(grid, x_values, side="left")
    inside = point < grid.size  # a record past the grid's last point is never shown
    slot = run_index[inside] * grid.size + point[inside]
    values = rows[column].to_numpy(dtype=float)[inside]
    # the last record per slot (records are in x order within a run)
    last = np.flatnonzero(np.append(slot[1:] != slot[:-1], True))
    flat = np.full(run_ids.size * grid.size, np.nan)
    filled = np.zeros(run_ids.size * grid.size, dtype=bool)
    flat[slot[last]], filled[slot[last]] = values[last], True
    matrix, filled = flat.reshape(run_ids.size, grid.size), filled.reshape(run_ids.size, grid.size)
    # carry forward: each point takes the value of the last filled point at or before it
    source = np.where(filled, np.arange(grid.size)[None, :], -1)
    source = np.maximum.accumulate(source, axis=1)
    carried = np.take_along_axis(matrix, np.maximum(source, 0), axis=1)
    last_x = np.full(run_ids.size, -np.inf)
    np.maximum.at(last_x, run_index, x_values)
    return np.where(source >= 0, carried, np.nan), last_x


def _step_values(x_values: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """A run's value at each grid point: that of its last record at or before it (NaN before its first).

    The one-run reference that _step_matrix is tested against."""
    index = np.searchsorted(x_values, grid, side="right") - 1
    stepped = values[np.maximum(index, 0)]
    return np.where(index >= 0, stepped, np.nan)
