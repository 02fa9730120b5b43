"""Typed map entries: one kind per source, the entry's dict kept as given, and what each kind knows."""

from __future__ import annotations

from pathlib import Path

import pytest

from slambench.errors import InputError
from slambench.maps import parse_entry, scene
from slambench.maps.datasets import DATASETS
from slambench.maps.logs import GENERATOR_VERSION

KINDS = {
    "scene": ("artificial", "scene"),
    "real": ({"name": "real", "scan": 3}, "real"),
    "dataset": ("intel", "dataset"),
    "files": ({"name": "room", "map": "m.txt", "scan": "s.txt"}, "files"),
    "ros-map": ({"name": "room", "map": "m.YAML", "scan": "s.txt"}, "ros-map"),
    "log": ({"name": "ring", "log": "ring.log", "scan": 4}, "log"),
    "bag": ({"name": "bot", "bag": "run.bag", "map": "m.yaml", "scan": 1}, "bag"),
    # The keys tell the kind before the name does: a `log:` named like a dataset is a log.
    "log-named-intel": ({"name": "intel", "log": "ring.log"}, "log"),
}


@pytest.mark.parametrize("entry, kind", KINDS.values(), ids=KINDS.keys())
def test_an_entry_parses_to_its_kind_and_gives_back_its_dict_as_given(entry, kind):
    parsed = parse_entry(entry)
    assert parsed.kind == kind
    assert parsed.entry == ({"name": entry} if isinstance(entry, str) else entry)
    assert list(parsed.entry) == list(parsed.entry if isinstance(entry, str) else entry)  # the order kept too
    assert parse_entry(parsed) is parsed


def test_truth_modes_default_by_source_and_are_stripped_from_log_entries_only():
    assert parse_entry({"name": "real"}).truth_mode == "log"
    assert parse_entry({"name": "ring", "log": "ring.log"}).truth_mode == "log"
    assert parse_entry({"name": "intel"}).truth_mode == "checked"
    assert parse_entry({"name": "intel", "truth": "log"}).truth_mode == "log"
    assert parse_entry({"name": "bot", "bag": "run.bag"}).truth_mode == "checked"
    assert parse_entry({"name": "real", "truth": "checked"}).truth_mode == "checked"
    assert parse_entry({"name": "artificial"}).truth_mode is None
    file_map = {"name": "room", "map": "m.txt", "scan": "s.txt", "truth": [1, 2, 0]}
    assert parse_entry(file_map).truth_mode is None and parse_entry(file_map).loadable().entry == file_map
    loadable = parse_entry({"name": "real", "truth": "checked", "scan": 3}).loadable()
    assert loadable.entry == {"name": "real", "scan": 3}
    with pytest.raises(InputError, match="'truth' must be one of log, checked") as raised:
        parse_entry({"name": "real", "truth": "maybe"})
    assert raised.value.key == "maps.real.truth"


def test_each_kind_knows_its_path_keys_log_and_source_version():
    assert parse_entry("artificial").source_version == scene.GENERATOR_VERSION
    assert parse_entry("real").source_version == GENERATOR_VERSION
    assert parse_entry("intel").source_version == f"{GENERATOR_VERSION}+{DATASETS['intel'].sha256[:16]}"
    files = parse_entry({"name": "real", "map": "m.txt", "scan": "s.txt"})
    assert files.source_version is None and files.path_keys == ("map", "scan") and not files.is_log
    # A log named like a built-in source carries that source's version in its run ids; a bag with a map does not.
    assert parse_entry({"name": "real", "log": "x.log"}).source_version == GENERATOR_VERSION
    assert parse_entry({"name": "real", "bag": "b", "map": "/map"}).source_version is None
    assert parse_entry({"name": "real", "bag": "b"}).source_version == GENERATOR_VERSION
    assert parse_entry({"name": "bot", "bag": "b", "map": "/map"}).path_keys == ("bag",)  # an OccupancyGrid topic
    assert parse_entry({"name": "bot", "bag": "b", "map": "m.yml"}).path_keys == ("bag", "map")
    assert parse_entry({"name": "ring", "log": "x.log"}).path_keys == ("log", "poses")
    assert all(parse_entry(name).is_log for name in ("real", "intel"))


def test_paths_are_made_absolute_and_a_scans_suite_lists_its_instances(tmp_path):
    parsed = parse_entry({"name": "room", "map": "m.txt", "scans": ["a/s1.txt", "s2.txt"]})
    absolute = parsed.with_absolute_paths(tmp_path)
    resolved = tmp_path.resolve()
    assert absolute.entry == {
        "name": "room",
        "map": str(resolved / "m.txt"),
        "scans": [str(resolved / "a" / "s1.txt"), str(resolved / "s2.txt")],
    }
    assert absolute.is_suite and absolute.suite_count == 2
    assert [identifier for identifier, _ in absolute.scan_entries()] == ["s1", "s2"]
    assert parse_entry({"name": "room", "map": "m.txt", "scan": str(Path("x") / "q7.txt")}).instance_id == "q7"


BAD = {
    "no-name": ({"map": "m.txt"}, "maps", "a map entry needs a 'name'"),
    "not-a-mapping": (3, "maps", "a map entry is a name or a mapping, not int"),
    "unknown": ({"name": "nowhere"}, "maps", "unknown map 'nowhere'; built-in maps are"),
    "unknown-suite": ({"name": "nowhere", "queries": 3}, "maps.nowhere.queries", "'queries:' makes a suite"),
    "zero-queries": ({"name": "artificial", "queries": 0}, "maps.artificial.queries", "must be a positive integer"),
    "bool-seed": ({"name": "real", "queries": 2, "query_seed": True}, "maps.real.query_seed", "non-negative"),
    "scan-and-queries": ({"name": "real", "scan": 3, "queries": 2}, "maps.real.scan", "not both"),
    "query-and-queries": ({"name": "artificial", "query": [0, 0, 0], "queries": 2}, "maps.artificial.query", "both"),
    "index-holdout-suite": ({"name": "intel", "holdout": "index", "queries": 2}, "maps.intel", "must be pass"),
    "scans-on-a-log": ({"name": "real", "scans": ["a.txt"]}, "maps.real.scans", "belongs to a file map"),
    "scans-and-scan": ({"name": "r", "map": "m", "scan": "s", "scans": ["a"]}, "maps.r.scans", "without 'scan:'"),
    "same-stems": ({"name": "r", "map": "m", "scans": ["a/s.txt", "b/s.txt"]}, "maps.r.scans", "the same stem"),
    "empty-scans": ({"name": "r", "map": "m", "scans": []}, "maps.r.scans", "a non-empty list"),
    "queries-on-files": ({"name": "r", "map": "m", "scan": "s", "queries": 2}, "maps.r.queries", "makes a suite"),
}


@pytest.mark.parametrize("entry, key, message", BAD.values(), ids=BAD.keys())
def test_a_bad_entry_is_refused_on_parse_with_its_key(entry, key, message):
    with pytest.raises(InputError, match=message) as raised:
        parse_entry(entry)
    assert raised.value.key == key and "\n" not in str(raised.value)
