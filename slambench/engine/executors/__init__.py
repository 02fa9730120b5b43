"""Where a grid's runs execute: in this process, in a local process pool (the default), or on a Dask cluster.

The contract every executor keeps is on executors.base.Executor; executor_for picks one from the command line.
"""

from __future__ import annotations

from slambench.engine.executors.base import Executor, InProcess
from slambench.errors import SlambenchError

__all__ = ["Executor", "InProcess", "executor_for"]


def executor_for(workers: int = 2, scheduler: str | None = None) -> Executor:
    """The executor of `slambench run --workers N` or `--scheduler ADDRESS|local:N`."""
    if scheduler is not None:
        try:
            from slambench.engine.executors.dask import DaskExecutor
        except ImportError as error:
            raise SlambenchError(
                f"--scheduler needs dask and distributed ({error.name or error} is not installed):"
                ' pip install "slambench[dask]"'
            ) from None
        return DaskExecutor(scheduler)
    if workers < 1:
        raise SlambenchError(f"--workers must be at least 1, not {workers}")
    if workers == 1:
        return InProcess()
    from slambench.engine.executors.pool import LocalPool

    return LocalPool(workers)
