"""How often the box's centre is the answer, on every shipped grid's local and tracking instances.

A method that reads only the box and answers its centre succeeds where the centre is within the grid's success
thresholds of the truth. With the boxes centred on the truth (the paper's) that is every instance; with the prior
rule's drawn starts (slambench/maps/priors.py) it should be chance: pi 0.2^2 / 0.6^2 x 4 / 60 = 2.3% at 0.2 m and
2 degrees. Prints, per grid: instances, the centre's successes, its rate, and the binomial probability of at least
that many under chance. The datasets' logs come from SLAMBENCH_DATA or the cache (`slambench data fetch all`).

    python bench/prior_chance.py [--configs configs/benchmark.yaml ...]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import yaml
from scipy import stats

from slambench.errors import SlambenchError
from slambench.maps import parse_entry
from slambench.maps.suites import instances
from slambench.search.problem import load_problem
from slambench.search.sequence import load_sequence_problem

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
CHANCE = math.pi * 0.2**2 / 0.6**2 * (4.0 / 60.0)


def centre_hit(estimate: np.ndarray, truth: np.ndarray, translation_m: float, rotation_deg: float) -> bool:
    rotation = abs(math.remainder(float(estimate[2] - truth[2]), math.tau))
    return math.hypot(*(estimate[:2] - truth[:2])) <= translation_m and rotation <= math.radians(rotation_deg)


def grid_hits(path: Path) -> tuple[int, int] | None:
    data = yaml.safe_load(path.read_text())
    problems = set(data.get("problems", []))
    if not problems & {"local", "tracking"}:
        return None
    success = data.get("success", {})
    thresholds = (success.get("translation_m", 0.2), success.get("rotation_deg", 2.0))
    hits = count = 0
    for item in data.get("maps", []):
        entry = {"name": item} if isinstance(item, str) else item
        parsed = parse_entry(entry).with_absolute_paths(path.parent)
        for instance in instances(parsed, path.parent):
            if parsed.is_sequence:
                problem = load_sequence_problem(instance.entry, "tracking", objective="exact", base_dir=path.parent)
                truth = problem.truth[0]
            else:
                problem = load_problem(instance.entry, "local", objective="exact", base_dir=path.parent)
                truth = problem.truth
            hits += centre_hit(problem.prior.estimate, truth, *thresholds)
            count += 1
    return hits, count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="*", type=Path, default=sorted(CONFIGS.glob("*.yaml")))
    args = parser.parse_args()
    print(f"chance at 0.2 m and 2 degrees: {CHANCE:.4f} (1 in {1 / CHANCE:.0f})")
    print(f"{'grid':<24} {'instances':>9} {'centre hits':>11} {'rate':>7} {'P(>= hits | chance)':>20}")
    for path in args.configs:
        try:
            found = grid_hits(path)
        except SlambenchError as error:
            print(f"{path.stem:<24} skipped: {error.message}")
            continue
        if found is None:
            continue
        hits, count = found
        tail = float(stats.binom.sf(hits - 1, count, CHANCE))
        print(f"{path.stem:<24} {count:>9} {hits:>11} {hits / count:>7.3f} {tail:>20.3f}")


if __name__ == "__main__":
    main()
