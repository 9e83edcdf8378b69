"""Where chunks run: any concurrent.futures.Executor (serial by default, a local process pool,
or a Dask cluster's executor), and which chunk failures are worth a retry."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp

from ..errors import LibraryError, ParameterError, SimulationDiverged


class SerialExecutor(cf.Executor):
    """Runs each task at submit, in this process (the default executor)."""

    def submit(self, fn, /, *args, **kwargs):
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future, like any executor
            f.set_exception(exc)
        return f


def local_executor(workers: int | None) -> tuple[cf.Executor, cf.Executor | None]:
    """(executor, the pool to shut down or None): a ProcessPoolExecutor for ``workers`` > 1,
    else serial in this process."""
    if workers is not None and workers > 1:
        # forkserver: workers start clean (no fork of this process's threads: BLAS, a
        # Dask client, ...) and open the library themselves
        pool = cf.ProcessPoolExecutor(max_workers=workers,
                                      mp_context=mp.get_context("forkserver"))
        return pool, pool
    return SerialExecutor(), None


def retryable(exc: BaseException) -> bool:
    """A chunk failure worth resubmitting: not an interrupt, a cancel or our own error."""
    return (isinstance(exc, Exception) and not isinstance(exc, cf.CancelledError)
            and not isinstance(exc, (ParameterError, LibraryError, SimulationDiverged)))
