"""The lock that makes one `slambench run` the only writer of a results folder."""

from __future__ import annotations

import contextlib
import json
import os
import socket
from datetime import UTC, datetime
from pathlib import Path

import filelock

from slambench.errors import ResultsError
from slambench.store.schema import LOCK_FILE

try:
    import fcntl
except ImportError:  # Windows: filelock instead
    fcntl = None


class FolderLock:
    """An exclusive lock on a results folder, held by one `slambench run` at a time.

    It is an flock on `LOCK_FILE`: the operating system releases it when its holder exits, even by
    SIGKILL, so a killed run never leaves a stale lock. The holder writes its pid, host and start time
    into the file; a second run that finds the folder locked reports them and gives up at once.

    An flock belongs to the open file, which a forked child shares: a worker forked while the lock is
    held would keep the folder locked after its parent's death. So the descriptor is closed in every
    child forked while it is open (os.register_at_fork), before the child runs any code of its own.
    Where there is no flock (Windows, which has no fork either), filelock provides the same lock.
    """

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / LOCK_FILE
        self._descriptor: int | None = None
        self._fallback: filelock.BaseFileLock | None = None

    def __enter__(self) -> FolderLock:
        self.folder.mkdir(parents=True, exist_ok=True)
        self._acquire()
        self._write_owner(self.path if self._descriptor is None else self._descriptor)
        return self

    def _acquire(self) -> None:
        if fcntl is None:
            self._fallback = filelock.FileLock(self.path, timeout=0)
            try:
                self._fallback.acquire()
            except filelock.Timeout:
                raise self._busy() from None
            return
        descriptor = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(descriptor)
            raise self._busy() from None
        self._descriptor = descriptor
        _HELD_DESCRIPTORS.add(descriptor)

    def __exit__(self, *exc_info: object) -> None:
        if self._descriptor is not None:
            _HELD_DESCRIPTORS.discard(self._descriptor)
            os.close(self._descriptor)  # releases the flock
            self._descriptor = None
        if self._fallback is not None:
            self._fallback.release()
            self._fallback = None

    def owner(self) -> str:
        """Who holds (or last held) the lock, as written by its holder."""
        try:
            info = json.loads(self.path.read_text(encoding="utf-8"))
            return f"pid {info['pid']} on {info['host']}, since {info['since']}"
        except (OSError, ValueError, KeyError, TypeError):
            return "owner unknown"

    def is_held(self) -> bool:
        """Whether some process holds the lock now (a non-blocking probe that releases at once)."""
        if not self.path.is_file():
            return False
        probe = FolderLock(self.folder)
        try:
            probe._acquire()
        except ResultsError:
            return True
        probe.__exit__()
        return False

    def _busy(self) -> ResultsError:
        return ResultsError(f"the folder is in use by another slambench run ({self.owner()})", source=self.folder)

    @staticmethod
    def _write_owner(target: int | Path) -> None:
        since = datetime.now(UTC).isoformat(timespec="seconds")
        info = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "since": since}).encode()
        if isinstance(target, Path):
            target.write_bytes(info)
            return
        os.ftruncate(target, 0)
        os.pwrite(target, info, 0)


_HELD_DESCRIPTORS: set[int] = set()  # of the FolderLocks this process holds


def _close_inherited_locks() -> None:
    for descriptor in _HELD_DESCRIPTORS:
        with contextlib.suppress(OSError):
            os.close(descriptor)
    _HELD_DESCRIPTORS.clear()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_close_inherited_locks)
