"""Instances: a map entry expands into the problem instances it stands for (a query scan with its truth on a map).

An entry without `queries` or `scans` is one instance. A suite is picked by a rule, never by hand, and without
looking at how hard an instance is: a log's (real, a dataset, `log:`, `bag:`) by maps.log_queries, ids
`scan-<index>`; the artificial scene's by maps.scene_queries, ids `q00`, `q01`, ...; a file map's `scans:` one
instance per scan file, id the file's stem. Both rules draw from `default_rng(SeedSequence([S, SUITE_STREAM]))`
and take the first N of one sequence, so a larger N extends a smaller one; `query_skip: K` takes the N after the
first K (a split: disjoint from the suite of K).

A log entry's `truth:` mode is stripped from its instances' entries; a checked suite takes an instance check
(answers.truth.CheckedTruth, passed by every caller) that skips refused candidates like unusable ones. A suite
is cached on disk by the content of its definition and of the log it reads, and kept per process.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from slambench.errors import InputError
from slambench.maps.entries import SUITE_KEYS, MapEntry, SceneEntry, parse_entry, suite_size
from slambench.store.atomic import atomic_path
from slambench.store.cache import MemoryCache, cache_dir, content_hash, save_arrays_atomically

SUITE_VERSION = "suites-2"  # bump when a rule changes: cached suites of other versions are ignored
SUITE_STREAM = 8  # the spawn key that separates query draws from every other use of the seed


class InstanceCheck(Protocol):
    """Whether a usable candidate's entry becomes an instance; `key` names the rule in the suite's cache key.
    Hashable (a frozen dataclass): suites are cached per check."""

    key: str

    def __call__(self, entry: dict[str, Any], base_dir: str | Path) -> bool: ...


@dataclass(frozen=True)
class Instance:
    """One instance of a map entry: a stable id and the entry that loads exactly it (file paths absolute)."""

    id: str
    entry: dict[str, Any]


# (id, entry JSON) pairs by (entry JSON, base folder, check): plain strings, so that no caller can change a suite.
_SUITES: MemoryCache[tuple[tuple[str, str], ...]] = MemoryCache(64, "suites")


def instances(
    entry: Mapping[str, Any] | MapEntry, base_dir: str | Path = ".", check: InstanceCheck | None = None
) -> list[Instance]:
    """The instances of a (resolved) map entry, in a stable order; `check` applies to a `truth: checked` suite."""
    parsed = parse_entry(entry)
    if parsed.truth_mode != "checked" or not parsed.is_suite:
        check = None
    loadable = parsed.loadable()
    folder = str(Path(base_dir).resolve())
    text = json.dumps(loadable.entry, sort_keys=True, default=str)
    # Built from the entry's JSON form (paths as strings), which the instances' entries and the cache keys take.
    found = _SUITES.get_or_build(
        (text, folder, check), lambda: _instances(loadable.with_entry(json.loads(text)), Path(folder), check)
    )
    return [Instance(identifier, json.loads(text)) for identifier, text in found]


def _instances(entry: MapEntry, base_dir: Path, check: InstanceCheck | None) -> tuple[tuple[str, str], ...]:
    if entry.kind in ("files", "ros-map") and entry.scans is not None:
        found = entry.scan_entries()
    elif entry.is_sequence and "sequences" in entry.entry:
        found = sequence_suite(entry, base_dir, check)
    elif entry.queries is not None or entry.query_seed is not None:
        found = query_suite(entry, base_dir, check)
    else:
        found = [(entry.instance_id, entry.entry)]
    return tuple((identifier, json.dumps(instance, sort_keys=True)) for identifier, instance in found)


def query_suite(entry: MapEntry, base_dir: Path, check: InstanceCheck | None = None) -> list[tuple[str, dict]]:
    """The (id, entry) pairs of a `queries:` suite: built by its rule, or read from the disk cache."""
    queries, seed, skip = suite_size(entry.entry)
    base = {k: v for k, v in entry.entry.items() if k not in SUITE_KEYS}
    if entry.is_log:
        base["holdout"] = "pass"
    source = entry.with_entry(base)
    if entry.is_log:
        resolved, raw = source.log_source(base_dir)
        digest = raw.digest
    else:
        digest = _scene_digest()
    # A checked suite is cached apart (its key names the check); an unchecked one's key has no check part.
    parts = (SUITE_VERSION, digest, json.dumps(entry.entry, sort_keys=True)) + (() if check is None else (check.key,))
    path = cache_dir() / f"suite-{content_hash(*parts)}.json"
    cached = _read_suite(path)
    if cached is None:
        if entry.is_log:
            cached = _log_suite(base, resolved, raw, queries, seed, base_dir, check, skip)
        else:
            cached = _scene_suite(base, source, queries, seed, skip)
        with atomic_path(path) as temporary:
            Path(temporary).write_text(json.dumps({"version": SUITE_VERSION, "instances": cached}, indent=1))
    return cached


def sequence_suite(entry: MapEntry, base_dir: Path, check: InstanceCheck | None = None) -> list[tuple[str, dict]]:
    """The (id, entry) pairs of a `sequences:` suite (maps.sequences' rule), or read from the disk cache."""
    from slambench.maps.sequences import SEQUENCE_VERSION, sequence_options
    from slambench.maps.sequences import sequence_suite as build

    base, _ = sequence_options(entry.entry)
    base.pop("query_seed", None)
    _, raw = entry.with_entry(base).log_source(base_dir)
    parts = (SUITE_VERSION, SEQUENCE_VERSION, raw.digest, json.dumps(entry.entry, sort_keys=True))
    path = cache_dir() / f"suite-{content_hash(*parts, *(() if check is None else (check.key,)))}.json"
    cached = _read_suite(path)
    if cached is None:
        cached = build(entry.entry, entry, base_dir, _seeded, check)
        with atomic_path(path) as temporary:
            Path(temporary).write_text(json.dumps({"version": SUITE_VERSION, "instances": cached}, indent=1))
    return cached


def _scene_digest() -> str:
    from slambench.maps.scene import GENERATOR_VERSION

    return GENERATOR_VERSION


def _read_suite(path: Path) -> list[tuple[str, dict[str, Any]]] | None:
    try:
        data = json.loads(path.read_text())
        if data["version"] != SUITE_VERSION:
            return None
        return [(str(identifier), dict(entry)) for identifier, entry in data["instances"]]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def capacity(entry: Mapping[str, Any] | MapEntry, base_dir: str | Path = ".") -> int | None:
    """The largest `queries` the rule can give for this entry (its options), or None when unbounded (artificial).

    The usable candidates of a log are counted once and cached on disk beside its suites.
    """
    from slambench.maps.log_queries import query_candidates, usable_regional_map

    parsed = parse_entry(entry)
    if not parsed.is_log:
        return None
    base = {k: v for k, v in parsed.loadable().entry.items() if k not in SUITE_KEYS}
    base["holdout"] = "pass"
    resolved, raw = parsed.with_entry(base).log_source(Path(base_dir))
    path = cache_dir() / f"capacity-{content_hash(SUITE_VERSION, raw.digest, json.dumps(base, sort_keys=True))}.json"
    try:
        return int(json.loads(path.read_text()))
    except (OSError, ValueError, TypeError):
        pass
    graph = raw.graph()
    candidates = query_candidates(graph.scans, resolved["query_range"])
    count = sum(usable_regional_map(graph, {**resolved, "scan": int(i)}) is not None for i in candidates)
    with atomic_path(path) as temporary:
        Path(temporary).write_text(str(count))
    return count


def _seeded(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, SUITE_STREAM]))


def _log_suite(
    base: dict[str, Any],
    resolved: dict[str, Any],
    raw: Any,
    queries: int,
    seed: int,
    base_dir: Path,
    check: InstanceCheck | None = None,
    skip: int = 0,
) -> list[tuple[str, dict[str, Any]]]:
    from slambench.maps.log_queries import query_candidates, usable_regional_map
    from slambench.maps.logs import map_cache_path

    name = str(base["name"])
    graph = raw.graph()
    candidates = query_candidates(graph.scans, resolved["query_range"])
    chosen: dict[int, dict[str, np.ndarray]] = {}
    refused = 0
    for index in _seeded(seed).permutation(candidates):
        options = {**resolved, "scan": int(index), "holdout": "pass"}
        arrays = usable_regional_map(graph, options)
        if arrays is not None:
            # The instance's own load then finds its map in the cache.
            save_arrays_atomically(map_cache_path(options, raw), **arrays)
            if check is not None and not check({**base, "scan": int(index)}, base_dir):
                refused += 1
                continue
            chosen[int(index)] = arrays
            if len(chosen) == skip + queries:
                break
    if len(chosen) < skip + queries:
        checked = f", {refused} usable ones refused by truth: checked" if check is not None else ""
        skipped = f" after the {skip} skipped" if skip else ""
        raise InputError(
            f"asked for {queries} queries{skipped}, but the rule finds only {len(chosen)} usable query scans "
            f"in {Path(raw.label).name} (of {len(candidates)} candidates{checked})",
            key=f"maps.{name}.queries",
        )
    kept = list(chosen)[skip:]  # in the order drawn: the first `skip` are another suite's
    return [(f"scan-{index}", {**base, "scan": index}) for index in sorted(kept)]


def _scene_suite(
    base: dict[str, Any], source: SceneEntry, queries: int, seed: int, skip: int = 0
) -> list[tuple[str, dict]]:
    from slambench.maps.scene_queries import free_space_poses

    poses = free_space_poses(source.scene_options(), skip + queries, _seeded(seed))
    # Two digits at least, never more for a larger suite: q07 is q07 whatever N (and whatever it skips).
    return [(f"q{n:02d}", {**base, "query": [float(v) for v in poses[n]]}) for n in range(skip, skip + queries)]
