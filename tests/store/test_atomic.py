"""Atomic writes: whole files or none, with the permissions of any new file."""

from __future__ import annotations

import os

import pytest

from slambench.store.atomic import atomic_path, write_bytes_atomically, write_text_atomically


def test_written_files_follow_the_umask_and_leave_no_temporary(tmp_path):
    previous = os.umask(0o022)
    try:
        write_bytes_atomically(tmp_path / "a.parquet", b"abc")
        write_text_atomically(tmp_path / "summary.md", "ü")
        with atomic_path(tmp_path / "figure.png") as temporary:
            temporary.write_bytes(b"png")
    finally:
        os.umask(previous)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.parquet", "figure.png", "summary.md"]
    assert (tmp_path / "summary.md").read_text(encoding="utf-8") == "ü"
    for path in tmp_path.iterdir():
        assert path.stat().st_mode & 0o777 == 0o644, path  # not mkstemp's 0o600: results are shared


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "summary.md"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as temporary:
        temporary.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.md"]
