"""Atomic, durable file writes: every file slambench writes appears whole or not at all, and stays written.

A writer fills a hidden temporary sibling (".NAME.<pid>.<token>.tmp": hidden, so that pyarrow, DuckDB
and our own loaders skip it), fsyncs it, renames it onto the final name and fsyncs the folder, so that a
power cut after the rename cannot leave a zero-byte or partial file under the final name (ext4 and xfs
may otherwise commit the rename before the data). The file is created by open() with mode 0o666, so the
user's umask applies as for any other file (tempfile.mkstemp would make it 0o600).

An OSError (permission denied, disk full, a read-only file system) names the final path, not the
temporary one, and leaves nothing behind.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

TEMPORARY_SUFFIX = ".tmp"
_O_CLOEXEC = getattr(os, "O_CLOEXEC", 0)  # no descriptor of a result file leaks into a subprocess
_O_DIRECTORY = getattr(os, "O_DIRECTORY", 0)


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary sibling of `path` to write; fsynced and renamed onto `path` on success, removed on failure."""
    path = Path(path)
    temporary = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}{TEMPORARY_SUFFIX}")
    try:
        yield temporary
        fsync_path(temporary)
        os.replace(temporary, path)
        fsync_folder(path.parent)
    except OSError as error:
        temporary.unlink(missing_ok=True)
        if error.filename in (None, str(temporary), temporary):
            raise type(error)(error.errno, error.strerror or str(error), str(path)) from None
        raise
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise


def write_bytes_atomically(path: Path, data: bytes) -> None:
    """`data` to `path` with one open, write, fsync, close and rename (the hot path of storing a run)."""
    with atomic_path(path) as temporary:
        descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL | _O_CLOEXEC, 0o666)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(descriptor, view) :]
        finally:
            os.close(descriptor)


def write_text_atomically(path: Path, text: str) -> None:
    write_bytes_atomically(path, text.encode("utf-8"))


def fsync_path(path: Path) -> None:
    """Flush a written file's data to the disk (through a descriptor of its own: any one flushes the inode)."""
    descriptor = os.open(path, os.O_RDONLY | _O_CLOEXEC)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


def fsync_folder(folder: Path) -> None:
    """Flush a folder's entries (a rename into it) to the disk; a no-op where folders cannot be opened (Windows)."""
    if os.name == "nt":
        return
    descriptor = os.open(folder, os.O_RDONLY | _O_DIRECTORY | _O_CLOEXEC)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
