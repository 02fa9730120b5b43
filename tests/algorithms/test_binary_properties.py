"""The binary coding round trip, as properties (hypothesis, bounded and derandomized): any three field values
encoded most significant bit first decode back to exactly those values, and to the box's lattice point."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from slambench.algorithms.binary import CHROMOSOME_BITS, FIELD_BITS, FIELD_MAX, decode, field_values

PROPERTIES = settings(max_examples=150, deadline=None, derandomize=True)

fields = st.tuples(*[st.integers(0, FIELD_MAX)] * 3)
bounds = st.floats(-1000.0, 1000.0, allow_nan=False, allow_infinity=False)
widths = st.floats(1e-3, 1000.0, allow_nan=False, allow_infinity=False)
boxes = st.tuples(st.tuples(bounds, bounds, bounds), st.tuples(widths, widths, widths)).map(
    lambda box: (np.array(box[0]), np.array(box[0]) + np.array(box[1]))
)


def encode(values: tuple[int, int, int]) -> np.ndarray:
    """The reference encoder: each value's 10 bits, most significant first, fields x | y | alpha."""
    text = "".join(format(value, f"0{FIELD_BITS}b") for value in values)
    return np.array([[char == "1" for char in text]])


@PROPERTIES
@given(fields)
def test_field_values_invert_the_encoding_exactly(values):
    bits = encode(values)
    assert bits.shape == (1, CHROMOSOME_BITS)
    np.testing.assert_array_equal(field_values(bits)[0], values)


@PROPERTIES
@given(fields, boxes)
def test_a_chromosome_decodes_to_its_lattice_point_inside_the_box(values, box):
    lower, upper = box
    pose = decode(encode(values), lower, upper)[0]
    step = (upper - lower) / FIELD_MAX
    np.testing.assert_allclose(pose, lower + np.array(values) * step, rtol=1e-12, atol=1e-9)
    assert np.all(pose >= lower - 1e-9) and np.all(pose <= upper + 1e-9)
    np.testing.assert_array_equal(np.rint((pose - lower) / step), values)  # and back to the same values
