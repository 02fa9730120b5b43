"""The contract every registered sequential method keeps (slambench/algorithms/sequential.py), on a short room stream.

Generic over `is_sequential` classes of the registry, each with its defaults (FAST_PARAMS may shrink a method whose
defaults cost seconds per scan); a method whose optional extra is absent is skipped. A class that cannot give the
same run for the same seed (a binding's unseeded random draws) declares `reproducible = False` with its reason.
"""

from __future__ import annotations

import numpy as np
import pytest
from support.sequences import RoomSequence, room_sequence

from slambench.algorithms.base import create, registered
from slambench.algorithms.sequential import is_sequential
from slambench.errors import SlambenchError

SCANS = 10
FAST_PARAMS: dict[str, dict] = {}  # name -> parameters that keep a method's 10 scans well under a second
SEQUENTIAL = [name for name, cls in registered().items() if is_sequential(cls)]

over_methods = pytest.mark.parametrize("name", SEQUENTIAL)


@pytest.fixture(scope="module")
def room() -> RoomSequence:
    return room_sequence(seed=1, steps=SCANS)


@pytest.fixture(params=["tracking", "kidnapped"])
def box_kind(request: pytest.FixtureRequest) -> str:
    return request.param


def make(name: str):  # noqa: ANN201 (any registered class)
    try:
        return create(name, FAST_PARAMS.get(name, {}))
    except SlambenchError as error:
        if "optional extra" in str(error):
            pytest.skip(f"{name}: {error}")
        raise


def box_of(room: RoomSequence, world, kind: str) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    if kind == "tracking":
        return room.tracking_box()
    return world.global_box[0].copy(), world.global_box[1].copy()


def stream(algorithm, room: RoomSequence, kind: str, seed: int) -> tuple[np.ndarray, list[int], object]:  # noqa: ANN001
    """The estimates (n, 3) and the world's evaluations after each update of one run."""
    world = room.world()
    algorithm.reset(world, box_of(room, world, kind), np.random.default_rng(seed))
    estimates, evaluations = [], []
    for scan, delta in zip(room.scans, room.deltas, strict=True):
        estimates.append(np.asarray(algorithm.update(scan, delta)))
        evaluations.append(world.evaluations)
    return np.array(estimates), evaluations, world


def test_the_registry_holds_the_sequential_methods():
    assert {"mcl-seq", "amcl-seq"} <= set(SEQUENTIAL)


@over_methods
def test_the_constructor_stores_the_parameters_as_given(name):
    params = FAST_PARAMS.get(name, {})
    algorithm = make(name)
    assert algorithm.params == params
    assert not hasattr(algorithm, "world")  # nothing of a run before reset


@over_methods
def test_every_update_returns_a_finite_pose_and_evaluations_never_decrease(name, room, box_kind):
    estimates, evaluations, world = stream(make(name), room, box_kind, seed=3)
    assert estimates.shape == (SCANS, 3) and np.all(np.isfinite(estimates))
    assert np.all(np.diff([0, *evaluations]) >= 0)
    assert evaluations[-1] == world.evaluations > 0  # spent through the world, which counted it


@over_methods
def test_the_same_seed_gives_the_same_estimates(name, room, box_kind):
    cls = registered()[name]
    if not getattr(cls, "reproducible", True):
        pytest.skip(f"{name} declares reproducible = False")
    first, first_evaluations, _ = stream(make(name), room, box_kind, seed=5)
    second, second_evaluations, _ = stream(make(name), room, box_kind, seed=5)
    np.testing.assert_array_equal(first, second)
    assert first_evaluations == second_evaluations


@over_methods
def test_reset_starts_afresh(name, room):
    cls = registered()[name]
    if not getattr(cls, "reproducible", True):
        pytest.skip(f"{name} declares reproducible = False")
    reused = make(name)
    stream(reused, room, "kidnapped", seed=2)  # a run whose state must not leak into the next
    again, _, _ = stream(reused, room, "tracking", seed=6)
    fresh, _, _ = stream(make(name), room, "tracking", seed=6)
    np.testing.assert_array_equal(again, fresh)


@over_methods
def test_the_single_scan_loop_is_refused(name, room):
    algorithm = make(name)
    world = room.world()
    problem = world.scan_problem(room.scans[0], box_of(room, world, "tracking"))
    with pytest.raises(TypeError, match="sequence"):
        algorithm.setup(problem, np.random.default_rng(0))
    with pytest.raises(TypeError, match="sequence"):
        algorithm.step()


@over_methods
def test_candidates_are_none_or_finite_poses(name, room, box_kind):
    algorithm = make(name)
    world = room.world()
    algorithm.reset(world, box_of(room, world, box_kind), np.random.default_rng(4))
    for scan, delta in list(zip(room.scans, room.deltas, strict=True))[:3]:
        algorithm.update(scan, delta)
        candidates = algorithm.candidates()
        if candidates is not None:
            candidates = np.asarray(candidates)
            assert candidates.ndim == 2 and candidates.shape[1] == 3 and len(candidates) > 0
            assert np.all(np.isfinite(candidates))


@over_methods
def test_it_declares_a_version(name):
    cls = registered()[name]
    assert "version" in cls.__dict__ and isinstance(cls.version, str) and cls.version
