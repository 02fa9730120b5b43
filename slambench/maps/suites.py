"""Instances: a map entry expands into the problem instances it stands for (a query scan with its truth on a map).

An entry without `queries` or `scans` is one instance, as before suites existed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Instance:
    """One instance of a map entry: a stable id and the entry that loads exactly it (file paths absolute)."""

    id: str
    entry: dict[str, Any]


def instances(entry: Mapping[str, Any], base_dir: str | Path = ".") -> list[Instance]:
    """The instances of a (resolved) map entry, in a stable order."""
    entry = dict(entry)
    return [Instance(single_instance_id(entry), entry)]


def single_instance_id(entry: Mapping[str, Any]) -> str:
    """The id of an entry that is one instance: its scan file's stem for a file map, else the entry's name."""
    scan = entry.get("scan")
    if "map" in entry and isinstance(scan, str):
        return Path(scan).stem
    return str(entry["name"])
