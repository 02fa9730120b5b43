"""The results folder's format: the Parquet schemas (every column name defined here, once) and the folder's names.

results/<name>/grid.yaml                          the resolved grid, as run
results/<name>/runs/segment-<n>.parquet           one row per run, of many runs (presence of a row = done)
results/<name>/generations/segment-<n>.parquet    one row per generation of the same runs
results/<name>/.pending/{runs,generations}/<run_id>.parquet   a finished run not yet in a segment (hidden)

The folder is read and written through slambench.store.folder.ResultsFolder, whose docstring states its contract
(why a kill at any moment is safe); the layouts of earlier versions are read by slambench.store.legacy.
"""

from __future__ import annotations

import pyarrow as pa

from slambench.store.targets import (
    FIXED_BUDGETS,
    HIT_CPU_COLUMNS,
    STORED_TARGET_KEYS,
    SUCCESS_THRESHOLD_COLUMNS,
    budget_columns,
    hit_columns,
)

GENERATION_SCHEMA = pa.schema(
    [
        ("run_id", pa.string()),
        ("map", pa.string()),
        ("instance", pa.string()),  # the instance's stable id within its map entry
        ("problem", pa.string()),
        ("kernel", pa.string()),  # the objective's kernel (slambench.search.kernels label): every E column is under it
        ("algorithm", pa.string()),  # the entry's label (its name unless a label is given)
        ("seed", pa.int64()),
        ("generation", pa.int32()),  # 1-based
        ("evaluations", pa.int64()),  # cumulative
        ("best_error", pa.float64()),  # best of this generation (the paper's curve)
        ("best_so_far_error", pa.float64()),
        ("mean_error", pa.float64()),
        ("translation_error_m", pa.float64()),  # of the best-so-far pose against the ground truth
        ("rotation_error_rad", pa.float64()),
        ("elapsed_s", pa.float64()),  # wall time since the run's setup began
        ("cpu_s", pa.float64()),  # cumulative CPU time of the search (engine.cpu_time; setup not counted)
        ("best_x", pa.float64()),  # the best-so-far pose
        ("best_y", pa.float64()),
        ("best_alpha", pa.float64()),
    ]
)

# Each run's first hitting time of each standard target, from its generation rows (store.targets says which
# columns and what they mean): the report reads these, one row per run, not the generations.
TARGET_FIELDS = [
    *((name, pa.float64()) for name in SUCCESS_THRESHOLD_COLUMNS),
    *(
        field
        for key in STORED_TARGET_KEYS
        for field in (
            (hit_columns(key).generation, pa.int64()),
            (hit_columns(key).evaluations, pa.int64()),
            (hit_columns(key).cpu_s, pa.float64()),
        )
    ),
    *(
        field
        for budget in FIXED_BUDGETS
        for field in (
            (budget_columns(budget).success, pa.bool_()),
            (budget_columns(budget).translation_error_m, pa.float64()),
        )
    ),
]
TARGET_COLUMNS = tuple(name for name, _ in TARGET_FIELDS)

# A sequential run's figures (answers.trajectory; null in a single-scan run's row): the window's travel and scans,
# when it first localised for good (travel, scans, CPU seconds), the share of scans localised, lost events, and the
# trajectory errors after localisation (evo's APE and RPE, translation RMSE).
SEQUENCE_FIELDS = [
    ("travelled_m", pa.float64()),
    ("sequence_scans", pa.int64()),
    ("localised", pa.bool_()),
    ("localise_distance_m", pa.float64()),
    ("localise_scans", pa.int64()),
    ("localise_cpu_s", pa.float64()),
    ("localised_fraction", pa.float64()),
    ("lost_events", pa.int64()),
    ("ate_m", pa.float64()),
    ("rpe_m", pa.float64()),
]
SEQUENCE_COLUMNS = tuple(name for name, _ in SEQUENCE_FIELDS)

RUN_SCHEMA = pa.schema(
    [
        ("run_id", pa.string()),
        ("name", pa.string()),  # the grid's name
        ("map", pa.string()),
        ("instance", pa.string()),  # the instance's stable id within its map entry
        ("problem", pa.string()),
        ("kernel", pa.string()),  # the objective's kernel (`squared`, `truncated-0.3`): every E column is under it
        ("algorithm", pa.string()),  # label
        ("algorithm_name", pa.string()),  # registry name
        ("seed", pa.int64()),
        ("params", pa.string()),  # JSON of the parameters as given
        ("objective", pa.string()),
        ("population", pa.int64()),
        ("generations", pa.int64()),  # as configured (or derived from the budget)
        ("generations_run", pa.int64()),  # ICP may stop early; a budget may take more steps than generations
        ("budget", pa.int64()),  # evaluations per run when the grid gives a budget, else null
        ("time_budget_s", pa.float64()),  # CPU seconds of search per run when the grid gives them, else null
        ("status", pa.string()),  # ok | failed
        ("message", pa.string()),
        ("stop", pa.string()),  # why the run ended: one of STOPS (null in rows stored before it existed)
        ("best_error", pa.float64()),  # best-so-far error under the run's objective
        ("exact_best_error", pa.float64()),  # the same pose under the exact KD-tree objective
        ("truth_error", pa.float64()),  # exact E at the ground truth, for reference
        ("degeneracy", pa.float64()),  # the instance's degeneracy measure at the truth (small: corridor-like)
        ("optimum_error", pa.float64()),  # E* (exact), the certified global minimum of E in the box
        ("optimum_gap", pa.float64()),  # the certificate's gap reached by the branch and bound
        ("optimum_x", pa.float64()),  # E*'s pose
        ("optimum_y", pa.float64()),
        ("optimum_alpha", pa.float64()),
        ("optimum_translation_m", pa.float64()),  # E*'s pose against the ground truth
        ("optimum_rotation_rad", pa.float64()),
        ("outcome", pa.string()),  # solved | optimum-elsewhere | not-converged (null without E*)
        ("truth_offset_m", pa.float64()),  # the instance's reference pose against its log's pose (answers.truth)
        ("truth_offset_rad", pa.float64()),  # 0 where the truth is not a log's (artificial scene, given truth)
        ("prior_source", pa.string()),  # where the box comes from (search.prior): drawn, start, box, truth, global
        ("prior_x", pa.float64()),  # the prior's estimate, the box's centre (tracking: the first scan's box)
        ("prior_y", pa.float64()),
        ("prior_alpha", pa.float64()),
        ("prior_offset_m", pa.float64()),  # the truth against the prior's estimate (null in older folders)
        ("prior_offset_rad", pa.float64()),
        ("x", pa.float64()),
        ("y", pa.float64()),
        ("alpha", pa.float64()),
        ("translation_error_m", pa.float64()),
        ("rotation_error_rad", pa.float64()),
        ("success", pa.bool_()),
        ("evaluations", pa.int64()),
        ("elapsed_s", pa.float64()),  # wall time of the run from its setup on
        ("cpu_s", pa.float64()),  # CPU time of the search (engine.cpu_time), the time budget's measure
        ("setup_s", pa.float64()),  # CPU time of the algorithm's setup() (per-map precomputation), apart
        ("slambench_version", pa.string()),
        ("algorithm_version", pa.string()),  # the method's behaviour version (Algorithm.version), part of run_id
        ("python_version", pa.string()),
        ("numpy_version", pa.string()),
        ("machine_cpu", pa.string()),  # the CPU model of the machine the run ran on (engine.machine)
        ("machine_cores", pa.int64()),
        ("machine_calibration_s", pa.float64()),  # CPU seconds of the fixed reference workload, once per process
        ("created_at", pa.timestamp("us", tz="UTC")),
        *TARGET_FIELDS,
        *SEQUENCE_FIELDS,
    ]
)

# Why a run ended (engine.loop.RunEnd): by its method's own rule (`finished`: converged, search complete; `stalled`:
# a step that spent nothing), by the grid's limit (`budget` of evaluations, `generations`, `time` budget, `timeout`),
# or by an error (`failed`).
STOPS = ("finished", "stalled", "budget", "generations", "time", "timeout", "failed")
OUTCOMES = ("solved", "optimum-elsewhere", "not-converged")  # the values of a run row's `outcome` (answers.outcomes)
DEFAULT_KERNEL = "squared"  # the `kernel` of rows stored before there was one (slambench.search.kernels)
# The only columns that may differ between identical runs (of the runs and of the generations tables).
MACHINE_COLUMNS = ("machine_cpu", "machine_cores", "machine_calibration_s")  # where it ran, not what it found
TIMING_COLUMNS = ("elapsed_s", "cpu_s", "setup_s", "created_at", *MACHINE_COLUMNS, *HIT_CPU_COLUMNS, "localise_cpu_s")

GRID_FILE = "grid.yaml"
RUNS_DIR = "runs"
GENERATIONS_DIR = "generations"
PENDING_DIR = ".pending"  # hidden: pyarrow's and DuckDB's discovery skip it
LOCK_FILE = ".slambench.lock"  # flock-ed while a `slambench run` writes the folder; holds its owner
