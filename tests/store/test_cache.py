"""The memory cache: least recently used evicted first, one clear() for all, thread-safe builds."""

from __future__ import annotations

import threading

from slambench.store.cache import MemoryCache, clear_memory_caches


def test_the_least_recently_used_value_is_evicted_first():
    memory: MemoryCache[int] = MemoryCache(2)
    memory.put("a", 1)
    memory.put("b", 2)
    assert memory.get("a") == 1  # now "b" is the least recently used
    memory.put("c", 3)
    assert "b" not in memory and memory.get("a") == 1 and memory.get("c") == 3
    assert len(memory) == 2


def test_get_or_build_builds_once_per_key():
    memory: MemoryCache[list] = MemoryCache(4)
    builds = []
    for _ in range(3):
        memory.get_or_build("key", lambda: builds.append(1) or [len(builds)])
    assert builds == [1]


def test_clear_memory_caches_empties_every_cache():
    first: MemoryCache[int] = MemoryCache(3)
    second: MemoryCache[int] = MemoryCache(3)
    first.put(1, 1)
    second.put(2, 2)
    clear_memory_caches()
    assert len(first) == 0 and len(second) == 0


def test_concurrent_puts_never_exceed_the_size():
    memory: MemoryCache[int] = MemoryCache(8)

    def fill(offset: int) -> None:
        for index in range(500):
            memory.put(offset * 1000 + index, index)

    threads = [threading.Thread(target=fill, args=(n,)) for n in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert len(memory) == 8
