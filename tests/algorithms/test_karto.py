"""karto: OpenKarto's matcher finds a known pose, is deterministic, and is refused in one line without its library."""

from __future__ import annotations

import sys
from dataclasses import replace
from typing import Any

import numpy as np
import pytest

pytest.importorskip("karto_scanmatcher")

from support.carmen_logs import lap_poses, write_log  # noqa: E402

from slambench.algorithms.base import create  # noqa: E402
from slambench.algorithms.karto import beam_lattice, visible_points  # noqa: E402
from slambench.engine.loop import iterate  # noqa: E402
from slambench.errors import SlambenchError  # noqa: E402
from slambench.geometry import rotation  # noqa: E402
from slambench.maps import MapData, load_map  # noqa: E402
from slambench.search.problem import Problem, problem_from_map  # noqa: E402

TRUTH = np.array([2.3, 1.4, 0.3])


def corridor_room() -> MapData:
    """A 6 m x 4 m room with a box, walls sampled every 2 cm; the scan is a 1-degree laser ray-cast from TRUTH."""
    corners = [(0, 0), (6, 0), (6, 4), (0, 4), (0, 0), None, (4, 1), (5, 1), (5, 2.5), (4, 2.5), (4, 1)]
    walls = []
    for a, b in zip(corners[:-1], corners[1:], strict=True):
        if a is None or b is None:
            continue
        count = int(np.ceil(np.hypot(b[0] - a[0], b[1] - a[1]) / 0.02)) + 1
        walls.append(np.linspace(a, b, count))
    map_points = np.concatenate(walls)
    seen = visible_points(map_points, TRUTH[:2], 0.02, 20.0) - TRUTH[:2]
    bearings = np.arctan2(seen[:, 1], seen[:, 0]) - TRUTH[2]
    beams = np.unique(np.rint(np.degrees(bearings)).astype(int) % 360)
    scan = []
    for beam in beams:  # the nearest wall along each 1-degree ray, exactly on the ray
        direction = rotation(TRUTH[2]) @ np.array([np.cos(np.radians(beam)), np.sin(np.radians(beam))])
        along = seen @ direction
        across = np.abs(seen @ np.array([-direction[1], direction[0]]))
        near = (across < 0.02) & (along > 0)
        if near.any():
            scan.append(np.radians(beam))
            scan.append(along[near].min())
    pairs = np.array(scan).reshape(-1, 2)
    scan_points = np.column_stack([pairs[:, 1] * np.cos(pairs[:, 0]), pairs[:, 1] * np.sin(pairs[:, 0])])
    start = TRUTH + np.array([0.12, -0.08, np.radians(6.0)])
    return MapData("karto-room", map_points, scan_points, truth=TRUTH.copy(), start=start)


def solve(kind: str, seed: int = 0, **params):
    problem = problem_from_map(corridor_room(), kind, objective="exact")
    algorithm = create("karto", params)
    reports = list(iterate(algorithm, problem, np.random.default_rng(seed), population=30, generations=10**6))
    return algorithm, problem, reports


def test_the_scans_own_lattice_is_kept():
    bearings = np.radians(np.arange(-90, 91, 1.0))
    first, spacing = beam_lattice(np.full(len(bearings), 5.0), bearings, 0.1)
    assert first == pytest.approx(-np.pi / 2) and spacing == pytest.approx(np.radians(1.0))


def test_local_match_returns_the_known_pose():
    algorithm, problem, reports = solve("local")
    pose = reports[-1].best_so_far_pose
    assert algorithm.finished and len(reports) == 1 and problem.evaluations == 1 == reports[-1].evaluations
    assert np.hypot(*(pose[:2] - TRUTH[:2])) < 0.02
    assert abs(pose[2] - TRUTH[2]) <= np.radians(0.2) + 1e-9  # within the fine search's angle step
    assert algorithm.beam_spacing == pytest.approx(np.radians(1.0))  # the laser's own beams
    assert algorithm.response > 0.5 and np.all(np.isfinite(algorithm.covariance))
    assert algorithm.responses == 31 * 31**2 + 11 * 9


def test_the_same_seed_and_another_give_the_same_run():
    first = solve("local", seed=1)[2][-1]
    second = solve("local", seed=2)[2][-1]
    np.testing.assert_array_equal(first.best_so_far_pose, second.best_so_far_pose)
    assert first.best_so_far_error == second.best_so_far_error


def test_the_global_box_is_tiled_with_windows_of_the_local_size():
    problem = problem_from_map(corridor_room(), "global", objective="exact")
    algorithm = create("karto")
    algorithm.setup(problem, np.random.default_rng(0), population=30)
    assert algorithm.size == pytest.approx(0.6) and algorithm.angle_offset == pytest.approx(np.pi / 6)
    assert len(algorithm.windows) == 10 * 7 * 6  # 6 m / 0.6, 4 m / 0.6 rounded up, 360 / 60 degrees


def test_a_global_run_keeps_the_contract_at_a_small_budget():
    # The conformance suite runs karto on the local problem only: on the global one each evaluation is a whole
    # Karto match (about 0.06 s), so its 701-evaluation budget costs minutes. The same properties, at 25.
    problem = problem_from_map(corridor_room(), "global", objective="exact")
    algorithm = create("karto")
    reports = list(iterate(algorithm, problem, np.random.default_rng(0), population=10, generations=None, budget=25))
    evaluations = [report.evaluations for report in reports]
    best = [report.best_so_far_error for report in reports]
    assert evaluations[-1] == problem.evaluations <= 25 + 10 and evaluations == sorted(evaluations)
    assert all(np.isfinite(best)) and best == sorted(best, reverse=True)
    assert best[-1] == pytest.approx(float(problem.error(reports[-1].best_so_far_pose[None, :])[0]))


def ring_log_problem(tmp_path, start_offset: np.ndarray) -> Problem:
    """A local problem on a map cut from a simulated log (a ring corridor driven twice): scan 70 on the second
    lap, its pass held out, so the reference scans are the first lap's."""
    path = write_log(tmp_path, lap_poses())
    data = load_map({"name": "ring", "log": str(path), "scan": 70, "holdout": "pass", "frame": "log"})
    data = replace(data, start=data.truth + start_offset)
    return problem_from_map(data, "local", objective="exact")


def match_on(problem: Problem, **params) -> tuple[Any, np.ndarray]:
    algorithm = create("karto", params)
    reports = list(iterate(algorithm, problem.fresh(), np.random.default_rng(0), population=30, generations=None))
    return algorithm, reports[-1].best_so_far_pose


def test_on_a_log_map_the_logs_own_scans_and_the_maps_virtual_ones_give_the_same_match(tmp_path):
    problem = ring_log_problem(tmp_path, np.array([0.15, -0.1, np.radians(8.0)]))
    scans = problem.reference_scans
    assert scans is not None and len(scans) > 20
    assert np.all(scans.counts > 0) and len(scans.points) == scans.counts.sum()
    by_scans, scans_pose = match_on(problem)  # auto: the log's scans
    by_map, map_pose = match_on(problem, reference="map")
    assert by_scans.log_scans is not None and by_map.log_scans is None
    for pose in (scans_pose, map_pose):
        assert np.hypot(*(pose[:2] - problem.truth[:2])) < 0.03
        assert abs(pose[2] - problem.truth[2]) <= np.radians(0.4)
    assert np.hypot(*(scans_pose[:2] - map_pose[:2])) < 0.02
    assert abs(scans_pose[2] - map_pose[2]) <= np.radians(0.2) + 1e-9  # within one fine angle step


def test_the_logs_own_scans_are_refused_on_a_map_without_them():
    problem = problem_from_map(corridor_room(), "local", objective="exact")
    assert problem.reference_scans is None
    with pytest.raises(ValueError, match="reference: log needs a map cut from a log"):
        create("karto", {"reference": "log"}).setup(problem, np.random.default_rng(0))


def test_without_the_library_it_is_refused_in_one_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "karto_scanmatcher", None)
    with pytest.raises(SlambenchError, match="optional extra 'field'") as refused:
        create("karto")
    assert "\n" not in str(refused.value)


def test_under_a_time_budget_alone_a_step_is_one_match():
    problem = problem_from_map(corridor_room(), "global", objective="exact")
    timed, counted = create("karto"), create("karto")
    timed.setup(problem, np.random.default_rng(0), population=30, budget=None)
    counted.setup(problem.fresh(), np.random.default_rng(0), population=30, budget=3900)
    assert (timed.batch, counted.batch) == (1, 30)
