"""Every failure is one line, nothing lost: operating system errors, broken plugins, files that vanish.

The read-only folder is a real read-only tmpfs when this process may mount one (root with CAP_SYS_ADMIN),
else os.open and os.mkdir are patched to raise EROFS inside it (tests run as root, where chmod does not
stop writes). The full disk is os.write patched to raise ENOSPC for files of the results folder.
"""

from __future__ import annotations

import errno
import importlib.metadata
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from slambench.cli import app
from slambench.store import schema, segments
from slambench.store.folder import ResultsFolder

runner = CliRunner()


def invoke(*args):
    return runner.invoke(app, [str(arg) for arg in args])


PROGRESS_LINE = re.compile(r"^(\d+ runs to do, \d+ already stored|\[\d+/\d+\] .*)$")  # progress shares stderr


def one_error_line(result) -> str:
    lines = [line for line in result.stderr.splitlines() if not PROGRESS_LINE.match(line)]
    assert len(lines) == 1 and lines[0].startswith("slambench: error: "), result.stderr
    assert "Traceback" not in result.output
    return lines[0]


@pytest.fixture
def read_only_folder(tmp_path, monkeypatch):
    """An empty folder that refuses writes: a read-only tmpfs when mountable, else patched system calls."""
    folder = tmp_path / "read-only"
    folder.mkdir()
    mounted = False
    if shutil.which("mount") and os.geteuid() == 0:
        command = ["mount", "-t", "tmpfs", "-o", "ro,size=64k", "tmpfs", str(folder)]
        mounted = subprocess.run(command, capture_output=True).returncode == 0
    if not mounted:
        real_open, real_mkdir = os.open, os.mkdir

        def refuse(path) -> None:
            if Path(path).resolve().is_relative_to(folder):
                raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

        def open_(path, flags, *args, **kwargs):
            if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
                refuse(path)
            return real_open(path, flags, *args, **kwargs)

        def mkdir(path, *args, **kwargs):
            refuse(path)
            return real_mkdir(path, *args, **kwargs)

        monkeypatch.setattr(os, "open", open_)
        monkeypatch.setattr(os, "mkdir", mkdir)
    yield folder
    if mounted:
        subprocess.run(["umount", str(folder)], check=True)


def test_a_read_only_results_folder_is_one_line_exit_2(make_grid, doubles, read_only_folder):
    for out in (read_only_folder, read_only_folder / "new"):
        result = invoke("run", make_grid(), "--out", out, "--workers", "1")
        assert result.exit_code == 2, result.output
        line = one_error_line(result)
        assert str(read_only_folder) in line and "Read-only file system (EROFS)" in line


def test_a_full_disk_is_one_line_exit_2_and_a_rerun_completes(make_grid, room, doubles, monkeypatch):
    if not Path("/proc/self/fd").is_dir():
        pytest.skip("needs /proc to tell the results' descriptors from others")
    out = room / "out"
    pending = out / schema.PENDING_DIR / schema.RUNS_DIR
    real_write, writes = os.write, []

    def full_disk(descriptor, data):
        if os.readlink(f"/proc/self/fd/{descriptor}").startswith(str(pending)):
            writes.append(descriptor)
            if len(writes) > 3:  # three runs are stored, then the disk is full
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_write(descriptor, data)

    monkeypatch.setattr(os, "write", full_disk)
    result = invoke("run", make_grid(), "--out", out, "--workers", "1")
    assert result.exit_code == 2, result.output
    line = one_error_line(result)
    assert "No space left on device (ENOSPC)" in line and f"{pending}{os.sep}" in line
    assert ".tmp" not in line  # the final name, not the temporary one
    assert sorted(path.name for path in pending.iterdir() if path.name.startswith(".")) == []
    assert len(ResultsFolder(out).run_statuses()) == 3  # what was stored before stays stored
    monkeypatch.setattr(os, "write", real_write)
    again = invoke("run", make_grid(), "--out", out, "--workers", "1")
    assert again.exit_code == 0 and "5 runs done, 3 skipped" in again.stdout
    assert len(pd.read_parquet(out / "runs")) == 8 and not any(pending.iterdir())  # all compacted into segments


def test_a_run_file_vanishing_while_read_is_skipped(make_grid, room, doubles, monkeypatch):
    # A reader lists the pending runs of a folder being written; the writer compacts one of them meanwhile.
    out = room / "out"
    monkeypatch.setattr(segments.SegmentWriter, "flush", lambda self: None)  # the runs stay pending
    assert invoke("run", make_grid(), "--out", out, "--workers", "1").exit_code == 0
    victim = sorted((out / schema.PENDING_DIR / schema.RUNS_DIR).glob("*.parquet"))[0]
    real_read_file = segments.read_file

    def vanishing(path, columns, schema):
        if Path(path) == victim and victim.exists():  # listed, then removed mid-read
            victim.unlink()
            raise FileNotFoundError(errno.ENOENT, os.strerror(errno.ENOENT), str(victim))
        return real_read_file(path, columns, schema)

    monkeypatch.setattr(segments, "read_file", vanishing)
    result = invoke("status", out)
    assert result.exit_code == 1 and "8 runs: 7 done, 0 failed, 1 missing" in result.stdout, result.output
    assert result.stderr == ""


def test_an_os_error_inside_a_run_is_a_failed_row(make_grid, doubles, monkeypatch):
    from slambench.engine.grid_file import load_grid
    from slambench.engine.identity import expand
    from slambench.engine.one_run import run_one
    from slambench.search import problem

    spec = expand(load_grid(make_grid()))[0]

    def gone(*args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), spec.map_entry["map"])

    monkeypatch.setattr(problem, "load_problem", gone)
    result = run_one(spec)
    assert result.run["status"] == "failed" and result.generations.num_rows == 0
    assert result.run["message"] == f"PermissionError: [Errno 13] Permission denied: '{spec.map_entry['map']}'"


def test_a_plugin_raising_at_import_is_one_line_exit_2(make_grid, room, doubles, monkeypatch):
    (room / "broken_plugin.py").write_text("raise ValueError('the plugin is broken')\n")
    monkeypatch.syspath_prepend(str(room))
    monkeypatch.setenv("SLAMBENCH_PLUGINS", "support.engine_doubles,broken_plugin")
    result = invoke("run", make_grid(), "--out", room / "out")
    line = one_error_line(result)
    assert result.exit_code == 2 and not (room / "out").exists()
    assert "cannot import plugin module 'broken_plugin' named in $SLAMBENCH_PLUGINS: ValueError: the plugin" in line
    sys.modules.pop("broken_plugin", None)


@pytest.fixture
def entry_points(monkeypatch, room):
    """Installed entry points of the group slambench.algorithms, as the registry finds them: set() them."""
    import slambench.algorithms as algorithms
    from slambench.algorithms import base

    monkeypatch.syspath_prepend(str(room))
    points: list[importlib.metadata.EntryPoint] = []

    def installed(group: str) -> list[importlib.metadata.EntryPoint]:
        return [p for p in points if p.group == group]

    # The registry reads importlib.metadata.entry_points when it looks for plugins (or a name bound to it).
    monkeypatch.setattr(importlib.metadata, "entry_points", installed)
    monkeypatch.setattr(algorithms.base, "entry_points", installed, raising=False)
    monkeypatch.setattr(algorithms.base, "_loaded", False)

    def use(**modules: str) -> None:
        for name, source in modules.items():
            (room / f"{name}.py").write_text(source)
            points.append(importlib.metadata.EntryPoint(name, name, algorithms.ENTRY_POINT_GROUP))

    yield use
    base.unregister("entry-walk")
    for point in points:
        sys.modules.pop(point.value, None)


def test_an_entry_point_registers_algorithms(entry_points, make_grid, room, doubles):
    entry_points(
        entry_walk=(
            "from support.engine_doubles import RandomWalk\n"
            "from slambench.algorithms.base import register\n"
            "register('entry-walk')(type('EntryWalk', (RandomWalk,), {'version': '1'}))\n"
        )
    )
    result = invoke("run", make_grid(algorithms=["entry-walk"]), "--out", room / "out", "--workers", "1")
    assert result.exit_code == 0, result.output
    assert set(pd.read_parquet(room / "out" / "runs").algorithm_name) == {"entry-walk"}


def test_an_entry_point_raising_at_import_is_one_line_exit_2(entry_points, make_grid, room, doubles):
    entry_points(broken_entry="raise ValueError('the package is broken')\n")
    # A name no built-in module or SLAMBENCH_PLUGINS module registers: the registry looks at the entry points.
    result = invoke("run", make_grid(algorithms=["entry-walk"]), "--out", room / "out")
    line = one_error_line(result)
    assert result.exit_code == 2 and not (room / "out").exists()
    assert "algorithm plugin 'broken_entry' (broken_entry)" in line and "ValueError: the package is broken" in line
