"""CPU seconds of a run: its setup (`setup_s`) and its search (`cpu_s`), counted apart.

Which clock, per executor:
- in the main thread of a process (the local pool's workers, `--workers 1`), `time.process_time`: that process
  runs one run at a time, so the process's CPU time is the run's, including what it spends in other threads of
  its own (`de`'s library thread, multi-threaded numpy or numba kernels);
- in any other thread (a Dask worker runs its tasks in worker threads, which may share their process with other
  runs' threads and with Dask's own), `time.thread_time`: the CPU time of that thread only, the honest measure
  there, plus what the method reports of the threads it started (`Algorithm.helper_cpu_s`: `de`'s scipy loop,
  which is most of de's CPU time: without it de got three times the generations of a process under the same
  time budget). Parallel kernels' threads (none in slambench's own) are left out there.

Only the time inside the algorithm's `setup()` and `step()` calls is counted: the engine's own work between two
steps (a generation row, the pose's errors) is not the method's. `elapsed_s` stays wall time, as before.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any


def cpu_clock() -> Callable[[], float]:
    """The CPU clock of a run executing in the calling thread (see the module docstring)."""
    return time.process_time if threading.current_thread() is threading.main_thread() else time.thread_time


class SearchClock:
    """Accumulates the CPU seconds spent inside a run's setup() (`setup_s`) and step() calls (`search_s`)."""

    def __init__(self, clock: Callable[[], float] | None = None) -> None:
        self.clock = clock if clock is not None else cpu_clock()
        self.own_thread_only = self.clock is time.thread_time  # then the method's helper threads are added
        self.setup_s = 0.0
        self.search_s = 0.0

    def now(self, algorithm: Any = None) -> float:
        """The clock, plus the CPU seconds of the algorithm's own threads where the clock counts one thread."""
        now = self.clock()
        helper = getattr(algorithm, "helper_cpu_s", None) if self.own_thread_only else None
        if helper is not None:  # (a plugin class outside the Algorithm base has none)
            now += helper()
        return now

    @contextlib.contextmanager
    def setup(self, algorithm: Any = None) -> Iterator[None]:
        started = self.now(algorithm)
        try:
            yield
        finally:
            self.setup_s += self.now(algorithm) - started

    @contextlib.contextmanager
    def step(self, algorithm: Any = None) -> Iterator[None]:
        started = self.now(algorithm)
        try:
            yield
        finally:
            self.search_s += self.now(algorithm) - started
