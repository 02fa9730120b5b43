"""A grid file's YAML with its line numbers, and the one-line errors that name file, line and key path.

The loader refuses a key given twice in a mapping; `line_of` finds the line of a key path (`algorithms.2.params`)
in the parsed node tree, so that every validation step can point at the line it refuses.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from slambench.errors import InputError, SlambenchError, read_text


class _GridLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (YAML itself keeps the last silently)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                duplicate = key in seen
            except TypeError:
                continue  # an unhashable key: the base class reports it
            if duplicate:
                raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def read_yaml(path: Path) -> tuple[Any, yaml.Node | None]:
    text = read_text(path, "grid file")
    loader = _GridLoader(text)
    try:
        root = loader.get_single_node()
        return (None if root is None else loader.construct_document(root)), root
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        context = getattr(error, "context", None)
        message = f"YAML syntax error: {problem}" + (f" ({context})" if context else "")
        raise InputError(message, source=path, line=None if mark is None else mark.line + 1) from None
    finally:
        loader.dispose()


def line_of(root: yaml.Node | None, location: tuple[Any, ...]) -> int | None:
    """1-based line of the deepest YAML node on the key path `location` that exists."""
    node, line = root, None if root is None else root.start_mark.line + 1
    for part in location:
        child = _child(node, part)
        if child is None:
            break
        node, line = child
    return line


def node_at(root: yaml.Node | None, location: tuple[Any, ...]) -> yaml.Node | None:
    """The YAML node at the key path `location`, or None where the path leaves the tree."""
    node = root
    for part in location:
        child = _child(node, part)
        if child is None:
            return None
        node = child[0]
    return node


def _child(node: yaml.Node | None, part: Any) -> tuple[yaml.Node, int] | None:
    """The node under `node` at one key or index, with the line that names it (a key's, an item's)."""
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            if key_node.value == str(part):
                return value_node, key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value):
        child = node.value[part]
        return child, child.start_mark.line + 1
    return None


def grid_error(
    message: str,
    path: Path,
    root: yaml.Node | None,
    where: tuple[Any, ...],
    key: str,
    kind: type[SlambenchError] = InputError,
) -> SlambenchError:
    """An error at the entry `where` of the grid file, naming the file, the entry's line and the key path."""
    return kind(message, source=path, line=line_of(root, where), key=key)
