"""The grid's map entries resolved: unique names, absolute file paths, each entry loaded once to prove it usable;
and what a run's identity knows of a map (file contents hashed, a built-in source's generator version).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from slambench.engine.grid_yaml import grid_error
from slambench.errors import SlambenchError

if TYPE_CHECKING:
    from slambench.engine.grid import Grid


def resolved_maps(grid: Grid, path: Path, root: yaml.Node | None, base_dir: Path) -> list[dict[str, Any]]:
    """The map entries with absolute file paths, each loaded once to prove it usable."""
    from slambench.answers.truth import CheckedTruth, refuse_explicit
    from slambench.maps import parse_entry
    from slambench.maps.suites import instances
    from slambench.search.problem import load_problem
    from slambench.search.sequence import load_sequence_problem

    resolved: list[dict[str, Any]] = []
    names: dict[str, int] = {}
    for index, entry in enumerate(grid.maps):
        where = ("maps", index)
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise grid_error("a map entry needs a 'name'", path, root, where, f"maps.{index}")
        if name in names:
            raise grid_error(
                f"map name {name!r} is already used by maps.{names[name]}; map names must be unique",
                path,
                root,
                where,
                f"maps.{index}.name",
            )
        names[name] = index
        try:
            parsed = parse_entry(entry).with_absolute_paths(base_dir)
            _check_entry_kind(parsed, grid, name)
            # The exact objective only builds a KD-tree: this proves each instance's map and scan usable,
            # cheaply, and leaves the parsed maps in load_problem's per-process cache for the runs. A suite
            # is built here (or read from the disk cache) once.
            for instance in instances(parsed, base_dir, CheckedTruth()):
                if grid.sequential:
                    load_sequence_problem(instance.entry, grid.problems[0], objective="exact", base_dir=base_dir)
                else:
                    load_problem(instance.entry, grid.problems[0], objective="exact", base_dir=base_dir)
            if parsed.truth_mode == "checked" and not parsed.is_suite:
                refuse_explicit(name, instance.entry, base_dir)
        except SlambenchError as error:
            if error.source is not None:
                raise
            key = f"maps.{index}" if error.key in (None, "maps") else error.key
            key = _entry_key(key, name, index)
            raise grid_error(error.message, path, root, where, key, kind=type(error)) from None
        except (ValueError, TypeError, OSError) as error:
            message = f"cannot load map {name!r}: {type(error).__name__}: {error}"
            raise grid_error(message, path, root, where, f"maps.{index}") from None
        resolved.append(parsed.entry)
    return resolved


def _check_entry_kind(parsed: Any, grid: Grid, name: str) -> None:
    """A sequential grid's maps are sequence entries (`sequences:` or `sequence:`), a single-scan grid's are not."""
    from slambench.errors import InputError

    if grid.sequential and not parsed.is_sequence:
        raise InputError(
            f"the problems {', '.join(grid.problems)} run on windows of a log: give map {name!r} 'sequences: N'",
            key=f"maps.{name}",
        )
    if not grid.sequential and parsed.is_sequence:
        raise InputError(
            f"map {name!r} is a sequence entry: its problems are tracking and kidnapped, not "
            f"{', '.join(grid.problems)}",
            key=f"maps.{name}",
        )


def _entry_key(key: str, name: str, index: int) -> str:
    """A source's key (maps.real.queries, maps.NAME.log) as the grid's (maps.0.queries)."""
    from slambench.maps import builtin_maps

    for prefix in {name, *builtin_maps()}:
        if key == f"maps.{prefix}" or key.startswith(f"maps.{prefix}."):
            return f"maps.{index}" + key[len(f"maps.{prefix}") :]
    return key


def map_identity(entry: Mapping[str, Any]) -> dict[str, Any]:
    """What a run id knows of its map: the entry with file contents hashed, its source's generator version
    (`register_source(..., version=)`) and, for a sequence window, the window rule's: a new generator or rule gives
    new ids, as an edited file does."""
    from slambench.maps import parse_entry

    parsed = parse_entry(entry)
    identity = _contents(parsed)
    if parsed.source_version is not None:
        identity["source_version"] = parsed.source_version
    if parsed.is_sequence:  # a window is built by its rule's version: a new rule gives new runs
        from slambench.maps.sequences import SEQUENCE_VERSION

        identity["sequence_version"] = SEQUENCE_VERSION
    return identity


def map_contents(entry: Mapping[str, Any]) -> dict[str, Any]:
    """The map entry with each file path replaced by the sha256 of the file's bytes (the random stream's view)."""
    from slambench.maps import parse_entry

    return _contents(parse_entry(entry))


def _contents(parsed: Any) -> dict[str, Any]:
    identity = parsed.entry
    for key in ("prior", "prior_seed"):  # the local box's rule: in the run's identity where it applies
        identity.pop(key, None)
    for key in parsed.path_keys:
        if isinstance(identity.get(key), str):
            identity[key] = "sha256:" + _content_sha256(Path(identity[key]))
    return identity


def _content_sha256(path: Path) -> str:
    """A file's sha256; a folder's (a ROS 2 bag) over its files' relative names and bytes, in name order."""
    digest = hashlib.sha256()
    if not path.is_dir():
        digest.update(path.read_bytes())
        return digest.hexdigest()
    for member in sorted(p for p in path.rglob("*") if p.is_file()):
        digest.update(member.relative_to(path).as_posix().encode() + b"\0" + member.read_bytes())
    return digest.hexdigest()
