"""The paper's claims are judged on hand-made curves whose verdicts are known."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from slambench.analysis.claims import check_claims, claims_markdown
from slambench.analysis.load import Results

GENERATIONS = 130
SEEDS = 4


def curve(start: float, end: float, rate: float) -> np.ndarray:
    generation = np.arange(1, GENERATIONS + 1)
    return end + (start - end) * np.exp(-rate * (generation - 1))


def results(cells: dict[tuple[str, str], dict[str, np.ndarray]], icp_stops_at: int = 40) -> Results:
    """Runs whose best error of the generation follows the given curve, seeds differing by a small offset."""
    generation_rows, run_rows = [], []
    for (map_name, problem), algorithms in cells.items():
        for algorithm, values in algorithms.items():
            length = icp_stops_at if algorithm == "icp" else GENERATIONS
            per_generation = 1 if algorithm == "icp" else 30
            for seed in range(SEEDS):
                run_id = f"{map_name}-{problem}-{algorithm}-{seed}"
                errors = values[:length] * (1 + 0.001 * seed)
                generation_rows.append(
                    pd.DataFrame(
                        {
                            "run_id": run_id,
                            "map": map_name,
                            "problem": problem,
                            "algorithm": algorithm,
                            "seed": seed,
                            "generation": np.arange(1, length + 1),
                            "evaluations": per_generation * np.arange(1, length + 1),
                            "best_error": errors,
                            "best_so_far_error": np.minimum.accumulate(errors),
                            "translation_error_m": 0.0,
                            "elapsed_s": 0.001 * np.arange(1, length + 1),
                        }
                    )
                )
                run_rows.append(
                    {
                        "run_id": run_id,
                        "map": map_name,
                        "problem": problem,
                        "algorithm": algorithm,
                        "seed": seed,
                        "status": "ok",
                        "best_error": errors.min(),
                        "evaluations": per_generation * length,
                    }
                )
    return Results(Path("fixture"), pd.DataFrame(run_rows), pd.concat(generation_rows, ignore_index=True))


def by_claim(verdicts):
    return {(v.claim.split(":")[0] + ":" + v.claim.split(":")[1][:25], v.map): v for v in verdicts}


def find(verdicts, words: str, map_name: str):
    matches = [v for v in verdicts if words in v.claim and v.map == map_name]
    assert len(matches) == 1, (words, map_name, [v.claim for v in verdicts])
    return matches[0]


def test_the_papers_story_is_recognised_as_agreeing():
    paper_like = {
        ("artificial", "local"): {
            "icp": curve(50, 1.0, 0.3),
            "pso": curve(50, 1.5, 0.1),
            "qiga": curve(50, 2.0, 0.1),
            "gaqpr": curve(50, 2.5, 0.1),
            "sga": curve(50, 3.0, 0.1),
        },
        ("artificial", "global"): {
            "icp": curve(9000, 8000, 0.1),
            "pso": curve(5000, 2000, 0.2),  # fast, then overtaken
            "qiga": curve(6000, 500, 0.05),
            "gaqpr": curve(6000, 800, 0.05),
            "sga": curve(6000, 3000, 0.05),
        },
        ("real", "global"): {
            "icp": curve(900, 800, 0.1),
            "pso": curve(200, 40, 0.3),  # fastest early
            "qiga": curve(400, 45, 0.05),
            "gaqpr": curve(400, 30, 0.05),
            "sga": curve(400, 100, 0.05),
        },
    }
    verdicts = check_claims(results(paper_like))
    assert len(verdicts) == 3 + 3 + 4
    assert all(v.agrees is True for v in verdicts), [(v.claim, v.evidence) for v in verdicts if not v.agrees]
    overtake = find(verdicts, "overtake", "artificial")
    assert "qiga below PSO from generation" in overtake.evidence


def test_a_different_story_is_reported_as_disagreeing_with_the_numbers():
    cells = {
        ("artificial", "global"): {
            "icp": curve(900, 100, 0.1),  # not worst
            "pso": curve(5000, 200, 0.2),  # best throughout: nobody overtakes
            "qiga": curve(6000, 500, 0.05),
            "gaqpr": curve(6000, 800, 0.05),
            "sga": curve(6000, 3000, 0.05),
        },
        ("real", "local"): {
            "icp": curve(50, 9.0, 0.3),  # ICP not best; only 130 evaluations against 3900 is still 30x
            "pso": curve(50, 3.0, 0.1),
            "sga": curve(50, 1.0, 0.1),  # SGA, not PSO, the best metaheuristic
        },
    }
    verdicts = check_claims(results(cells, icp_stops_at=130))
    assert find(verdicts, "ICP is worst", "artificial").agrees is False
    assert find(verdicts, "then PSO", "artificial").agrees is False
    overtake = find(verdicts, "overtake", "artificial")
    assert overtake.agrees is False and "not below PSO at the end" in overtake.evidence
    assert find(verdicts, "ICP is best", "real").agrees is False
    assert find(verdicts, "fewer evaluations", "real").agrees is True
    assert "30 times fewer" in find(verdicts, "fewer evaluations", "real").evidence
    assert find(verdicts, "best metaheuristic", "real").agrees is False
    assert "final mean: sga 1" in find(verdicts, "best metaheuristic", "real").evidence


def test_a_cell_without_the_named_methods_cannot_tell():
    verdicts = check_claims(results({("paper-real", "global"): {"pso": curve(9, 1, 0.1), "sga": curve(9, 2, 0.1)}}))
    gaqpr = find(verdicts, "GAQPR is best", "paper-real")
    assert gaqpr.agrees is None and "gaqpr" in gaqpr.evidence
    assert find(verdicts, "fastest", "paper-real").agrees is True
    text = claims_markdown(verdicts, Path("somewhere"))
    assert "cannot tell" in text and "| 3. global, real" in text


def test_maps_that_play_neither_role_are_not_judged():
    assert check_claims(results({("office", "local"): {"icp": curve(9, 1, 0.1), "pso": curve(9, 2, 0.1)}})) == []


@pytest.mark.parametrize("stop", [10, 129])
def test_icp_stopping_early_keeps_its_last_value(stop):
    cells = {("artificial", "local"): {"icp": curve(50, 1.0, 1.0), "pso": curve(50, 1.5, 0.1)}}
    verdict = find(check_claims(results(cells, icp_stops_at=stop)), "ICP is best", "artificial")
    assert verdict.agrees is True
    assert f"icp {curve(50, 1.0, 1.0)[stop - 1] * 1.0015:.4g}" in verdict.evidence
