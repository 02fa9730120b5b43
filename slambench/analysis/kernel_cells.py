"""The report's cells when a results folder holds runs under more than one kernel.

A cell of the report is (map, problem): every table (ranking, pairwise tests, ERT, fixed budgets, final E, per
instance) and every figure groups by analysis.load.CELL / GROUP. Runs under different kernels are different
objectives (their E values are not comparable, each has its own certified optimum E*), so with several kernels a
cell is (map, problem, kernel). Rather than thread a third key through every table, the problem of each run
and generation row is relabelled "<problem> (<kernel>)" (say `global (truncated-0.3)`): each (map, labelled
problem) is then exactly one (map, problem, kernel), every table and figure splits by kernel as it is, and
summary.csv gets its `problem` and `kernel` columns back (kernel_columns). A folder under one kernel (or
without a `kernel` column) is returned unchanged: its cells stay (map, problem) and its report names no kernel.
"""

from __future__ import annotations

from dataclasses import replace

import pandas as pd

from slambench.analysis.load import Results


def kernel_labels(runs: pd.DataFrame) -> dict[str, tuple[str, str]]:
    """Labelled problem -> (problem, kernel) for the folder's runs; empty when they are under one kernel."""
    if "kernel" not in runs.columns or runs["kernel"].nunique() <= 1:
        return {}
    pairs = runs[["problem", "kernel"]].drop_duplicates().itertuples(index=False)
    return {cell_problem(problem, kernel): (problem, kernel) for problem, kernel in pairs}


def cell_problem(problem: str, kernel: str) -> str:
    """The `problem` label of a (problem, kernel) cell: `global (truncated-0.3)`."""
    return f"{problem} ({kernel})"


def split_by_kernel(results: Results) -> Results:
    """The results with the problem of every run and generation row labelled by its kernel when they hold more than
    one kernel; the same object otherwise."""
    runs = results.runs
    if not kernel_labels(runs):
        return results
    labels = pd.Series([cell_problem(p, k) for p, k in zip(runs["problem"], runs["kernel"], strict=True)],
                       index=runs.index)  # fmt: skip
    runs = runs.assign(problem=labels)
    generations = results.generations
    if len(generations):
        generations = generations.assign(problem=generations["run_id"].map(runs.set_index("run_id")["problem"]))
    return replace(results, runs=runs, generations=generations)


def kernel_columns(table: pd.DataFrame, labels: dict[str, tuple[str, str]]) -> pd.DataFrame:
    """A table keyed by labelled problems with its `problem` restored and a `kernel` column right after it; the
    table itself when `labels` is empty (one kernel)."""
    if not labels or "problem" not in table.columns:
        return table
    problem, kernel = zip(*(labels[label] for label in table["problem"]), strict=True) if len(table) else ((), ())
    table = table.assign(problem=list(problem))
    table.insert(table.columns.get_loc("problem") + 1, "kernel", list(kernel))
    return table
