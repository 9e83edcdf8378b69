"""Where chunks run: any concurrent.futures.Executor (serial by default, a local process pool,
or a Dask cluster's executor), and which chunk failures are worth a retry."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
import select
import threading
import time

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
                                      mp_context=mp.get_context("forkserver"),
                                      initializer=_die_with_sweep, initargs=(os.getpid(),))
        return pool, pool
    return SerialExecutor(), None


def _die_with_sweep(sweep_pid: int) -> None:
    """In each local worker: end when the sweep's process ends, however it ends (a kill -9
    included), so that a stopped sweep leaves no worker behind. The workers are children of
    the forkserver, which itself lives as long as any worker does, so the watch is on the
    sweep's process: a daemon thread waits on its pidfd (Linux), else polls it."""
    def watch() -> None:
        try:
            fd = os.pidfd_open(sweep_pid)
        except (AttributeError, OSError):
            fd = None
        if fd is not None:
            select.select([fd], [], [])
        else:
            while True:
                time.sleep(0.5)
                try:
                    os.kill(sweep_pid, 0)
                except ProcessLookupError:
                    break
                except PermissionError:
                    pass
        os._exit(1)

    threading.Thread(target=watch, name="hssv-sweep-watch", daemon=True).start()


def shutdown_pool(pool: cf.Executor, kill: bool = False) -> None:
    """Shut down a local pool; with ``kill`` (an interrupted sweep) without waiting for its
    running chunks: pending ones are cancelled and the worker processes killed."""
    if not kill:
        pool.shutdown(wait=True)
        return
    # pid -> Process: ProcessPoolExecutor's own record (CPython; no public API before 3.14)
    processes = dict(getattr(pool, "_processes", None) or {})
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes.values():
        if proc.is_alive():
            proc.kill()
    for proc in processes.values():
        proc.join(timeout=5)


def retryable(exc: BaseException) -> bool:
    """A chunk failure worth resubmitting: not an interrupt, a cancel or our own error."""
    return (isinstance(exc, Exception) and not isinstance(exc, cf.CancelledError)
            and not isinstance(exc, (ParameterError, LibraryError, SimulationDiverged)))
