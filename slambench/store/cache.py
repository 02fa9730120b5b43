"""Caches: the disk folder keyed by content hash, atomic array files, and the in-process memory LRU.

Everything slambench builds from a map (distance fields, bound grids, probability grids, suites, optima) is a
pure function of content, so it is cached twice: on disk under a content hash (shared by processes, written
atomically under a file lock, rebuilt when unreadable) and in memory per process (a small LRU). Both live here
so that every module caches the same way and a test or benchmark can empty every memory cache with one call.
"""

from __future__ import annotations

import hashlib
import os
import threading
import weakref
import zipfile
import zlib
from collections import OrderedDict
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Generic, TypeVar

import numpy as np
from filelock import FileLock

from slambench.store.atomic import atomic_path

Value = TypeVar("Value")


def cache_dir() -> Path:
    """$SLAMBENCH_CACHE, else $XDG_CACHE_HOME/slambench, else ~/.cache/slambench."""
    explicit = os.environ.get("SLAMBENCH_CACHE")
    if explicit:
        path = Path(explicit)
    else:
        base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
        path = Path(base) / "slambench"
    path.mkdir(parents=True, exist_ok=True)
    return path


def content_hash(*parts: bytes | str | np.ndarray) -> str:
    digest = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            digest.update(str(part.dtype).encode() + str(part.shape).encode())
            part = np.ascontiguousarray(part).tobytes()
        elif isinstance(part, str):
            part = part.encode()
        digest.update(len(part).to_bytes(8, "little"))
        digest.update(part)
    return digest.hexdigest()[:24]


def save_arrays_atomically(path: Path, **arrays: np.ndarray) -> None:
    """np.savez to a temporary name in the same folder, then rename: readers never see half a file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary, open(temporary, "wb") as stream:
        np.savez(stream, **arrays)


def load_arrays(path: Path) -> dict[str, np.ndarray] | None:
    """The arrays saved at `path`, or None when absent or unreadable (then the caller rebuilds)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error):
        return None


def file_lock(path: Path) -> FileLock:
    """The lock that makes concurrent processes build the file at `path` once (held while building it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return FileLock(str(path) + ".lock")


_ALL_MEMORY_CACHES: weakref.WeakSet[MemoryCache] = weakref.WeakSet()


class MemoryCache(Generic[Value]):
    """A thread-safe least-recently-used map of at most `size` values, kept for the life of the process.

    `get` returns None when the key is absent; `get_or_build` builds under no lock (two threads may both build,
    the last one kept: builds are pure, so both are right) and keeps the value. `clear()` empties this cache;
    `clear_memory_caches()` empties every one (tests and benchmarks that measure a cold start).
    """

    def __init__(self, size: int, name: str = "") -> None:
        if size < 1:
            raise ValueError("a memory cache holds at least one value")
        self.size = size
        self.name = name
        self._values: OrderedDict[Hashable, Value] = OrderedDict()
        self._lock = threading.Lock()
        _ALL_MEMORY_CACHES.add(self)

    def get(self, key: Hashable) -> Value | None:
        with self._lock:
            if key not in self._values:
                return None
            self._values.move_to_end(key)  # the least recently used is evicted first
            return self._values[key]

    def put(self, key: Hashable, value: Value) -> Value:
        with self._lock:
            self._values[key] = value
            self._values.move_to_end(key)
            while len(self._values) > self.size:
                self._values.popitem(last=False)
        return value

    def get_or_build(self, key: Hashable, build: Callable[[], Value]) -> Value:
        found = self.get(key)
        return found if found is not None else self.put(key, build())

    def __contains__(self, key: Hashable) -> bool:
        with self._lock:
            return key in self._values

    def __len__(self) -> int:
        with self._lock:
            return len(self._values)

    def clear(self) -> None:
        with self._lock:
            self._values.clear()


def clear_memory_caches() -> None:
    """Empty every memory cache of this process (the disk cache is kept)."""
    for memory in list(_ALL_MEMORY_CACHES):
        memory.clear()
