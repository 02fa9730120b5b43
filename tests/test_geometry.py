"""SE(2) properties against 3 x 3 homogeneous matrices, the exact reference (hypothesis: bounded, derandomized)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from slambench.geometry import compose, pose_errors, transform_points, wrap_angle

PROPERTIES = settings(max_examples=100, deadline=None, derandomize=True)

coordinates = st.floats(-100.0, 100.0, allow_nan=False, allow_infinity=False)
angles = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)  # several turns either way
poses = st.tuples(coordinates, coordinates, angles).map(np.array)


def matrix(pose: np.ndarray) -> np.ndarray:
    x, y, alpha = pose
    c, s = math.cos(alpha), math.sin(alpha)
    return np.array([[c, -s, x], [s, c, y], [0.0, 0.0, 1.0]])


def pose_of(transform: np.ndarray) -> np.ndarray:
    return np.array([transform[0, 2], transform[1, 2], math.atan2(transform[1, 0], transform[0, 0])])


def assert_same_pose(got: np.ndarray, expected: np.ndarray) -> None:
    np.testing.assert_allclose(got[:2], expected[:2], rtol=0, atol=1e-9)
    assert abs(wrap_angle(got[2] - expected[2])) < 1e-9


@PROPERTIES
@given(angles)
def test_wrap_angle_lands_in_half_open_range_a_whole_number_of_turns_away(angle):
    wrapped = float(wrap_angle(angle))
    assert -math.pi <= wrapped < math.pi
    turns = (angle - wrapped) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-9
    assert math.isclose(float(wrap_angle(wrapped)), wrapped, abs_tol=1e-12)  # already wrapped: unchanged


@PROPERTIES
@given(poses, poses)
def test_compose_is_the_product_of_homogeneous_matrices(first, second):
    composed = compose(first, second)
    assert -math.pi <= composed[2] < math.pi
    assert_same_pose(composed, pose_of(matrix(first) @ matrix(second)))


@PROPERTIES
@given(poses, poses, poses)
def test_compose_is_associative(a, b, c):
    assert_same_pose(compose(compose(a, b), c), compose(a, compose(b, c)))


@PROPERTIES
@given(poses)
def test_a_pose_composed_with_its_inverse_is_the_identity(pose):
    inverse = pose_of(np.linalg.inv(matrix(pose)))
    for product in (compose(pose, inverse), compose(inverse, pose)):
        np.testing.assert_allclose(product[:2], 0.0, rtol=0, atol=1e-9)
        assert abs(wrap_angle(product[2])) < 1e-9


@PROPERTIES
@given(poses, poses, st.lists(st.tuples(coordinates, coordinates), min_size=1, max_size=5).map(np.array))
def test_transforming_by_a_composition_is_transforming_twice(first, second, points):
    twice = transform_points(first, transform_points(second, points)[0])[0]
    np.testing.assert_allclose(transform_points(compose(first, second), points)[0], twice, rtol=0, atol=1e-9)
    homogeneous = (matrix(first) @ np.c_[points, np.ones(len(points))].T).T[:, :2]
    np.testing.assert_allclose(transform_points(first, points)[0], homogeneous, rtol=0, atol=1e-9)


@PROPERTIES
@given(poses, poses)
def test_pose_errors_are_symmetric_and_rotation_is_at_most_pi(pose, truth):
    translation, rotation = pose_errors(pose, truth)
    back_translation, back_rotation = pose_errors(truth, pose)
    assert math.isclose(translation, back_translation, abs_tol=1e-12)
    assert math.isclose(rotation, back_rotation, abs_tol=1e-9) or math.isclose(rotation, math.pi, abs_tol=1e-9)
    assert 0.0 <= rotation <= math.pi
