"""The built-in `artificial` map: a synthetic urban scene scanned along a route, and the query scan at Q*."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

import slambench
from slambench.errors import InputError
from slambench.geometry import transform_points
from slambench.maps import load_map
from slambench.maps import scene as scene_module
from slambench.maps.laser import Laser, segments_within
from slambench.store.cache import cache_dir

Q_STAR = np.array([18.06, -0.84, 2.21])


@pytest.fixture(scope="module")
def artificial():
    return load_map("artificial")


@pytest.fixture(scope="module")
def scene():
    return scene_module.generate_scene(0)


def test_the_query_pose_is_the_papers_and_stands_in_an_open_street(artificial, scene):
    np.testing.assert_array_equal(artificial.truth, Q_STAR)
    assert not any(scene_module.point_in_polygon(Q_STAR[:2], polygon) for polygon in scene.polygons)
    assert len(segments_within(scene.segments, Q_STAR[:2], 2.0)) == 0  # nothing within 2 m


def test_the_scene_is_a_city_block_of_about_70_by_60_m(artificial, scene):
    width, height = np.ptp(artificial.map_points, axis=0)
    assert 60 <= width <= 72 and 50 <= height <= 62
    outlines = [len(polygon) for polygon in scene.polygons]
    assert sum(n > 4 for n in outlines) >= 10  # irregular buildings and obstacles, not only rectangles
    assert len(scene.polygons) >= 40


def test_the_query_scan_sees_walls_all_around(artificial):
    points = artificial.scan_points
    assert len(points) >= 600  # of 1081 beams
    bearings = np.arctan2(points[:, 1], points[:, 0])
    sectors = np.histogram(bearings, bins=6, range=(-3 * np.pi / 4, 3 * np.pi / 4))[0]
    assert np.all(sectors >= 30)  # returns in every sixth of the field of view, not a corridor
    assert np.hypot(*points.T).max() <= 30.0 + 0.05


def test_scan_and_map_overlap_at_the_truth():
    """E(Q*) ~ N (sigma^2 + the along-wall spacing of a 5 cm map): measured 2.3 N sigma^2 with seed 0."""
    problem = slambench.load_problem("artificial", "local", objective="exact")
    n = len(problem.scan_points)
    noise_variance = 0.01**2
    error = problem.exact_error(problem.truth)[0]
    assert noise_variance * n <= error <= 4.0 * noise_variance * n
    away = problem.exact_error(problem.truth + np.array([0.1, 0.0, 0.0]))[0]
    assert away > 5 * error  # and the overlap is specific to the truth


def test_the_map_does_not_contain_the_query_scan(artificial, scene):
    route = scene.route
    assert np.hypot(*(route[:, :2] - Q_STAR[:2]).T).min() > scene_module.ROUTE_QUERY_GAP
    # The cached map is exactly the one built from the route alone ...
    arrays = scene_module._build_arrays(scene_module._resolve_options({}))
    np.testing.assert_array_equal(arrays["map_points"], artificial.map_points)
    np.testing.assert_array_equal(arrays["route"], route)
    # ... and adding the query pose to the route would have changed it.
    laser = Laser()
    with_query = scene_module.build_map(scene, laser, np.random.default_rng(0), 0.05, np.vstack([route, Q_STAR]))
    without = scene_module.build_map(scene, laser, np.random.default_rng(0), 0.05, route)
    assert len(with_query) != len(without) or not np.array_equal(with_query, without)
    query_world = transform_points(Q_STAR, artificial.scan_points)[0]
    assert cKDTree(artificial.map_points).query(query_world)[0].min() > 0.0


def test_the_same_seed_gives_the_same_scene_and_another_seed_another(scene):
    again = scene_module.generate_scene(0)
    np.testing.assert_array_equal(again.segments, scene.segments)
    np.testing.assert_array_equal(again.route, scene.route)
    other = scene_module.generate_scene(1)
    assert other.segments.shape != scene.segments.shape or not np.array_equal(other.segments, scene.segments)
    assert not any(scene_module.point_in_polygon(Q_STAR[:2], polygon) for polygon in other.polygons)


def test_the_map_is_cached_on_disk(artificial):
    cached = list(cache_dir().glob("map-artificial-*.npz"))
    assert cached
    again = load_map("artificial")
    np.testing.assert_array_equal(again.map_points, artificial.map_points)
    np.testing.assert_array_equal(again.scan_points, artificial.scan_points)


@pytest.mark.parametrize(
    ("options", "words"),
    [({"colour": "red"}, "known: seed"), ({"seed": -1}, "seed"), ({"seed": 1.5}, "seed"), ({"noise": "x"}, "noise")],
)
def test_bad_options_are_refused_with_the_known_ones(options, words):
    with pytest.raises(InputError, match=words):
        load_map({"name": "artificial", **options})
