"""amcl: Nav2's AMCL through the `amcl` bindings (slambench/algorithms/nav2_amcl.py)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.errors import SlambenchError
from slambench.maps import MapData
from slambench.search.problem import problem_from_map

pytest.importorskip("amcl", reason="needs the optional extra 'field' (amcl)")

ROOM_TRUTH = np.array([3.1, 2.2, 0.4])
ROOM_SEGMENTS = [  # an 8 m x 6 m room and an off-centre block: one clear pose
    ((0.0, 0.0), (8.0, 0.0)),
    ((8.0, 0.0), (8.0, 6.0)),
    ((8.0, 6.0), (0.0, 6.0)),
    ((0.0, 6.0), (0.0, 0.0)),
    ((5.0, 3.5), (6.5, 3.5)),
    ((6.5, 3.5), (6.5, 4.5)),
    ((6.5, 4.5), (5.0, 4.5)),
    ((5.0, 4.5), (5.0, 3.5)),
]


def ray_cast(pose: np.ndarray, bearings: np.ndarray) -> np.ndarray:
    """The exact range to the nearest segment along each bearing from `pose`."""
    ranges = np.full(len(bearings), np.inf)
    origin = pose[:2]
    for (ax, ay), (bx, by) in ROOM_SEGMENTS:
        a, edge = np.array([ax, ay]), np.array([bx - ax, by - ay])
        for k, bearing in enumerate(bearings):
            direction = np.array([math.cos(pose[2] + bearing), math.sin(pose[2] + bearing)])
            matrix = np.column_stack([direction, -edge])
            if abs(np.linalg.det(matrix)) < 1e-12:
                continue
            distance, along = np.linalg.solve(matrix, a - origin)
            if distance > 0.0 and 0.0 <= along <= 1.0:
                ranges[k] = min(ranges[k], distance)
    return ranges


def simulated_room(offset: np.ndarray, half_width: np.ndarray) -> MapData:
    """The room's walls every 2 cm, a 180-beam ray-cast scan from ROOM_TRUTH, a box around a start near it."""
    walls = [np.linspace(a, b, int(math.ceil(math.dist(a, b) / 0.02)) + 1) for a, b in ROOM_SEGMENTS]
    bearings = np.linspace(-math.pi, math.pi, 180, endpoint=False)
    ranges = ray_cast(ROOM_TRUTH, bearings)
    scan = np.column_stack([ranges * np.cos(bearings), ranges * np.sin(bearings)])
    start = ROOM_TRUTH + offset
    return MapData(
        name="amcl-room",
        map_points=np.concatenate(walls),
        scan_points=scan,
        truth=ROOM_TRUTH.copy(),
        local_box=(start - half_width, start + half_width),
    )


def run_to_the_end(name_params: dict, problem, seed: int) -> tuple[object, list]:
    algorithm = create("amcl", name_params)
    algorithm.setup(problem, np.random.default_rng(seed))
    reports = [algorithm.step()]
    while not algorithm.finished:
        reports.append(algorithm.step())
    return algorithm, reports


def test_tracking_the_room_from_a_nearby_start_converges_to_centimetres():
    # The beam model ray-casts on 5 cm cells: the set keeps poses a cell apart, the estimate is 1.6 to 2.6 cm off.
    data = simulated_room(np.array([0.04, -0.03, math.radians(2.0)]), np.array([0.1, 0.1, math.radians(5.0)]))
    problem = problem_from_map(data, "local", objective="exact")
    algorithm, reports = run_to_the_end({}, problem, seed=3)
    error = algorithm.estimate - ROOM_TRUTH
    assert math.hypot(error[0], error[1]) < 0.03
    assert abs(math.degrees(error[2])) < 0.5
    assert problem.evaluations == len(reports)  # one E per update, at the library's estimate
    assert reports[-1].best_so_far_error <= algorithm.estimate_error


def test_the_same_seed_gives_the_same_run_and_another_seed_another():
    data = simulated_room(np.array([0.04, -0.03, 0.03]), np.array([0.3, 0.3, math.pi / 6]))
    problem = problem_from_map(data, "local", objective="exact")
    params = {"max_particles": 300, "min_particles": 100, "max_updates": 5}
    traces = [
        np.array([[*r.best_so_far_pose, r.best_error] for r in run_to_the_end(params, problem.fresh(), seed)[1]])
        for seed in (7, 7, 8)
    ]
    np.testing.assert_array_equal(traces[0], traces[1])
    assert not np.array_equal(traces[0], traces[2])


def test_without_the_bindings_it_is_refused_in_one_line_naming_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "amcl", None)
    with pytest.raises(SlambenchError) as error:
        create("amcl")
    message = str(error.value)
    assert "\n" not in message and "'field'" in message and 'pip install "slambench[field]"' in message
