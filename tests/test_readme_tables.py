"""Every verdict table of the README is a table that code wrote: each one follows a marker naming its source,

    <!-- from results/benchmark/overview.md: Success -->

(a committed report file, and the heading of the section holding the table: `## Success`, `### mcl against
amcl`), and every cell of the README's table equals the source's cell in the row of the same first cell and the
column of the same header (where several rows share a first cell, one per problem, it matches one of them). A
README table may leave out rows and columns, never change a number. Copying a table by hand, or forgetting to copy
a rerun, fails here.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MARKER = re.compile(r"<!-- from (?P<path>\S+): (?P<section>.+?) -->")


def tables_after(lines: list[str], start: int) -> list[list[str]]:
    """The rows (cells stripped, the separator row dropped) of the first Markdown table at or after `start`."""
    index = start
    while index < len(lines) and not lines[index].startswith("|"):
        index += 1
    rows = []
    while index < len(lines) and lines[index].startswith("|"):
        if not re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", lines[index].strip()):
            rows.append([cell.strip() for cell in lines[index].strip().strip("|").split("|")])
        index += 1
    return rows


def source_table(path: Path, section: str) -> list[list[str]]:
    lines = path.read_text().splitlines()
    starts = [index for index, line in enumerate(lines)
              if line.startswith("#") and line.lstrip("#").strip() == section]  # fmt: skip
    assert starts, f"{path}: no heading {section!r}"
    return tables_after(lines, starts[0] + 1)


def marked_tables() -> list[tuple[int, str, str]]:
    lines = (ROOT / "README.md").read_text().splitlines()
    return [(number, *match.group("path", "section")) for number, line in enumerate(lines)
            if (match := MARKER.search(line))]  # fmt: skip


def test_the_readme_marks_its_verdict_tables():
    assert len(marked_tables()) >= 3


@pytest.mark.parametrize("line, path, section", marked_tables())
def test_each_marked_readme_table_is_a_part_of_its_source(line, path, section):
    lines = (ROOT / "README.md").read_text().splitlines()
    shown = tables_after(lines, line + 1)
    source = source_table(ROOT / path, section)
    assert shown and source, (line, path)
    header, rows = source[0], source[1:]
    columns = {name: index for index, name in enumerate(header)}
    for name in shown[0][1:]:
        assert name in columns, f"README line {line + 1}: column {name!r} is not in {path} ({section})"
    picked = [0, *(columns[name] for name in shown[0][1:])]
    for row in shown[1:]:
        candidates = [source_row for source_row in rows if source_row[0] == row[0]]
        assert candidates, f"README line {line + 1}: row {row[0]!r} is not in {path} ({section})"
        # the README's row is one of the source's rows, seen through the README's columns
        assert any([source_row[index] for index in picked] == row for source_row in candidates), (
            f"README line {line + 1}: {row} is in no row of {path} ({section}): "
            f"{[[source_row[index] for index in picked] for source_row in candidates]}"
        )
