"""QIGA's defining properties: the rotation tables, normalised qubits, fair first observation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slambench.algorithms.base import create
from slambench.algorithms.binary import decode
from slambench.algorithms.qiga import TABLES, observe, rotate
from slambench.search.objective import Objective

PI = np.pi
R = "random"  # the sign is drawn, +1 or -1
# ../shared/ALGORITHMS.md, transcribed: (x_i, best_i, better) -> (dtheta, signs for a*b > 0, a*b < 0, a = 0, b = 0).
HAN2000 = {
    (0, 0, False): (0.0, (0, 0, 0, 0)),
    (0, 0, True): (0.0, (0, 0, 0, 0)),
    (0, 1, False): (0.0, (0, 0, 0, 0)),
    (0, 1, True): (0.05 * PI, (-1, +1, R, 0)),
    (1, 0, False): (0.01 * PI, (-1, +1, R, 0)),
    (1, 0, True): (0.025 * PI, (+1, -1, 0, R)),
    (1, 1, False): (0.005 * PI, (+1, -1, 0, R)),
    (1, 1, True): (0.025 * PI, (+1, -1, 0, R)),
}
# Han and Kim 2002: a worse individual turns by 0.01 pi towards the best's bit; nothing else moves.
QEA2002 = {row: (0.0, (0, 0, 0, 0)) for row in HAN2000}
QEA2002[(0, 1, False)] = (0.01 * PI, (+1, -1, 0, R))
QEA2002[(1, 0, False)] = (0.01 * PI, (-1, +1, R, 0))

# Qubit states (angle of (a, b)) for each sign case; two quadrants or poles each.
CASE_ANGLES = {"a*b>0": [0.3, PI + 0.3], "a*b<0": [2.0, -0.3], "a=0": [PI / 2, -PI / 2], "b=0": [0.0, PI]}


def _qubits(angle: float, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    # Exact zeros at the poles, as the table's "a = 0" and "b = 0" columns mean.
    a, b = np.cos(angle), np.sin(angle)
    a, b = (0.0, np.sign(b)) if abs(a) < 1e-12 else (a, b)
    a, b = (np.sign(a), 0.0) if abs(b) < 1e-12 else (a, b)
    return np.full(shape, a), np.full(shape, b)


@pytest.mark.parametrize("table_name, spec", [("han2000", HAN2000), ("qea2002", QEA2002)])
@pytest.mark.parametrize(
    "row", list(HAN2000), ids=lambda row: f"x{row[0]}-best{row[1]}-{'better' if row[2] else 'worse'}"
)
@pytest.mark.parametrize("case", list(CASE_ANGLES))
def test_one_rotation_turns_each_qubit_by_the_tabled_angle(table_name, spec, row, case):
    observed_bit, best_bit, better = row
    dtheta, signs = spec[row]
    sign = signs[list(CASE_ANGLES).index(case)]
    shape = (200, 30)
    for angle in CASE_ANGLES[case]:
        a, b = _qubits(angle, shape)
        observed = np.full(shape, bool(observed_bit))
        best_bits = np.full(shape[1], bool(best_bit))
        a2, b2 = rotate(
            a, b, observed, best_bits, np.full(shape[0], better), TABLES[table_name], np.random.default_rng(0)
        )
        turned = np.angle((a2 + 1j * b2) / (a + 1j * b))
        if sign == R:
            np.testing.assert_allclose(np.abs(turned), dtheta, rtol=0, atol=1e-12)
            assert 0.4 < np.mean(turned > 0) < 0.6  # both directions, about equally often
        else:
            np.testing.assert_allclose(turned, sign * dtheta, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a2**2 + b2**2, 1.0, rtol=0, atol=1e-12)


def test_rotation_looks_up_each_bit_on_its_own():
    # One individual, bits of every row side by side: each turns by its own row's angle.
    rows = list(HAN2000)
    observed = np.array([[x for x, _, _ in rows]], dtype=bool)
    best_bits = np.array([b for _, b, _ in rows], dtype=bool)
    a, b = _qubits(0.3, (1, len(rows)))
    for better in (False, True):
        a2, b2 = rotate(a, b, observed, best_bits, np.array([better]), TABLES["han2000"], np.random.default_rng(0))
        turned = np.angle((a2 + 1j * b2) / (a + 1j * b))[0]
        expected = [HAN2000[(x, bb, better)][0] * HAN2000[(x, bb, better)][1][0] for x, bb, _ in rows]
        np.testing.assert_allclose(turned, expected, rtol=0, atol=1e-12)


def test_amplitudes_stay_normalised(small_problem, run):
    qiga = create("qiga")
    run(qiga, small_problem("global"), 0, 130)
    np.testing.assert_allclose(qiga.a**2 + qiga.b**2, 1.0, rtol=0, atol=1e-12)
    assert not np.allclose(qiga.a, np.sqrt(0.5))  # the qubits did move


def test_the_first_generation_samples_each_bit_with_probability_one_half(small_problem):
    qiga = create("qiga")
    qiga.setup(small_problem("global"), np.random.default_rng(1), population=4000)
    qiga.step()
    # 5 standard deviations of a fair bit's mean over 4000 individuals: 5 * 0.5 / sqrt(4000) = 0.04.
    assert np.all(np.abs(qiga.bits.mean(axis=0) - 0.5) < 0.04)


class ConstantObjective(Objective):
    def __call__(self, poses: np.ndarray) -> np.ndarray:
        return np.ones(poses.shape[0])


def test_the_stored_best_is_replaced_only_by_a_strictly_better_one(small_problem):
    problem = dataclasses.replace(
        small_problem("global"), objective=ConstantObjective(np.zeros((1, 2)), np.zeros((1, 2)))
    )
    qiga = create("qiga")
    qiga.setup(problem, np.random.default_rng(2))
    qiga.step()
    first_best = qiga.best_bits.copy()
    np.testing.assert_array_equal(first_best, qiga.bits[0])  # ties go to the first individual
    for _ in range(20):
        qiga.step()
    np.testing.assert_array_equal(qiga.best_bits, first_best)


def test_an_observed_bit_is_1_with_probability_b_squared():
    angles = np.array([0.2, 0.6, 1.1, 1.4])  # b^2 = sin^2: 0.04, 0.32, 0.79, 0.97 (a^2 differs)
    b = np.tile(np.sin(angles), (20000, 1))
    frequencies = observe(b, np.random.default_rng(3)).mean(axis=0)
    probabilities = np.sin(angles) ** 2
    assert np.all(np.abs(frequencies - probabilities) <= 5 * np.sqrt(probabilities * (1 - probabilities) / 20000))


def test_the_rotation_compares_each_individual_with_the_best_stored_in_the_same_generation(small_problem):
    # From the start (a = b, a*b > 0, no random sign), each qubit turns by the table's angle for
    # (its bit, the stored best's bit, E <= E(best)), where the best was stored before the rotation:
    # the generation's best individual itself counts as "better".
    problem = small_problem("global")
    qiga = create("qiga")
    qiga.setup(problem, np.random.default_rng(4))
    qiga.step()
    errors = problem.objective(decode(qiga.bits, problem.lower, problem.upper))
    better = errors <= errors.min()
    assert 1 <= better.sum() < better.size
    np.testing.assert_array_equal(qiga.best_bits, qiga.bits[np.argmin(errors)])
    expected = np.array(
        [
            [
                HAN2000[(int(x), int(best), bool(ok))][0] * HAN2000[(int(x), int(best), bool(ok))][1][0]
                for x, best in row
            ]
            for row, ok in zip((zip(bits, qiga.best_bits, strict=True) for bits in qiga.bits), better, strict=True)
        ]
    )
    turned = np.arctan2(qiga.b, qiga.a) - PI / 4
    np.testing.assert_allclose(turned, expected, rtol=0, atol=1e-12)
