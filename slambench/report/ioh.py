"""`slambench export DIR --format ioh --out OUT`: the runs in the IOHprofiler format, as IOHexperimenter's
Analyzer logger writes it (JSON meta data, version 0.3.3 and later), for IOHanalyzer and iohinspector.

OUT/<algorithm>/IOHprofiler_f<id>_<map>-<problem>.json           meta data of one function for one algorithm
OUT/<algorithm>/data_f<id>_<map>-<problem>/IOHprofiler_f<id>_DIM3.dat   its runs, one block per run
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd

from slambench import __version__
from slambench.analysis.kernel_cells import split_by_kernel
from slambench.analysis.load import load_results
from slambench.errors import InputError

DIMENSION = 3
COLUMNS = ("evaluations", "raw_y", "translation_error_m")
MISSING = "None"  # IOHexperimenter's Analyzer writes this for a value it does not have


def export_ioh(folder: Path, out: Path) -> list[Path]:
    """Write the export of a results folder into `out` (created); return the files written.

    One "function" per (map, problem) cell (ids 1.. in sorted order; per (map, problem, kernel) in a folder under
    several kernels, whose problem is then "<problem> (<kernel>)": analysis.kernel_cells), dimension 3 (x, y,
    alpha), instances the cell's slambench instances numbered 1.. in sorted id order (the mapping is in each
    JSON's experiment_attributes as "slambench_instances"), one run per (instance, seed) with its seed as a run
    attribute. Each block starts with the header line, then one row per generation: cumulative evaluations,
    raw_y = the best-so-far E (under the run's objective; minimisation), translation_error_m (of the best-so-far
    pose) as an extra column. IOH readers start a run at evaluation 1, and the generation table starts at the end
    of the first generation (30 evaluations for a population of 30), so a run whose first row is later gets a
    row "1 None None" first: the logger's own notation for a value not recorded (iohinspector drops it).
    """
    results = split_by_kernel(load_results(Path(folder)))  # E of two kernels is two functions
    generations = results.generations.sort_values(["run_id", "evaluations"], kind="stable")
    runs = results.ok_runs.set_index("run_id")
    cells = sorted(generations.groupby(["map", "problem"]).groups)
    instance_ids = {
        map_name: {instance: index for index, instance in enumerate(sorted(rows["instance"].unique()), 1)}
        for map_name, rows in results.ok_runs.groupby("map")
    }
    files: dict[Path, str] = {}
    for function_id, (map_name, problem) in enumerate(cells, 1):
        function_name = _slug(f"{map_name}-{problem}")
        cell = generations[(generations["map"] == map_name) & (generations["problem"] == problem)]
        numbering = instance_ids[map_name]
        for algorithm, rows in cell.groupby("algorithm", sort=True):
            order = runs.loc[rows["run_id"].unique()].sort_values(["instance", "seed"]).index
            data_path = f"data_f{function_id}_{function_name}/IOHprofiler_f{function_id}_DIM{DIMENSION}.dat"
            blocks, meta_runs = [], []
            for run_id in order:
                run_rows = rows[rows["run_id"] == run_id]
                blocks.append(_block(run_rows))
                meta_runs.append(_run_meta(runs.loc[run_id], run_rows, numbering))
            mapping = " ".join(f"{number}={instance}" for instance, number in numbering.items())
            meta = {
                "version": "0.3.5",
                "suite": "slambench",
                "function_id": function_id,
                "function_name": function_name,
                "maximization": False,
                "algorithm": {"name": algorithm, "info": f"slambench {__version__}, results {results.folder.name}"},
                "experiment_attributes": [
                    {"slambench_map": map_name},
                    {"slambench_problem": problem},
                    {"slambench_instances": mapping},
                ],  # fmt: skip
                "run_attributes": ["seed"],
                "attributes": list(COLUMNS),
                "scenarios": [{"dimension": DIMENSION, "path": data_path, "runs": meta_runs}],
            }
            root = Path(out) / _slug(algorithm)
            files[root / f"IOHprofiler_f{function_id}_{function_name}.json"] = json.dumps(meta, indent=1) + "\n"
            files[root / data_path] = "".join(blocks)
    _write_all(Path(out), files)
    return sorted(files)


def _block(rows: pd.DataFrame) -> str:
    """One run's lines: the header, "1 None None" when the first generation ends later, one row per generation."""
    lines = [" ".join(COLUMNS)]
    evaluations = rows["evaluations"].to_numpy()
    if evaluations[0] > 1:
        lines.append(f"1 {MISSING} {MISSING}")
    for count, error, translation in zip(
        evaluations, rows["best_so_far_error"].to_numpy(float), rows["translation_error_m"].to_numpy(float), strict=True
    ):
        lines.append(f"{int(count)} {float(error)!r} {float(translation)!r}")  # repr: the exact float back
    return "\n".join(lines) + "\n"


def _run_meta(run: pd.Series, rows: pd.DataFrame, numbering: dict[str, int]) -> dict:
    best = rows["best_so_far_error"].to_numpy(float)
    first_best = int(rows["evaluations"].to_numpy()[best.argmin()])
    return {
        "instance": numbering[run["instance"]],
        "evals": int(rows["evaluations"].max()),
        "best": {"evals": first_best, "y": float(best.min()), "x": [float(run["x"]), float(run["y"]),
                                                                     float(run["alpha"])]},
        "seed": int(run["seed"]),
    }  # fmt: skip


def _write_all(out: Path, files: dict[Path, str]) -> None:
    try:
        for path, text in files.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
    except OSError as error:
        raise InputError(f"cannot write the export ({error.strerror or error.__class__.__name__})", key="--out",
                         source=out) from None  # fmt: skip


def _slug(name: str) -> str:
    # IOH file names use "_" between their fields; keep it out of the names.
    return re.sub(r"[^A-Za-z0-9.-]+", "-", str(name))
