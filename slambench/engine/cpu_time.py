"""CPU seconds of a run: its setup (`setup_s`) and its search (`cpu_s`), counted apart.

Which clock, per executor:
- in the main thread of a process (the local pool's workers, `--workers 1`), `time.process_time`: that process
  runs one run at a time, so the process's CPU time is the run's, including what it spends in other threads of
  its own (`de`'s library thread, multi-threaded numpy or numba kernels);
- in any other thread (a Dask worker runs its tasks in worker threads, which may share their process with other
  runs' threads and with Dask's own), `time.thread_time`: the CPU time of that thread only, the honest measure
  there. It leaves out the work of helper threads a method starts (`de`'s scipy loop, a small part of its run:
  the objective is evaluated in the run's thread) and of parallel kernels.

Only the time inside the algorithm's `setup()` and `step()` calls is counted: the engine's own work between two
steps (a generation row, the pose's errors) is not the method's. `elapsed_s` stays wall time, as before.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable, Iterator


def cpu_clock() -> Callable[[], float]:
    """The CPU clock of a run executing in the calling thread (see the module docstring)."""
    return time.process_time if threading.current_thread() is threading.main_thread() else time.thread_time


class SearchClock:
    """Accumulates the CPU seconds spent inside a run's setup() (`setup_s`) and step() calls (`search_s`)."""

    def __init__(self, clock: Callable[[], float] | None = None) -> None:
        self.clock = clock if clock is not None else cpu_clock()
        self.setup_s = 0.0
        self.search_s = 0.0

    @contextlib.contextmanager
    def setup(self) -> Iterator[None]:
        started = self.clock()
        try:
            yield
        finally:
            self.setup_s += self.clock() - started

    @contextlib.contextmanager
    def step(self) -> Iterator[None]:
        started = self.clock()
        try:
            yield
        finally:
            self.search_s += self.clock() - started
