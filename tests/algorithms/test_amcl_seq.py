"""amcl-seq: Nav2's AMCL through the `amcl` bindings, driven by the stream (slambench/algorithms/amcl_seq.py)."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from support.sequences import room_sequence

from slambench.algorithms.base import create
from slambench.errors import SlambenchError
from slambench.geometry import compose


def run_stream(room, box, seed: int, **params) -> tuple[np.ndarray, object, object]:  # noqa: ANN001
    world = room.world()
    algorithm = create("amcl-seq", params)
    algorithm.reset(world, box, np.random.default_rng(seed))
    estimates = np.array([algorithm.update(scan, delta) for scan, delta in zip(room.scans, room.deltas, strict=True)])
    return estimates, algorithm, world


def test_without_the_bindings_it_is_refused_in_one_line_naming_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "amcl", None)
    with pytest.raises(SlambenchError) as error:
        create("amcl-seq")
    message = str(error.value)
    assert "\n" not in message and "'field'" in message and 'pip install "slambench[field]"' in message


class TestWithTheBindings:
    @pytest.fixture(autouse=True)
    def _bindings(self) -> None:
        pytest.importorskip("amcl", reason="needs the optional extra 'field' (amcl)")

    @pytest.mark.slow
    def test_tracking_in_the_room_from_the_local_box_stays_within_30_cm(self):
        # Measured over seeds 0-9: the largest error along the 60 scans is 0.07 to 0.22 m.
        for seed in range(3):
            room = room_sequence(seed)
            estimates, _, _ = run_stream(room, room.tracking_box(), seed + 100)
            assert np.hypot(*(estimates[:, :2] - room.truth[:, :2]).T).max() < 0.3

    def test_the_same_seed_gives_the_same_estimates_and_another_seed_others(self):
        room = room_sequence(1, steps=12)
        box = room.tracking_box()
        params = {"max_particles": 500, "min_particles": 100}
        first, _, _ = run_stream(room, box, 7, **params)
        second, _, _ = run_stream(room, box, 7, **params)
        other, _, _ = run_stream(room, box, 8, **params)
        np.testing.assert_array_equal(first, second)
        assert not np.array_equal(first, other)

    def test_without_noise_the_library_moves_its_set_exactly_by_the_odometry(self):
        # A set drawn in a box of a micrometre: every particle at its centre. With the alphas 0 the motion model
        # moves each exactly by the odometry's motion (checked for a forward step, a backward one, arcs, turns in
        # place), whatever the odometry frame: the library's estimate is the start composed with the motions.
        room = room_sequence(0, steps=2)
        start = room.truth[0]
        tiny = np.array([1e-6, 1e-6, 1e-6])
        params = {f"alpha{index}": 0.0 for index in range(1, 6)} | {"max_particles": 50, "min_particles": 10}
        params |= {"update_min_d": 0.0, "update_min_a": 0.0}
        world = room.world()
        algorithm = create("amcl-seq", params)
        algorithm.reset(world, (start - tiny, start + tiny), np.random.default_rng(0))
        expected = algorithm.update(room.scans[0], np.zeros(3))
        for motion in ([0.3, 0.0, 0.0], [-0.2, 0.0, 0.0], [0.25, 0.1, 0.3], [0.0, 0.0, -0.5], [0.2, -0.05, -0.2]):
            expected = compose(expected, np.array(motion))
            estimate = algorithm.update(room.scans[0], np.array(motion))
            np.testing.assert_allclose(estimate[:2], expected[:2], atol=1e-6)
            assert math.remainder(estimate[2] - expected[2], 2 * math.pi) == pytest.approx(0.0, abs=1e-6)

    def test_the_gate_holds_the_library_until_the_odometry_has_moved_enough(self):
        room = room_sequence(0, steps=2)
        world = room.world()
        algorithm = create("amcl-seq", {"max_particles": 200, "min_particles": 50})
        algorithm.reset(world, room.tracking_box(), np.random.default_rng(0))
        first = algorithm.update(room.scans[0], np.zeros(3))
        assert world.evaluations == algorithm.library_updates == 1  # one per library update, as `amcl` counts
        step = np.array([0.1, 0.0, 0.0])
        gated = [algorithm.update(room.scans[0], step) for _ in range(2)]  # 0.2 m: below update_min_d
        assert world.evaluations == 1
        np.testing.assert_allclose(gated[-1], compose(first, [0.2, 0.0, 0.0]), atol=1e-12)
        algorithm.update(room.scans[0], step)  # 0.3 m
        assert world.evaluations == algorithm.library_updates == 2

    def test_a_scan_of_fewer_beams_than_max_beams_is_read_whole_without_hanging(self):
        room = room_sequence(0, steps=2)
        world = room.world()
        algorithm = create("amcl-seq", {"max_particles": 100, "min_particles": 50})
        algorithm.reset(world, room.tracking_box(), np.random.default_rng(0))
        assert np.all(np.isfinite(algorithm.update(room.scans[0][::20], np.zeros(3))))  # 10 beams, max_beams 60
        assert np.all(np.isfinite(algorithm.update(np.zeros((0, 2)), np.array([0.3, 0.0, 0.0]))))  # nothing seen
