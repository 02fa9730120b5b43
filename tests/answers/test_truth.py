"""The truth check (answers.truth): a log's pose against the reference pose its data give, and the rule's refusals.

A ring corridor log simulated in the artificial way (tests/support/carmen_logs.py): the scans are cast from the
true poses, and the log's written pose of one scan is moved by a known amount, so the reference pose must find the
true pose back and the offset must be the move (within the certificate's resolution, 5 cm and 0.5 degrees).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from support.carmen_logs import lap_poses, write_log

from slambench.answers.truth import (
    MAX_OFFSET_M,
    MAX_OFFSET_RAD,
    REFERENCE_HALF_WIDTH,
    CheckedTruth,
    check_instance,
    truth_refused,
)
from slambench.engine.grid_file import load_grid
from slambench.engine.identity import expand
from slambench.errors import SlambenchError
from slambench.maps.suites import instances

CORNER = 52  # the pose at (56, 4): a corner of the ring, where both directions are constrained
RESOLUTION_M, RESOLUTION_RAD = 0.05, math.radians(0.5)


def moved_log(folder: Path, move: np.ndarray, scan: int = CORNER, name: str = "ring.log") -> Path:
    poses = lap_poses()
    written = poses.copy()
    written[scan] += move
    return write_log(folder, poses, written, name=name)


def test_an_exact_log_pose_is_its_own_reference_pose(tmp_path):
    check = check_instance({"name": "ring", "log": str(moved_log(tmp_path, np.zeros(3))), "scan": CORNER})
    assert check.certified and not check.on_boundary and not check.refused
    assert check.offset_m <= RESOLUTION_M and check.offset_rad <= RESOLUTION_RAD


def test_a_moved_log_pose_is_measured_by_its_offset(tmp_path):
    move = np.array([0.15, -0.1, 0.02])
    check = check_instance({"name": "ring", "log": str(moved_log(tmp_path, move)), "scan": CORNER})
    assert not check.on_boundary
    assert check.offset_m == pytest.approx(math.hypot(0.15, 0.1), abs=RESOLUTION_M)
    assert check.offset_rad == pytest.approx(0.02, abs=RESOLUTION_RAD)
    assert not check.refused  # 0.18 m, 1.1 degrees: within the rule's bounds


def test_a_log_pose_off_by_more_than_the_box_is_refused_on_the_boundary(tmp_path):
    move = np.array([REFERENCE_HALF_WIDTH[0] + 0.3, 0.0, 0.0])
    check = check_instance({"name": "ring", "log": str(moved_log(tmp_path, move)), "scan": CORNER})
    assert check.on_boundary and check.refused
    assert check.offset_m >= REFERENCE_HALF_WIDTH[0] - RESOLUTION_M


def grid_file(folder: Path, entry: dict) -> Path:
    path = folder / "grid.yaml"
    grid = {"name": "truth", "maps": [entry], "problems": ["local"], "seeds": 1, "generations": 2, "population": 4}
    path.write_text(yaml.safe_dump({**grid, "algorithms": ["random"], "optimum": False}, sort_keys=False))
    return path


def test_truth_log_keeps_the_run_ids_and_checked_refuses_an_explicit_scan_in_one_line(tmp_path):
    log = moved_log(tmp_path, np.array([REFERENCE_HALF_WIDTH[0] + 0.3, 0.0, 0.0]))
    entry = {"name": "ring", "log": str(log), "scan": CORNER}
    plain = [spec.run_id for spec in expand(load_grid(grid_file(tmp_path, entry)))]
    explicit = [spec.run_id for spec in expand(load_grid(grid_file(tmp_path, {**entry, "truth": "log"})))]
    assert plain == explicit and len(plain) == 1
    with pytest.raises(SlambenchError) as raised:
        load_grid(grid_file(tmp_path, {**entry, "truth": "checked"}))
    message = raised.value.message
    assert "\n" not in message and f"refuses scan {CORNER} of ring" in message and "box's boundary" in message
    assert raised.value.key == "maps.0.truth"


def test_a_checked_suite_skips_a_refused_candidate_and_takes_the_next_one(tmp_path):
    # Scan 0 is the log's first candidate; moved 0.8 m it is refused, the rest of the ring is exact.
    log = moved_log(tmp_path, np.array([0.8, 0.0, 0.0]), scan=0)
    base = {"name": "ring", "log": str(log)}
    seed = next(s for s in range(20) if "scan-0" in {i.id for i in instances({**base, "queries": 2, "query_seed": s})})
    logged = {i.id for i in instances({**base, "queries": 3, "query_seed": seed})}
    checked_entry = {**base, "queries": 2, "query_seed": seed, "truth": "checked"}
    checked = instances(checked_entry, ".", CheckedTruth())
    assert {i.id for i in checked} == logged - {"scan-0"}
    assert all("truth" not in i.entry for i in checked)
    # Given no check (maps alone cannot solve for a reference pose), a checked entry is log's suite: every caller
    # that must see the runs' instances passes the check, and importing the answer key registers nothing.
    assert "scan-0" in {i.id for i in instances(checked_entry)}
    assert MAX_OFFSET_M < 0.8


def test_the_bounds_refuse_beyond_and_keep_at_them():
    assert (0.3, math.radians(3.0)) == (MAX_OFFSET_M, MAX_OFFSET_RAD)
    assert not truth_refused(MAX_OFFSET_M, MAX_OFFSET_RAD)
    assert truth_refused(MAX_OFFSET_M + 1e-9, 0.0) and truth_refused(0.0, math.radians(3.01))


def test_the_pose_figures_load_a_checked_suites_own_instances(tmp_path):
    from slambench.report.poses import instance_maps

    log = moved_log(tmp_path, np.array([0.8, 0.0, 0.0]), scan=0)
    base = {"name": "ring", "log": str(log)}
    seed = next(s for s in range(20) if "scan-0" in {i.id for i in instances({**base, "queries": 2, "query_seed": s})})
    entry = {**base, "queries": 2, "query_seed": seed, "truth": "checked"}
    ran = {spec.instance for spec in expand(load_grid(grid_file(tmp_path, entry)))}
    drawn = instance_maps({"maps": [entry]}, tmp_path)
    assert "scan-0" not in ran and set(drawn) == {("ring", instance) for instance in ran}


def test_run_rows_carry_the_offset_of_a_log_instance_and_zero_elsewhere(tmp_path):
    from slambench.engine.one_run import run_one

    move = np.array([0.15, -0.1, 0.02])
    log = moved_log(tmp_path, move)
    path = tmp_path / "grid.yaml"
    maps = [{"name": "ring", "log": str(log), "scan": CORNER}, {"name": "artificial"}]
    grid = {"name": "truth", "maps": maps, "problems": ["local"], "seeds": 1, "generations": 2, "population": 4}
    path.write_text(yaml.safe_dump({**grid, "algorithms": ["random"], "optimum": False}, sort_keys=False))
    rows = {spec.map_label: run_one(spec).run for spec in expand(load_grid(path))}
    assert rows["ring"]["status"] == "ok", rows["ring"]["message"]
    assert rows["ring"]["truth_offset_m"] == pytest.approx(math.hypot(0.15, 0.1), abs=RESOLUTION_M)
    assert rows["ring"]["truth_offset_rad"] == pytest.approx(0.02, abs=RESOLUTION_RAD)
    assert rows["artificial"]["truth_offset_m"] == 0.0 and rows["artificial"]["truth_offset_rad"] == 0.0
