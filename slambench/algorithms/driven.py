"""Step by step through a library optimizer that owns its loop (scipy's differential_evolution).

Such a library calls the objective itself. `Driven` runs it in a helper thread and hands every
population it asks for to the calling thread, which evaluates it and answers; so `step()` keeps its
contract (one population, evaluated by `problem.error` in the caller's thread) and the library is
used unmodified. The two threads take turns and never compute at the same time.
"""

from __future__ import annotations

import queue
import threading
import time
import weakref
from collections.abc import Callable
from typing import Any

import numpy as np

Objective = Callable[[np.ndarray], np.ndarray]
JOIN_TIMEOUT_S = 30.0  # a library between two objective calls finishes its generation well within this


class Aborted(BaseException):
    """Raised inside the library's objective when the run it serves has ended."""


class Driven:
    """A library's loop in a helper thread, asked for one population at a time.

    - `Driven(solve)`: `solve(objective)` runs the library with `objective(poses (n, 3)) -> errors (n,)`
      and returns its result. Nothing runs until `next_request()`.
    - `next_request()` starts the helper on its first call, then waits until the library asks for a
      population (returns it) or returns (gives None; its result is in `result`). An exception raised
      by the library is raised here.
    - `answer(errors)` hands the errors of the population last returned back to the library.
    - `close()` ends the helper: a library waiting for errors gets `Aborted` raised from its objective
      (a BaseException, so no library's `except Exception` swallows it) and the thread is joined.
      Idempotent. A Driven dropped without `close()` is closed when it is garbage-collected, and the
      helper is a daemon thread, so a run stopped in any way leaves no thread blocked.

    Between `answer` and the next request only the helper runs; between a request and its answer only
    the caller does. `helper_cpu_s` is the helper thread's CPU time so far (its `time.thread_time`, written
    by the helper just before each hand-over), for a clock that counts only the caller's thread
    (engine.cpu_time, on Dask).
    """

    def __init__(self, solve: Callable[[Objective], Any], name: str = "slambench-driven") -> None:
        self.requests: queue.SimpleQueue = queue.SimpleQueue()  # helper -> caller: ("ask" | "done" | "error", value)
        self.answers: queue.SimpleQueue = queue.SimpleQueue()  # caller -> helper: ("errors" | "abort", value)
        self.cpu = [0.0]  # the helper's CPU seconds at its last hand-over, written by the helper
        self.thread = threading.Thread(
            target=_serve, args=(solve, self.requests, self.answers, self.cpu), name=name, daemon=True
        )
        self.result: Any = None
        self.done = False
        self._finalizer = weakref.finalize(self, _abort, self.answers, self.thread)

    def next_request(self) -> np.ndarray | None:
        if self.done:
            return None
        if self.thread.ident is None:  # not started yet
            self.thread.start()
        kind, value = self.requests.get()
        if kind == "ask":
            return value
        self.done = True
        self.close()
        if kind == "error":
            raise value
        self.result = value
        return None

    @property
    def helper_cpu_s(self) -> float:
        return self.cpu[0]

    def answer(self, errors: np.ndarray) -> None:
        self.answers.put(("errors", errors))

    def close(self) -> None:
        self.done = True
        self._finalizer()


def _serve(
    solve: Callable[[Objective], Any], requests: queue.SimpleQueue, answers: queue.SimpleQueue, cpu: list[float]
) -> None:
    """The helper thread: run the library, relaying each of its objective calls to the caller."""

    def objective(poses: np.ndarray) -> np.ndarray:
        cpu[0] = time.thread_time()
        requests.put(("ask", poses))
        kind, value = answers.get()
        if kind == "abort":
            raise Aborted
        return value

    try:
        result = solve(objective)
        cpu[0] = time.thread_time()
        requests.put(("done", result))
    except Aborted:
        pass
    except BaseException as error:  # handed to the caller, which raises it
        cpu[0] = time.thread_time()
        requests.put(("error", error))


def _abort(answers: queue.SimpleQueue, thread: threading.Thread) -> None:
    # Holds no reference to the Driven (a finalizer must not), only to what the helper waits on.
    if thread.ident is None or not thread.is_alive():
        return
    answers.put(("abort", None))
    if thread is not threading.current_thread():
        thread.join(JOIN_TIMEOUT_S)
