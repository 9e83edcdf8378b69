"""Where chunks run: any concurrent.futures.Executor (serial by default, a local process pool,
or a Dask cluster's executor), and which chunk failures are worth a retry."""

from __future__ import annotations

import ast
import concurrent.futures as cf
import multiprocessing as mp
import os
import select
import sys
import threading
import time
from pathlib import Path

from ..base.errors import LibraryError, ParameterError, SimulationDiverged


class SerialExecutor(cf.Executor):
    """Runs each task at submit, in this process (the default executor)."""

    def submit(self, fn, /, *args, **kwargs):
        """Run ``fn(*args, **kwargs)`` now: a done Future holding its result or exception."""
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future, like any executor
            f.set_exception(exc)
        return f


def _is_main_guard(node: ast.AST) -> bool:
    """``if __name__ == "__main__":`` (either order of the comparison)."""
    if not (isinstance(node, ast.If) and isinstance(node.test, ast.Compare)
            and len(node.test.ops) == 1 and isinstance(node.test.ops[0], ast.Eq)):
        return False
    sides = [node.test.left, *node.test.comparators]
    return (any(isinstance(x, ast.Name) and x.id == "__name__" for x in sides)
            and any(isinstance(x, ast.Constant) and x.value == "__main__" for x in sides))


def unguarded_main_line() -> tuple[str, int] | None:
    """(script, line) when the current call comes from the top level of the ``__main__``
    script outside an ``if __name__ == "__main__":`` block, else None (a guarded call, an
    interactive session, a notebook, a call from an imported module).

    Such a script cannot start worker processes: with the forkserver start method each worker
    imports the main script again (as ``__mp_main__``), so its top level would start the
    sweep again in every worker, which multiprocessing refuses: the workers die and the pool
    reports only ``BrokenProcessPool``."""
    path = getattr(sys.modules.get("__main__"), "__file__", None)
    if not path:
        return None
    frame = sys._getframe(1)
    while frame is not None:
        if (frame.f_code.co_name == "<module>" and frame.f_globals.get("__name__") == "__main__"
                and frame.f_code.co_filename == path):
            break
        frame = frame.f_back
    if frame is None:
        return None
    line = frame.f_lineno
    try:
        tree = ast.parse(Path(path).read_text())
    except (OSError, SyntaxError, ValueError):
        return None  # cannot tell: let multiprocessing decide
    for node in ast.walk(tree):
        if _is_main_guard(node) and node.body[0].lineno <= line <= node.end_lineno:
            return None
    return path, line


def check_main_guard(workers: int) -> None:
    """Refuse, before any process starts, a local pool asked for from an unguarded script
    (:func:`unguarded_main_line`), with one error that says what to add."""
    where = unguarded_main_line()
    if where is not None:
        raise ParameterError(
            "workers", workers,
            f"1, or the call under `if __name__ == \"__main__\":` in {where[0]} (line "
            f"{where[1]} runs at import: each worker process (forkserver start method) imports "
            f"the script again and would start the sweep again; see docs/batch.md)")


def local_executor(workers: int | None) -> tuple[cf.Executor, cf.Executor | None]:
    """(executor, the pool to shut down or None): a ProcessPoolExecutor for ``workers`` > 1,
    else serial in this process. A pool asked for from the top level of an unguarded script
    is refused (:func:`check_main_guard`)."""
    if workers is not None and workers > 1:
        check_main_guard(workers)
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
