"""The paper's claims, checked one by one against a results folder.

Each claim is judged on the paper's own measure: the best error of the generation, averaged over the runs
(a run that stopped early, ICP, keeps its last value), at the generation the claim names (the last one
unless it says otherwise). Where a claim says one method is best, the verdict also gives the two-sided
Mann-Whitney p-value of that method's final values against the runner-up's, so a reader sees whether
10 runs separate them.

Maps take their role from their name: a map whose name contains "artificial" plays the paper's
artificial map, one containing "real" its real map (so `artificial`/`real` and the paper's original
`paper-artificial`/`paper-real` are both checked).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from slambench.analysis.curves import curves
from slambench.analysis.load import Results, load_results
from slambench.analysis.stats import mann_whitney_p
from slambench.store.atomic import write_text_atomically

METAHEURISTICS = ("sga", "pso", "qiga", "gaqpr")
QUANTUM = ("qiga", "gaqpr")
CLAIMS_FILE = "claims.md"


@dataclass(frozen=True)
class Verdict:
    claim: str
    map: str
    agrees: bool | None  # None: the folder lacks what the claim needs
    evidence: str


@dataclass(frozen=True)
class Cell:
    """One (map, problem) cell: mean curves of the best error of each generation, and final values per run."""

    map: str
    problem: str
    mean: pd.DataFrame  # index generation, one column per algorithm
    final: dict[str, np.ndarray]  # algorithm -> final best error of the generation, per run
    evaluations: dict[str, float]  # algorithm -> mean evaluations per run

    def has(self, *algorithms: str) -> bool:
        return all(name in self.mean.columns for name in algorithms)

    def final_mean(self) -> pd.Series:
        return self.mean.iloc[-1].sort_values()

    def at(self, generation: int) -> pd.Series:
        return self.mean.loc[min(generation, self.mean.index.max())].sort_values()

    def order(self, algorithms: tuple[str, ...] | None = None) -> list[str]:
        final = self.final_mean()
        return [name for name in final.index if algorithms is None or name in algorithms]

    def p_best(self, best: str, other: str) -> float:
        return mann_whitney_p(self.final[best], self.final[other])


def check_claims(results: Results) -> list[Verdict]:
    """Every claim for every map of the folder that can play the artificial or the real map."""
    cells = _cells(results)
    verdicts: list[Verdict] = []
    for claim_role, claim_problem, check in CLAIMS:
        for (map_name, problem), cell in sorted(cells.items()):
            role = "artificial" if "artificial" in map_name else "real" if "real" in map_name else None
            if role is not None and claim_problem == problem and claim_role in (role, "both"):
                verdicts.append(check(cell))
    return verdicts


def claims_markdown(verdicts: list[Verdict], folder: Path) -> str:
    lines = [
        f"# The paper's claims against {folder}",
        "",
        "Measure: the best error E of the generation, averaged over the runs (the paper's curves); ICP's runs keep",
        "their last value after they stop. p: two-sided Mann-Whitney U test of the final values of the method the",
        "claim names against its strongest rival (the runner-up, or the leader when the named method is not first).",
        "",
        "| claim | map | verdict | evidence |",
        "|---|---|---|---|",
    ]
    words = {True: "agrees", False: "**disagrees**", None: "cannot tell"}
    lines += [f"| {v.claim} | {v.map} | {words[v.agrees]} | {v.evidence} |" for v in verdicts]
    return "\n".join(lines) + "\n"


def claims_folder(folder: Path) -> str:
    """Check the claims on a results folder, write folder/claims.md and return its text."""
    folder = Path(folder)
    text = claims_markdown(check_claims(load_results(folder)), folder)
    write_text_atomically(folder / CLAIMS_FILE, text)
    return text


# --------------------------------------------------------------------------------------------- the cells


def _cells(results: Results) -> dict[tuple[str, str], Cell]:
    mean_curves = curves(results, metric="best", x="generation")
    ok = results.ok_runs
    generations = results.generations.sort_values("generation")
    last = generations.groupby("run_id").tail(1)  # a run's final generation (ICP's last iteration)
    cells = {}
    for (map_name, problem), rows in mean_curves.groupby(["map", "problem"]):
        mean = rows.pivot(index="x", columns="algorithm", values="mean")
        mean.index = mean.index.astype(int)
        in_cell = last[(last["map"] == map_name) & (last["problem"] == problem)]
        final = {name: group["best_error"].to_numpy() for name, group in in_cell.groupby("algorithm")}
        runs = ok[(ok["map"] == map_name) & (ok["problem"] == problem)]
        evaluations = runs.groupby("algorithm")["evaluations"].mean().to_dict()
        cells[(map_name, problem)] = Cell(map_name, problem, mean, final, evaluations)
    return cells


# -------------------------------------------------------------------------------------------- the claims


def _values(series: pd.Series, names: list[str] | None = None) -> str:
    names = list(series.index) if names is None else names
    return ", ".join(f"{name} {series[name]:.4g}" for name in names)


def _missing(claim: str, cell: Cell, *names: str) -> Verdict:
    absent = [name for name in names if name not in cell.mean.columns]
    return Verdict(claim, cell.map, None, f"no runs of {', '.join(absent)} in this cell")


def _best_is(claim: str, cell: Cell, best: str, among: tuple[str, ...] | None = None) -> Verdict:
    # The claim compares the named method with those of `among` that the cell holds (all when None).
    names = tuple(name for name in (among or cell.mean.columns) if name in cell.mean.columns)
    if best not in names or len(names) < 2:
        return _missing(claim, cell, best, *(among or ()))
    order = cell.order(names)
    final = cell.final_mean()
    runner_up = order[1] if order[0] == best else order[0]
    p = cell.p_best(best, runner_up)
    return Verdict(
        claim, cell.map, order[0] == best, f"final mean: {_values(final, order)}; p({best} vs {runner_up}) = {p:.2g}"
    )


def local_icp_best(cell: Cell) -> Verdict:
    return _best_is("1. local: ICP is best", cell, "icp")


def local_icp_fewer_evaluations(cell: Cell) -> Verdict:
    claim = "1. local: ICP needs about 30 times fewer evaluations"
    others = [name for name in METAHEURISTICS if name in cell.evaluations]
    if "icp" not in cell.evaluations or not others:
        return _missing(claim, cell, "icp", *METAHEURISTICS)
    ratio = np.mean([cell.evaluations[name] for name in others]) / cell.evaluations["icp"]
    return Verdict(
        claim,
        cell.map,
        bool(ratio >= 15),  # "about 30": at least half of it
        f"ICP {cell.evaluations['icp']:.0f} evaluations per run on average, the metaheuristics "
        f"{np.mean([cell.evaluations[n] for n in others]):.0f}: {ratio:.0f} times fewer",
    )


def local_pso_best_metaheuristic(cell: Cell) -> Verdict:
    return _best_is("1. local: PSO is the best metaheuristic", cell, "pso", METAHEURISTICS)


def global_icp_worst(cell: Cell, claim: str) -> Verdict:
    if not cell.has("icp") or len(cell.mean.columns) < 2:
        return _missing(claim, cell, "icp")
    order = cell.order()
    return Verdict(claim, cell.map, order[-1] == "icp", f"final mean: {_values(cell.final_mean(), order)}")


def artificial_global_order(cell: Cell) -> Verdict:
    claim = "2. global, artificial: QIGA, then GAQPR, then PSO are best"
    if not cell.has("qiga", "gaqpr", "pso"):
        return _missing(claim, cell, "qiga", "gaqpr", "pso")
    top = cell.order()[:3]
    return Verdict(
        claim,
        cell.map,
        top == ["qiga", "gaqpr", "pso"],
        f"top three: {', '.join(top)}; p(qiga vs gaqpr) = {cell.p_best('qiga', 'gaqpr'):.2g}, "
        f"p(gaqpr vs pso) = {cell.p_best('gaqpr', 'pso'):.2g}",
    )


def artificial_global_quantum_overtake(cell: Cell) -> Verdict:
    claim = "2. global, artificial: QIGA and GAQPR overtake PSO within 60 generations"
    if not cell.has("pso", *QUANTUM):
        return _missing(claim, cell, "pso", *QUANTUM)
    since = {name: _below_from(cell.mean[name], cell.mean["pso"]) for name in QUANTUM}
    text = "; ".join(
        f"{name} below PSO from generation {g} on" if g is not None else f"{name} not below PSO at the end"
        for name, g in since.items()
    )
    at_60 = cell.at(60)
    return Verdict(
        claim,
        cell.map,
        all(g is not None and g <= 60 for g in since.values()),
        f"{text}; mean at generation 60: {_values(at_60, ['qiga', 'gaqpr', 'pso'])}",
    )


def _below_from(curve: pd.Series, reference: pd.Series) -> int | None:
    """The first generation from which `curve` stays below `reference` to the end, or None."""
    below = (curve < reference).to_numpy()
    if not below[-1]:
        return None
    above = np.flatnonzero(~below)
    return int(curve.index[above[-1] + 1]) if above.size else int(curve.index[0])


def real_global_gaqpr_best(cell: Cell) -> Verdict:
    return _best_is("3. global, real: GAQPR is best after 130 generations", cell, "gaqpr")


def real_global_pso_fastest(cell: Cell) -> Verdict:
    claim = "3. global, real: PSO converges fastest in the first 20 generations"
    if not cell.has("pso") or len(cell.mean.columns) < 2:
        return _missing(claim, cell, "pso")
    at_20 = cell.at(20)
    return Verdict(claim, cell.map, at_20.index[0] == "pso", f"mean at generation 20: {_values(at_20)}")


def real_global_pso_very_good(cell: Cell) -> Verdict:
    claim = "3. global, real: PSO is very good (read: first or second of the metaheuristics)"
    if not cell.has("pso"):
        return _missing(claim, cell, "pso")
    order = cell.order(METAHEURISTICS)
    return Verdict(claim, cell.map, order.index("pso") <= 1, f"metaheuristics' order: {', '.join(order)}")


CLAIMS: list[tuple[str, str, Callable[[Cell], Verdict]]] = [
    ("both", "local", local_icp_best),
    ("both", "local", local_icp_fewer_evaluations),
    ("both", "local", local_pso_best_metaheuristic),
    ("artificial", "global", lambda cell: global_icp_worst(cell, "2. global, artificial: ICP is worst")),
    ("artificial", "global", artificial_global_order),
    ("artificial", "global", artificial_global_quantum_overtake),
    ("real", "global", real_global_gaqpr_best),
    ("real", "global", real_global_pso_very_good),
    ("real", "global", real_global_pso_fastest),
    ("real", "global", lambda cell: global_icp_worst(cell, "3. global, real: ICP performs terribly (worst)")),
]
