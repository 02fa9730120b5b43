"""The objective's kernels: their defining properties, their labels, their bad inputs, and both backends of E
under each (the exact one equals rho of the KD-tree's distances; the field keeps its accuracy promise)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.objective_maps import global_poses, local_poses

import slambench
from slambench.errors import InputError
from slambench.search.kernels import SQUARED_KERNEL, Kernel, KernelError, parse_kernel
from slambench.search.problem import Problem
from slambench.search.rho import rho_at, weight_at

KERNEL_SPECS = [
    "squared",
    {"name": "truncated", "c": 0.3},
    {"name": "huber", "delta": 0.1},
    {"name": "cauchy", "c": 0.2},
    {"name": "likelihood", "max_range": 30.0},
]
DISTANCES = np.concatenate([[0.0, 1e-9, 0.1, 0.2, 0.3, 0.30000001], np.linspace(0.0, 40.0, 4001)])


@pytest.fixture(params=KERNEL_SPECS, ids=lambda spec: parse_kernel(spec).label)
def kernel(request) -> Kernel:
    return parse_kernel(request.param)


def test_the_formulas_by_hand():
    d = np.array([0.0, 0.1, 0.5, 2.0])
    np.testing.assert_allclose(parse_kernel({"name": "truncated", "c": 0.3}).rho(d), [0.0, 0.01, 0.09, 0.09])
    np.testing.assert_allclose(parse_kernel({"name": "huber", "delta": 0.2}).rho(d), [0, 0.01, 0.2 * 0.8, 0.2 * 3.8])
    np.testing.assert_allclose(parse_kernel({"name": "cauchy", "c": 0.5}).rho(d), 0.25 * np.log1p((d / 0.5) ** 2))
    # AMCL's model: -log(z_hit exp(-d^2 / 2 sigma^2) + z_rand / max_range), less its value at 0
    likelihood = parse_kernel({"name": "likelihood", "max_range": 20.0})
    model = -np.log(0.5 * np.exp(-(d**2) / (2 * 0.2**2)) + 0.5 / 20.0)
    np.testing.assert_allclose(likelihood.rho(d), model - model[0], rtol=1e-12, atol=1e-15)


def test_squared_is_numpys_square_to_the_bit():
    rng = np.random.default_rng(0)
    d = rng.exponential(0.3, 10_000)
    assert np.array_equal(SQUARED_KERNEL.rho(d), np.square(d))
    assert np.array_equal(SQUARED_KERNEL.weight(d), np.ones_like(d))
    assert all(rho_at(x, 0, SQUARED_KERNEL.constants) == x * x for x in d[:100])


def test_rho_is_non_decreasing_from_zero(kernel):
    values = kernel.rho(np.sort(DISTANCES))
    assert values[0] == 0.0
    assert np.all(np.diff(values) >= 0.0)


def test_rho_grows_at_most_quadratically(kernel):
    # rho(lambda d) <= lambda^2 rho(d), lambda >= 1: what carries the field's promise over to every kernel
    d = DISTANCES[DISTANCES > 0]
    for factor in (1.0001, 1.01, 1.1, 2.0, 10.0):
        assert np.all(kernel.rho(factor * d) <= factor**2 * kernel.rho(d) * (1 + 1e-12) + 1e-300)


def test_the_compiled_rho_is_the_vectorised_one(kernel):
    compiled = np.array([rho_at(float(x), kernel.code, kernel.constants) for x in DISTANCES])
    np.testing.assert_allclose(compiled, kernel.rho(DISTANCES), rtol=1e-13, atol=1e-300)


def test_the_compiled_weight_is_the_vectorised_one(kernel):
    compiled = np.array([weight_at(float(x), kernel.code, kernel.constants) for x in DISTANCES])
    np.testing.assert_allclose(compiled, kernel.weight(DISTANCES), rtol=1e-13, atol=1e-300)


def test_the_weights_are_half_the_derivative_over_d(kernel):
    d = np.linspace(0.01, 3.0, 600)
    d = d[np.abs(d - 0.3) > 1e-3]  # truncated: no derivative at c
    step = 1e-6
    derivative = (kernel.rho(d + step) - kernel.rho(d - step)) / (2 * step)
    np.testing.assert_allclose(kernel.weight(d), derivative / (2 * d), rtol=1e-5, atol=1e-9)


@pytest.mark.parametrize(
    ("spec", "label"),
    [
        ("squared", "squared"),
        ("truncated", "truncated-0.3"),
        ({"name": "truncated", "c": 0.25}, "truncated-0.25"),
        ({"name": "huber", "delta": 0.1}, "huber-0.1"),
        ({"name": "cauchy"}, "cauchy-0.3"),
        ("likelihood", "likelihood"),
        ({"name": "likelihood", "sigma_hit": 0.1}, "likelihood-sigma_hit0.1"),
        ({"name": "likelihood", "max_range": 30, "z_hit": 0.9}, "likelihood-max_range30-z_hit0.9"),
    ],
)
def test_labels_are_stable_and_name_the_parameters(spec, label):
    kernel = parse_kernel(spec)
    assert kernel.label == label
    assert parse_kernel(kernel.spec()) == kernel  # the full spec parses back to the same kernel


def test_likelihood_takes_the_maps_range_when_it_gives_none():
    kernel = parse_kernel("likelihood")
    assert kernel.resolved(12.0).param("max_range") == 12.0
    assert kernel.resolved(12.0).label == "likelihood-max_range12"  # the resolved kernel; rows carry the spec's
    given = parse_kernel({"name": "likelihood", "max_range": 5})
    assert given.resolved(12.0) is given
    assert parse_kernel("truncated").resolved(12.0) == parse_kernel("truncated")


@pytest.mark.parametrize(
    ("spec", "key", "message"),
    [
        ("gaussian", "name", "unknown kernel 'gaussian'; known: squared, truncated, huber, cauchy, likelihood"),
        ({"c": 0.3}, "name", "unknown kernel None"),
        ({"name": "truncated", "c": 0}, "c", "kernel 'truncated': c must be greater than 0 (found 0)"),
        ({"name": "truncated", "c": -0.5}, "c", "c must be greater than 0 (found -0.5)"),
        ({"name": "huber", "delta": "big"}, "delta", "delta must be a finite number (found 'big')"),
        ({"name": "cauchy", "c": math.inf}, "c", "c must be a finite number"),
        ({"name": "likelihood", "sigma_hit": 0}, "sigma_hit", "sigma_hit must be greater than 0 (found 0)"),
        ({"name": "likelihood", "z_rand": 0}, "z_rand", "z_rand must be greater than 0"),
        ({"name": "likelihood", "max_range": -1}, "max_range", "max_range must be greater than 0"),
        ({"name": "truncated", "delta": 0.3}, "delta", "unknown parameter 'delta' of kernel 'truncated'; known: c"),
        ({"name": "squared", "c": 0.3}, "c", "unknown parameter 'c' of kernel 'squared'; known: none"),
        (3, None, "a kernel is a name or a mapping with a 'name', found int"),
    ],
)
def test_bad_kernels_are_refused_naming_the_parameter(spec, key, message):
    with pytest.raises(KernelError, match=message.replace("(", r"\(").replace(")", r"\)")) as caught:
        parse_kernel(spec)
    assert caught.value.key == key


# ------------------------------------------------------------------------------------------- backends


@pytest.fixture(scope="module", params=["artificial", "real"])
def map_name(request) -> str:
    return request.param


def test_the_exact_backend_sums_rho_of_the_kd_trees_distances(map_name, kernel):
    problem = slambench.load_problem(map_name, "global", objective="exact", kernel=kernel)
    assert problem.kernel == kernel.resolved(None) or problem.kernel.name == "likelihood"
    poses = global_poses(problem, 20, seed=3)
    from slambench.geometry import transform_points

    world = transform_points(poses, problem.scan_points)
    distances, _ = problem.exact.tree.query(world.reshape(-1, 2))
    expected = problem.kernel.rho(distances).reshape(len(poses), -1).sum(axis=1)
    np.testing.assert_array_equal(problem.exact_error(poses), expected)
    assert problem.truth_error == problem.exact_error(problem.truth)[0]


def test_the_squared_kernel_gives_todays_problem_to_the_bit(map_name):
    today = slambench.load_problem(map_name, "global", objective="field")
    squared = slambench.load_problem(map_name, "global", objective="field", kernel=parse_kernel({"name": "squared"}))
    poses = global_poses(today, 200, seed=5)
    assert np.array_equal(today.error(poses), squared.error(poses))
    assert np.array_equal(today.exact_error(poses), squared.exact_error(poses))


def max_relative_error(problem: Problem, poses: np.ndarray) -> float:
    exact = problem.exact_error(poses)
    return float(np.max(np.abs(problem.error(poses) - exact) / exact))


def test_the_field_keeps_its_promise_under_every_kernel(map_name, kernel):
    # the same promise as the squared kernel's (tests/search/test_objective_field.py): 1% at random global
    # poses, 3% near the truth; and the field never reads below the exact E (its distances are to map points)
    problem = slambench.load_problem(map_name, "global", objective="field", kernel=kernel)
    assert problem.objective.kernel == problem.kernel
    far, near = global_poses(problem, 1000, seed=11), local_poses(problem, 1000, seed=12)
    assert max_relative_error(problem, far) <= 0.01
    assert max_relative_error(problem, near) <= 0.03
    assert np.all(problem.error(near) >= problem.exact_error(near) * (1 - 1e-9))


def test_the_field_marks_non_finite_poses_under_a_kernel():
    problem = slambench.load_problem("real", "global", objective="field", kernel=parse_kernel("truncated"))
    values = problem.error(np.array([[np.nan, 0.0, 0.0], [0.0, 0.0, np.inf], [*problem.truth]]))
    assert np.isnan(values[:2]).all() and np.isfinite(values[2])


def test_load_problem_takes_a_kernel_or_its_spec_and_refuses_a_bad_one_in_one_line():
    spec = slambench.load_problem("real", "local", kernel={"name": "truncated", "c": 0.3})
    parsed = slambench.load_problem("real", "local", kernel=parse_kernel({"name": "truncated", "c": 0.3}))
    assert spec.kernel == parsed.kernel
    pose = np.array([[*spec.truth]]) + 0.05
    assert spec.error(pose) == pytest.approx(parsed.error(pose))
    with pytest.raises(InputError) as refused:
        slambench.load_problem("real", "local", kernel={"name": "nonsense"})
    assert "\n" not in str(refused.value)
