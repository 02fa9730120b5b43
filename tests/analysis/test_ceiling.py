"""The ceiling (issue 19): the share of instances whose certified optimum is the truth, and success within reach,
on a hand-built runs table."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pyarrow as pa
import pytest

from slambench.analysis.ceiling import ceiling, instance_reach, success_within_reach
from slambench.analysis.load import with_optional_columns
from slambench.analysis.stats import wilson_interval
from slambench.store.legacy import with_current_meaning


def run(instance, kernel, algorithm, success, optimum_m, optimum_deg=0.5, outcome=None, status="ok"):
    return {
        "map": "aces",
        "problem": "local",
        "kernel": kernel,
        "instance": instance,
        "algorithm": algorithm,
        "status": status,
        "success": success,
        "optimum_translation_m": optimum_m,
        "optimum_rotation_rad": math.radians(optimum_deg),
        "outcome": outcome or ("solved" if success else "not-converged"),
    }


@pytest.fixture
def runs() -> pd.DataFrame:
    rows = []
    # squared: E* is the truth on instances 0 and 1, 0.33 m off on 2, 3 degrees off on 3
    optimum = {0: (0.01, 0.1), 1: (0.15, 1.9), 2: (0.33, 0.2), 3: (0.05, 3.0)}
    for instance, (metres, degrees) in optimum.items():
        for seed in range(2):
            rows.append(run(f"i{instance}", "squared", "bnb", instance < 2, metres, degrees))
            solved = instance == 0 or (instance == 1 and seed == 0)
            rows.append(run(f"i{instance}", "squared", "pso", solved, metres, degrees, None if solved or instance < 2
                            else "optimum-elsewhere"))  # fmt: skip
    # truncated: E* is the truth everywhere
    for instance in range(4):
        rows.append(run(f"i{instance}", "truncated-0.3", "bnb", True, 0.02))
    rows.append(run("i0", "squared", "pso", False, np.nan, status="failed"))  # not counted
    rows.append(run("i9", "squared", "pso", False, np.nan))  # no E*: not counted
    return pd.DataFrame(rows)


def test_an_instance_is_within_reach_when_its_optimum_is_within_both_thresholds(runs):
    reach = instance_reach(runs).set_index(["kernel", "instance"])["reachable"]
    assert reach.loc["squared"].to_dict() == {"i0": True, "i1": True, "i2": False, "i3": False}
    assert reach.loc["truncated-0.3"].all()
    loose = instance_reach(runs, translation_m=0.4, rotation_deg=5.0).set_index(["kernel", "instance"])
    assert loose["reachable"].all()


def test_the_ceiling_is_the_share_of_reachable_instances_with_wilson_bounds(runs):
    table = ceiling(runs).set_index("kernel")
    assert table.loc["squared", ["instances", "reachable", "ceiling"]].tolist() == [4, 2, 0.5]
    assert (table.loc["squared", "low"], table.loc["squared", "high"]) == pytest.approx(wilson_interval(2, 4))
    assert table.loc["truncated-0.3", "ceiling"] == 1.0


def test_success_within_reach_counts_only_runs_on_reachable_instances(runs):
    table = success_within_reach(runs).set_index(["kernel", "algorithm"])
    pso = table.loc[("squared", "pso")]
    assert (pso["runs"], pso["successes"], pso["success"]) == (8, 3, 3 / 8)
    assert (pso["runs_in_reach"], pso["successes_in_reach"], pso["within_reach"]) == (4, 3, 0.75)
    assert (pso["within_low"], pso["within_high"]) == pytest.approx(wilson_interval(3, 4))
    assert (pso["solved"], pso["optimum-elsewhere"], pso["not-converged"]) == (3, 4, 1)
    bnb = table.loc[("squared", "bnb")]
    assert (bnb["success"], bnb["within_reach"]) == (0.5, 1.0)  # bnb is capped by the ceiling, not by itself


def test_older_folders_read_as_squared():
    old = pd.DataFrame([{k: v for k, v in run("i0", "x", "bnb", True, 0.01).items() if k != "kernel"}])
    old["run_id"] = "r"
    stored = pa.Table.from_pandas(old).append_column("kernel", pa.nulls(1, pa.string()))  # a row before kernels
    loaded = with_optional_columns(with_current_meaning(stored).to_pandas())
    assert loaded["kernel"].tolist() == ["squared"]
    assert ceiling(loaded)["kernel"].tolist() == ["squared"]
