"""Ctrl-C for a long C call: the call runs in a helper thread while the main thread waits, and
a KeyboardInterrupt sets the library's stop flag, which the C loop polls every few thousand
steps (docs/reliability.md). Shared by the batch engine (``hssv_batch_stop``) and the
single-run profile, memory and located loops (``hssv_run_stop``)."""

from __future__ import annotations

import ctypes
import threading
from typing import Callable

_LOCKS: dict[tuple[int, str], threading.Lock] = {}
_LOCKS_GUARD = threading.Lock()


def _lock_for(lib: ctypes.CDLL, flag: str) -> threading.Lock:
    with _LOCKS_GUARD:
        return _LOCKS.setdefault((id(lib), flag), threading.Lock())


def call_interruptible(lib: ctypes.CDLL, flag: str, call: Callable[[], int]) -> int:
    """``call()`` (one C call into ``lib``), stoppable by Ctrl-C within a bounded time.

    In the main thread, ``call`` runs in a helper thread while this one waits, so that a
    KeyboardInterrupt is seen at once: it sets ``lib``'s int ``flag``, waits for the C loop
    to see it and return, clears it and re-raises (the stopped call's outputs are the
    caller's to discard). One interruptible call a flag at a time. Elsewhere (a worker
    thread, where no signal arrives) it is a plain call. Returns ``call()``'s int; an
    exception of ``call()`` is raised in the calling thread.
    """
    if threading.current_thread() is not threading.main_thread():
        return int(call())
    stop = ctypes.c_int.in_dll(lib, flag)
    out: list[int] = []
    failed: list[BaseException] = []

    def run() -> None:
        try:
            out.append(int(call()))
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread below
            failed.append(e)

    worker = threading.Thread(target=run, name=flag, daemon=True)
    with _lock_for(lib, flag):
        stop.value = 0
        worker.start()
        try:
            while worker.is_alive():
                worker.join(0.05)
        except KeyboardInterrupt:
            stop.value = 1
            worker.join()
            stop.value = 0
            raise
    if failed:  # e.g. a ctypes ArgumentError: raised here, as a plain call would
        raise failed[0]
    return out[0] if out else -2
