"""Suites of instances: a deterministic rule, held-out passes, free-space poses, scan-file suites, bad input."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from slambench.errors import InputError
from slambench.geometry import transform_points
from slambench.maps import killian, load_map, logs, scene
from slambench.maps.laser import segments_within
from slambench.maps.log_queries import SPACING_M, query_candidates
from slambench.maps.suites import instances

REAL = {"name": "real", "queries": 5, "query_seed": 0}
ARTIFICIAL = {"name": "artificial", "queries": 5, "query_seed": 0}
PROJECT = Path(__file__).resolve().parents[2]


def fingerprint(entry: dict) -> list[tuple[str, str, str]]:
    """Each instance's id, its entry and a digest of its map, scan and truth."""
    result = []
    for instance in instances(entry):
        data = load_map(instance.entry)
        digest = hashlib.sha256(
            data.map_points.tobytes() + data.scan_points.tobytes() + np.asarray(data.truth).tobytes()
        ).hexdigest()
        result.append((instance.id, json.dumps(instance.entry, sort_keys=True), digest))
    return result


@pytest.mark.parametrize("entry", [REAL, ARTIFICIAL], ids=["real", "artificial"])
def test_the_same_definition_gives_the_same_suite_twice_and_in_another_process(entry, tmp_path):
    here = fingerprint(entry)
    assert fingerprint(dict(entry)) == here
    assert len(here) == 5 and len({identifier for identifier, _, _ in here}) == 5
    # Another process with an empty cache builds the suite from scratch.
    script = (
        "import json, sys; sys.path.insert(0, sys.argv[1]); from test_maps_suites import fingerprint; "
        "print(json.dumps(fingerprint(json.loads(sys.argv[2]))))"
    )
    environment = {**os.environ, "SLAMBENCH_CACHE": str(tmp_path), "PYTHONPATH": str(PROJECT)}
    command = [sys.executable, "-c", script, str(Path(__file__).parent), json.dumps(entry)]
    output = subprocess.run(command, env=environment, capture_output=True, text=True, check=True).stdout
    assert [tuple(row) for row in json.loads(output)] == here


@pytest.mark.parametrize("entry", [REAL, ARTIFICIAL], ids=["real", "artificial"])
def test_another_query_seed_gives_another_suite_and_a_larger_one_extends_it(entry):
    suite = instances(entry)
    ids = {instance.id for instance in suite}
    other = instances({**entry, "query_seed": 1})
    assert [i.entry for i in other] != [i.entry for i in suite]
    if entry["name"] == "real":  # other scans (artificial ids are q00.. in every suite)
        assert {instance.id for instance in other} != ids
    larger = instances({**entry, "queries": 8})
    if entry["name"] == "real":  # listed by scan index: the five are among the eight
        assert ids <= {instance.id for instance in larger}
    else:  # in draw order: the first five are the five
        assert [i.entry for i in larger[:5]] == [i.entry for i in instances(entry)]


def test_killian_instances_are_scan_ids_with_their_whole_pass_held_out():
    graph = killian.read_embedded()
    suite = instances({**REAL, "queries": 12})
    assert all(instance.id == f"scan-{instance.entry['scan']}" for instance in suite)
    longer_than_neighbours = 0
    for instance in suite:
        assert instance.entry["holdout"] == "pass" and "queries" not in instance.entry
        query = instance.entry["scan"]
        arrays = logs.regional_map(graph, query, 20.0, 10, 30.0, "pass")
        world = transform_points(arrays["truth"], arrays["scan_points"])[0]
        low = np.minimum(arrays["box_lower"][:2], world.min(axis=0)) - 1.0 - logs.PASS_MARGIN
        high = np.maximum(arrays["box_upper"][:2], world.max(axis=0)) + 1.0 + logs.PASS_MARGIN
        inside = np.all((graph.scans.pose[:, :2] >= low) & (graph.scans.pose[:, :2] <= high), axis=1)
        for source in arrays["sources"]:
            # Between any map scan and the query (in time) the robot left the query's surroundings.
            between = inside[min(source, query) : max(source, query) + 1]
            assert not between.all(), (query, source)
            assert abs(source - query) > 10
        first, last = logs.query_pass(graph.scans.pose, query, low, high)
        longer_than_neighbours += (query - first > 10) or (last - query > 10)
    assert longer_than_neighbours > 0  # the pass rule holds out more than the +-10 time neighbours


def test_the_real_options_apply_to_every_instance():
    suite = instances({**REAL, "region": 16.0, "query_range": 25.0, "frame": "log"})
    for instance in suite:
        assert {k: instance.entry[k] for k in ("region", "query_range", "frame")} == {
            "region": 16.0,
            "query_range": 25.0,
            "frame": "log",
        }
        data = load_map(instance.entry)
        assert np.hypot(*data.scan_points.T).max() <= 25.0
        np.testing.assert_array_equal(data.truth, killian.read_embedded().scans.pose[instance.entry["scan"]])


def test_killian_candidates_are_spread_along_the_trajectory():
    graph = killian.read_embedded()
    candidates = query_candidates(graph.scans, 30.0)
    poses = graph.scans.pose[candidates, :2]
    distances, _ = cKDTree(poses).query(poses, k=2)
    assert distances[:, 1].min() >= SPACING_M
    assert np.all(np.diff(candidates) > 0)
    for instance in instances({**REAL, "queries": 12}):
        assert instance.entry["scan"] in candidates


def test_artificial_queries_stand_in_free_space_off_the_route():
    world = scene.generate_scene(0)
    suite = instances({**ARTIFICIAL, "queries": 20})
    assert [instance.id for instance in suite] == [f"q{n:02d}" for n in range(20)]
    for instance in suite:
        pose = np.array(instance.entry["query"])
        assert np.hypot(*(world.route[:, :2] - pose[:2]).T).min() > 0.5
        assert not any(scene.point_in_polygon(pose[:2], polygon) for polygon in world.polygons)
        assert len(segments_within(world.segments, pose[:2], 0.6)) == 0
        assert any(s.distance(pose[:2])[0] <= s.width / 2 + scene.SIDEWALK for s in world.streets)
        data = load_map(instance.entry)
        np.testing.assert_array_equal(data.truth, pose)
        assert len(data.scan_points) > 100
    # All instances share the one map of the scene.
    maps = {load_map(instance.entry).map_points.tobytes() for instance in suite[:3]}
    assert len(maps) == 1 and maps == {load_map("artificial").map_points.tobytes()}


def test_a_file_map_with_scans_is_one_instance_per_scan_file(tmp_path):
    map_path = tmp_path / "room.txt"
    map_path.write_text("0, 0\n1, 0\n0, 1\n1, 1\n")
    for name in ("a", "b"):
        (tmp_path / f"{name}.txt").write_text("0.5, 0.5, 0\n2\n0.5, 0.5\n-0.5, -0.5\n")
    entry = {"name": "room", "map": str(map_path), "scans": [str(tmp_path / "a.txt"), str(tmp_path / "b.txt")]}
    suite = instances(entry)
    assert [instance.id for instance in suite] == ["a", "b"]
    assert [instance.entry["scan"] for instance in suite] == entry["scans"]
    assert all("scans" not in instance.entry for instance in suite)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "a.txt").write_text("0, 0, 0\n1\n0, 0\n")
    with pytest.raises(InputError, match="same stem 'a'"):
        instances({**entry, "scans": [str(tmp_path / "a.txt"), str(tmp_path / "other" / "a.txt")]})


@pytest.mark.parametrize(
    "entry, message",
    [
        ({"name": "real", "queries": 0}, "maps.real.queries: 'queries' must be a positive integer"),
        ({"name": "real", "queries": True}, "maps.real.queries: 'queries' must be a positive integer"),
        ({"name": "artificial", "queries": 2, "query_seed": -1}, "'query_seed' must be a non-negative integer"),
        ({"name": "real", "queries": 100000}, "asked for 100000 queries, but the rule finds only"),
        ({"name": "real", "queries": 3, "scan": 1480}, "give 'scan:' .* or 'queries:'"),
        ({"name": "real", "queries": 3, "holdout": "index"}, "'holdout' must be pass"),
        ({"name": "artificial", "queries": 3, "query": [0, 0, 0]}, "give 'query:'"),
        ({"name": "mine", "map": "m.txt", "scan": "s.txt", "queries": 3}, "a file map takes 'scans"),
        ({"name": "mine", "map": "m.txt", "scans": []}, "non-empty list"),
        ({"name": "mine", "map": "m.txt", "scans": ["a.txt"], "scan": "s.txt"}, "without 'scan:'"),
    ],
)
def test_bad_suite_definitions_are_refused_naming_the_key(entry, message):
    with pytest.raises(InputError, match=message):
        instances(entry)


def test_a_suite_entry_is_not_loaded_as_one_map():
    with pytest.raises(InputError, match="is a suite"):
        load_map(REAL)


@pytest.mark.parametrize("name", ["artificial", "real"])
def test_query_skip_takes_the_suite_after_the_first_k_disjoint_from_it_and_together_the_larger_one(name):
    first = instances({"name": name, "queries": 4})
    after = instances({"name": name, "queries": 3, "query_skip": 4})
    both = instances({"name": name, "queries": 7})
    assert not {i.id for i in first} & {i.id for i in after}
    by_id = {i.id: i.entry for i in both}
    assert {i.id: i.entry for i in first + after} == by_id
    assert all("query_skip" not in entry for entry in by_id.values())


def test_a_negative_query_skip_is_refused_naming_the_key():
    with pytest.raises(InputError, match="maps.artificial.query_skip: 'query_skip' must be a non-negative integer"):
        instances({"name": "artificial", "queries": 2, "query_skip": -1})
