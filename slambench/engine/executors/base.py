"""Where a grid's runs execute: in this process, in a local process pool (the default), or on a Dask cluster.

Every executor is used by run_grid the same way, and this is its whole contract:

    with executor:                                    # __enter__: connect, start what does not depend on the runs
        ...                                           #   (a bad address is a SlambenchError before anything is written)
        executor.submit(pending)                      # the runs to do, before the progress display starts (a pool
        for spec, executed in executor.completed():   #   forks here); then each run's result as it completes, in any
            ...store executed...                      #   order, each spec at most once
        executor.lost, executor.lost_reason           # the runs that could not be completed (a worker died) and why
    # __exit__: stop whatever still runs (also after Ctrl-C or a failed write); what was stored stays

`executed` is one_run.Executed: the run row and its Parquet bytes, computed where the run executed, so that
only the `slambench run` process writes the results folder and workers need no shared disk.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from slambench.engine.grid import RunSpec
from slambench.engine.one_run import Executed, execute


class Executor:
    """The base of every executor; see the module docstring for the contract. Subclasses override `completed`."""

    def __init__(self) -> None:
        self.pending: list[RunSpec] = []
        self.lost: list[RunSpec] = []
        self.lost_reason = ""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        pass

    def submit(self, pending: list[RunSpec]) -> None:
        self.pending = list(pending)

    def completed(self) -> Iterator[tuple[RunSpec, Executed]]:
        raise NotImplementedError


class InProcess(Executor):
    """Each run in this process, one after the other (`--workers 1`)."""

    def completed(self) -> Iterator[tuple[RunSpec, Executed]]:
        for spec in self.pending:
            yield spec, execute(spec)
