"""Honest priors in the engine: no method is handed the truth through its box.

A cheat that answers the box's centre (support.prior_doubles' prior-centre) localises every instance of a suite
whose boxes are centred on the truth, and no more than chance of the drawn ones; a method that takes an estimate
is refused, in one line with exit 2, on a grid whose box is the truth's; every run row says its prior.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import yaml
from support.engine import TRUTH, grid_data
from support.prior_doubles import PriorCentre
from typer.testing import CliRunner

import slambench
from slambench.cli import app
from slambench.engine.grid_file import load_grid
from slambench.engine.runner import run_grid
from slambench.maps.priors import drawn_start
from slambench.maps.suites import instances

CHANCE = math.pi * 0.2**2 / 0.6**2 * (4.0 / 60.0)  # 2.3%: tests/maps/test_priors.py measures it


def centre_reader_successes(entry: dict) -> tuple[int, int]:
    """(successes, instances) of the box-centre answer over a suite's local instances (0.2 m, 2 degrees)."""
    successes = 0
    found = instances(entry)
    for instance in found:
        problem = slambench.load_problem(instance.entry, "local", objective="exact")
        cheat = PriorCentre()
        cheat.setup(problem, np.random.default_rng(0))
        pose = cheat.step().best_so_far_pose
        translation = math.hypot(*(pose[:2] - problem.truth[:2]))
        rotation = abs(math.remainder(pose[2] - problem.truth[2], math.tau))
        successes += translation <= 0.2 and rotation <= math.radians(2.0)
    return successes, len(found)


@pytest.mark.parametrize("name", ["artificial", "real"])
def test_the_box_centre_localises_at_chance_on_drawn_boxes_and_always_on_the_truth_s(name: str) -> None:
    """30 instances of each suite: chance is 0.7 instances; 4 or more would have p < 0.005 under it."""
    drawn, count = centre_reader_successes({"name": name, "queries": 30})
    truth_centred, _ = centre_reader_successes({"name": name, "queries": 30, "prior": "truth"})
    assert count == 30 and truth_centred == 30  # the cheat is real: the old boxes gave it every instance
    assert drawn <= 3, f"{drawn}/30 at chance {CHANCE:.3f}"


def invoke(*args: object):
    return CliRunner().invoke(app, [str(arg) for arg in args])


def test_a_method_that_takes_an_estimate_is_refused_on_a_truth_centred_box(room, doubles) -> None:
    entry = {"name": "room", "map": "room.txt", "scan": "room-scan.txt", "prior": "truth"}
    path = room / "grid.yaml"
    path.write_text(yaml.safe_dump(grid_data(maps=[entry], algorithms=["engine-walk", "prior-centre"])))
    result = invoke("run", path, "--out", room / "out")
    assert result.exit_code == 2, result.output
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and "maps.0.prior" in lines[0] and "'prior-centre' takes an initial estimate" in lines[0]
    assert "centred on the truth" in lines[0] and "Traceback" not in result.output
    assert not (room / "out").exists()
    # The global problem's box is the map's: the same method runs there.
    restricted = {"name": "prior-centre", "problems": ["global"]}
    path.write_text(yaml.safe_dump(grid_data(maps=[entry], algorithms=["engine-walk", restricted])))
    assert len(load_grid(path).algorithms) == 2


def test_a_method_that_takes_an_estimate_refuses_a_truth_centred_problem_itself() -> None:
    """The refusal in the method, for the Python API (amcl, karto, amcl-seq call refuse_truth_centred)."""
    from slambench.errors import SlambenchError
    from slambench.search.prior import refuse_truth_centred

    problem = slambench.load_problem({"name": "artificial", "prior": "truth"}, "local", objective="exact")
    with pytest.raises(SlambenchError, match="centred on the truth"):
        refuse_truth_centred(problem.prior, "amcl", problem.name)
    refuse_truth_centred(slambench.load_problem("artificial", "local", objective="exact").prior, "amcl", "x")


def test_every_run_row_says_its_prior(room, doubles) -> None:
    path = room / "grid.yaml"
    algorithms = ["prior-centre", "truth-reader"]
    path.write_text(yaml.safe_dump(grid_data(algorithms=algorithms, seeds=1, generations=2)))
    assert run_grid(load_grid(path), room / "out", workers=1).exit_code == 0
    runs = pd.read_parquet(room / "out" / "runs").set_index(["problem", "algorithm"])
    start = drawn_start(TRUTH)
    local = runs.loc[("local", "prior-centre")]
    assert local["prior_source"] == "drawn"
    assert [local["prior_x"], local["prior_y"], local["prior_alpha"]] == pytest.approx(start)
    assert local["prior_offset_m"] == pytest.approx(math.hypot(*(TRUTH[:2] - start[:2])))
    assert local["prior_offset_rad"] == pytest.approx(abs(TRUTH[2] - start[2]))
    # The cheat's error is the prior's offset: it answered the estimate.
    assert local["translation_error_m"] == pytest.approx(local["prior_offset_m"])
    assert runs.loc[("global", "prior-centre"), "prior_source"] == "global"
    assert bool(runs.loc[("local", "truth-reader"), "success"])  # the engine scores against the truth it keeps


def test_no_shipped_grid_but_the_paper_s_centres_a_box_on_the_truth() -> None:
    """Every shipped grid's map entries take the drawn prior, except the paper's reproduction (its authors' boxes)."""
    from pathlib import Path

    configs = Path(__file__).resolve().parents[2] / "configs"
    for config in sorted(configs.glob("*.yaml")):
        data = yaml.safe_load(config.read_text())
        entries = [{"name": e} if isinstance(e, str) else e for e in data.get("maps", [])]
        truth_centred = [e["name"] for e in entries if e.get("prior") == "truth" or "local_box" in e or "start" in e]
        if config.stem in ("paper", "paper-original"):
            assert len(truth_centred) == len(entries) == 2, config.name
        else:
            assert truth_centred == [], config.name
