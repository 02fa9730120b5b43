"""Tuning: each method's parameters searched with Optuna on training instances, judged on held-out ones.

The layer above engine, analysis and report: it runs grids (engine), scores their folders (analysis) and reports
the held-out grid (report). `tune(plan, labels, out)` is `slambench tune`: for each label, one study per
sampler seed (tuning.study), the seed chosen by its training score (`choose`: its entry is OUT/LABEL/tuned.yaml),
the importances over every seed's trials and the sweep around the chosen entry (tuning.sensitivity), the held-out
grid of every seed's entry (tuning.held_out), and OUT/held_out.md over every method tuned into OUT so far.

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

# label -> each sampler seed's held-out folder, whether it changed the defaults, its training runs; the seed chosen
MANIFEST_FILE = "tuned.json"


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
    """Tune each label once per sampler seed; return the chosen outcome of each label (`choose`)."""
    from slambench.tuning.held_out import run_held_out, write_held_out
    from slambench.tuning.sensitivity import importances, interactions, sweep, write_space

    def tuning_of(label: str, seed: int) -> MethodTuning:
        return MethodTuning(plan, label, out, sampler_seed=seed, workers=workers, scheduler=scheduler, log=log)

    tunings = {label: [tuning_of(label, seed) for seed in plan.section.seeds] for label in labels}
    chosen_outcomes = []
    for label, studies in tunings.items():  # every label checked (above) before the first runs
        outcomes = [study.tune(trials or plan.section.trials) for study in studies]
        index = choose(outcomes)
        tuning, outcome = studies[index], outcomes[index]
        note = (
            f"chosen of {len(outcomes)} sampler seeds ({', '.join(str(o.sampler_seed) for o in outcomes)}) by the"
            " training score"
            if len(outcomes) > 1
            else ""
        )
        tuning.write_tuned(outcome, tuning.folder, note)
        write_pooled_trials(studies)
        write_space(tuning, outcome)
        complete = [trial for study in studies for trial in completed_trials(study)]
        ranked = importances(tuning, complete)
        interactions(tuning, complete, ranked)
        sweep(tuning, outcome, ranked, plan.section.sweep_points)
        folders = {o.sampler_seed: run_held_out(study, o) for study, o in zip(studies, outcomes, strict=True)}
        manifest = _manifest(out)
        manifest[label] = {
            "chosen": outcome.sampler_seed,
            "seeds": {str(o.sampler_seed): {"folder": folders[o.sampler_seed].name, "improved": o.improved,
                                            "training_runs": o.training_runs} for o in outcomes},
        }  # fmt: skip
        write_text_atomically(out / MANIFEST_FILE, json.dumps(manifest, indent=1, sort_keys=True))
        write_held_out(out, _held_out_folders(out, manifest), seen_maps=trained_maps(plan))
        chosen_outcomes.append(outcome)
    return chosen_outcomes


def trained_maps(plan: TuningPlan) -> frozenset[str]:
    """The test grid's map entries that the training grid also draws instances from (by entry name)."""
    return frozenset(entry["name"] for entry in plan.train.maps) & frozenset(entry["name"] for entry in plan.test.maps)


def choose(outcomes: list[TuningOutcome]) -> int:
    """The sampler seed whose tuned entry is given as the method's: the best training score among the studies
    that beat the defaults (the first seed's where none did). Chosen on training instances only: the held-out
    verdict of every seed's entry is reported beside it."""
    improved = [index for index, outcome in enumerate(outcomes) if outcome.improved and outcome.best is not None]
    if not improved:
        return 0
    return max(improved, key=lambda index: (outcomes[index].best.score, -index))


def completed_trials(tuning: MethodTuning) -> list:
    import optuna

    return tuning.study().get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def write_pooled_trials(studies: list[MethodTuning]) -> None:
    """LABEL/trials.csv: every sampler seed's trials.csv, one after the other, with a `sampler_seed` column."""
    import pandas as pd

    from slambench.report.sensitivity import TRIALS_FILE

    tables = []
    for study in studies:
        path = study.seed_folder / TRIALS_FILE
        if path.exists():
            tables.append(pd.read_csv(path).assign(sampler_seed=study.seed))
    if tables:
        write_text_atomically(studies[0].folder / TRIALS_FILE, pd.concat(tables).to_csv(index=False))


def _held_out_folders(out: Path, manifest: dict) -> dict[str, list[tuple[int, Path, bool, bool]]]:
    """label -> [(sampler seed, its held-out folder, improved, chosen)] from the manifest."""
    folders = {}
    for label, item in manifest.items():
        if "seeds" not in item:  # a manifest written before sampler seeds: one study, seed 0
            item = {"chosen": 0, "seeds": {"0": item}}
        folders[label] = [
            (int(seed), out / label / entry["folder"], bool(entry["improved"]), int(seed) == int(item["chosen"]))
            for seed, entry in sorted(item["seeds"].items(), key=lambda pair: int(pair[0]))
        ]
    return folders


def _manifest(out: Path) -> dict:
    try:
        return json.loads((out / MANIFEST_FILE).read_text())
    except (OSError, ValueError):
        return {}
