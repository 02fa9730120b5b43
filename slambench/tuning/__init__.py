"""Tuning: each method's parameters searched with Optuna on training instances, judged on held-out ones.

The layer above engine, analysis and report: it runs grids (engine), scores their folders (analysis) and reports
the held-out grid (report). `tune(plan, labels, out)` is `slambench tune`: for each label, the study
(tuning.study), the importances and the sweep (tuning.sensitivity), the held-out grid (tuning.held_out), and
OUT/held_out.md over every method tuned into OUT so far.

May import: report, analysis, engine, answers, algorithms, search, maps, store (it is the top layer below cli).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from slambench.store.atomic import write_text_atomically
from slambench.tuning.config import TuningPlan, load_tuning
from slambench.tuning.study import MethodTuning, TuningOutcome

__all__ = ["MethodTuning", "TuningOutcome", "TuningPlan", "load_tuning", "tune"]

MANIFEST_FILE = "tuned.json"  # label -> its held-out folder and whether tuning changed the defaults


def tune(
    plan: TuningPlan,
    labels: list[str],
    out: Path,
    *,
    trials: int | None = None,
    workers: int = 2,
    scheduler: str | None = None,
    log: Callable[[str], None] = lambda line: None,
) -> list[TuningOutcome]:
    from slambench.tuning.held_out import run_held_out, write_held_out
    from slambench.tuning.sensitivity import importances, sweep, write_space

    tunings = [MethodTuning(plan, label, out, workers=workers, scheduler=scheduler, log=log) for label in labels]
    outcomes = []
    for tuning in tunings:  # every label checked (above) before the first runs
        outcome = tuning.tune(trials or plan.section.trials)
        write_space(tuning, outcome)
        ranked = importances(tuning, tuning.study())
        sweep(tuning, outcome, ranked, plan.section.sweep_points)
        folder = run_held_out(tuning, outcome)
        manifest = _manifest(out)
        manifest[tuning.label] = {"folder": folder.name, "improved": outcome.improved}
        write_text_atomically(out / MANIFEST_FILE, json.dumps(manifest, indent=1, sort_keys=True))
        write_held_out(
            out, {label: (out / label / item["folder"], item["improved"]) for label, item in manifest.items()}
        )
        outcomes.append(outcome)
    return outcomes


def _manifest(out: Path) -> dict:
    try:
        return json.loads((out / MANIFEST_FILE).read_text())
    except (OSError, ValueError):
        return {}
