"""Runs on a Dask distributed cluster: `slambench run --scheduler ADDRESS|local:N` (see slambench.engine.executors).

- ADDRESS is an existing cluster's scheduler (tcp://host:8786); one that does not answer within
  CONNECT_TIMEOUT_S is a SlambenchError (one line, exit 2), before anything is written. `local:N` starts a
  LocalCluster of N worker processes of one thread each, for trying it, and stops it at the end.
- Runs go out in batches of consecutive runs (executors.pool.batches over the cluster's threads, up to
  MAX_BATCH runs a task: a task costs Dask about a millisecond, a batch shares it). Each task imports the
  plugins named in this process's SLAMBENCH_PLUGINS first, so a worker knows the same algorithms.
- A task returns its runs' rows and Parquet bytes to this process, the only one that writes: workers need
  no shared disk (but file maps must be readable at the same path on the workers).
- A worker lost mid-task: the scheduler reruns its tasks on the other workers, up to its
  `distributed.scheduler.allowed-failures` (3 by default); a task that fails that often (a run that kills its
  worker every time) is reported lost, like a pool worker's death.
- Time limits are run_one's cooperative deadline only: Dask runs tasks in worker threads (see one_run).
"""

from __future__ import annotations

import contextlib
import importlib
import logging
from collections.abc import Iterator
from typing import Any

import distributed

from slambench.engine.executors.base import Executor
from slambench.engine.executors.pool import batches
from slambench.engine.grid import RunSpec
from slambench.engine.one_run import Executed, execute_batch, failed_run
from slambench.engine.plugins import import_plugins
from slambench.errors import SlambenchError

CONNECT_TIMEOUT_S = 5
MAX_BATCH = 16
LOCAL_PREFIX = "local:"


class DaskExecutor(Executor):
    """The runs of a grid as tasks of a Dask cluster, at `address` or started here (`local:N`)."""

    def __init__(self, address: str) -> None:
        super().__init__()
        self.address = address
        self.workers = _local_workers(address)
        if self.workers is None:
            _check_address(address)
        self.cluster: distributed.LocalCluster | None = None
        self.client: distributed.Client | None = None
        self.futures: dict[distributed.Future, list[RunSpec]] = {}

    def __enter__(self) -> DaskExecutor:
        try:
            if self.workers is not None:
                self.cluster = distributed.LocalCluster(
                    n_workers=self.workers,
                    processes=True,
                    threads_per_worker=1,
                    dashboard_address=":0",
                    silence_logs=logging.ERROR,
                )
            target = self.cluster if self.cluster is not None else self.address
            self.client = distributed.Client(target, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except Exception as error:
            self.__exit__(type(error), error, None)
            reason = " ".join(str(error).split()) or type(error).__name__
            if self.workers is not None:
                problem = "could not start a local Dask cluster"
            else:
                problem = f"no Dask scheduler answered within {CONNECT_TIMEOUT_S} s"
            raise SlambenchError(f"--scheduler {self.address}: {problem} ({reason})") from None
        return self

    def submit(self, pending: list[RunSpec]) -> None:
        super().submit(pending)
        if not pending:
            return
        threads = max(1, sum(self.client.nthreads().values()))
        plugins = import_plugins()
        for batch in batches(pending, threads, MAX_BATCH):
            self.futures[self.client.submit(run_batch, plugins, batch, pure=False)] = batch

    def completed(self) -> Iterator[tuple[RunSpec, Executed]]:
        for future in distributed.as_completed(list(self.futures), loop=self.client.loop):
            batch = self.futures.pop(future)
            if future.status == "lost":
                # It finished on a worker that died before this process fetched the result: the scheduler
                # computes it again, since this client still holds it; wait for that.
                with contextlib.suppress(Exception):
                    future.result()
            if future.status != "finished":  # its worker died allowed-failures times (KilledWorker), or cancelled
                error = future.exception() if future.status == "error" else None
                self.lost.extend(batch)
                self.lost_reason = f"{type(error).__name__}: {error}" if error else f"task {future.status}"
                continue
            results = future.result()
            future.release()  # the cluster may forget it: this process has the bytes
            yield from zip(batch, results, strict=True)

    def __exit__(self, *exc_info: Any) -> None:
        if self.client is not None:
            with contextlib.suppress(Exception):
                self.client.cancel(list(self.futures), force=True)
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None


def run_batch(plugins: list[str], specs: list[RunSpec]) -> list[Executed]:
    """The task, on a worker: the plugins imported (once per worker process), then each run executed."""
    for name in plugins:
        try:
            importlib.import_module(name)
        except Exception as error:  # every run of the batch fails, with the reason, as data
            message = f"cannot import plugin module {name!r} on a Dask worker: {type(error).__name__}: {error}"
            return [failed_run(spec, message) for spec in specs]
    return execute_batch(specs)


def _check_address(address: str) -> None:
    """Refuse what is not an address (a Client made of it would hang on closing, in its finaliser)."""
    try:
        distributed.comm.get_address_host_port(address)
    except (ValueError, TypeError) as error:
        reason = " ".join(str(error).split())
        raise SlambenchError(
            f"--scheduler {address}: not a Dask scheduler address such as tcp://host:8786, or local:N ({reason})"
        ) from None


def _local_workers(address: str) -> int | None:
    """N of `local:N` (at least 1), None for another address."""
    if not address.startswith(LOCAL_PREFIX):
        return None
    count = address[len(LOCAL_PREFIX) :]
    if not count.isdigit() or int(count) < 1:
        raise SlambenchError(f"--scheduler {address}: local:N needs a number of worker processes N >= 1")
    return int(count)
