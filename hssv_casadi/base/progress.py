"""Progress that a log can see: long work (``make reproduce``, the studies) says each stage as
it starts and ends, with the elapsed time and an estimate of what is left. On a terminal a tqdm
bar; otherwise (a log, CI, ``make reproduce > log``) one plain line a stage on stderr, flushed.
Solver warnings that a later numpy check makes harmless are counted here and said once, in
words, by :func:`solver_note_lines`."""

from __future__ import annotations

import sys
import time
import warnings
from contextlib import contextmanager

from tqdm import tqdm

#: Warnings of the conic solvers that the project re-checks in numpy: message -> count.
_SOLVER_NOTES: dict[str, int] = {}


def _fmt(seconds: float) -> str:
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:.1f} min"


class Stages:
    """Report ``total`` stages of ``what`` as they run.

    Parameters
    ----------
    what : str
        The work's name, the prefix of every line ("reproduce").
    total : int
        The number of stages.
    show : bool or None
        True: report; False: silent; None: report (a bar on a terminal, lines otherwise).
    stream : file, optional
        Where to write (default stderr).
    """

    def __init__(self, what: str, total: int, show: bool | None = True, stream=None):
        self.what, self.total = what, int(total)
        self.stream = stream or sys.stderr
        self.show = show is not False
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.t0 = time.perf_counter()
        self.done = 0
        self._bar = tqdm(total=self.total, unit="stage", file=self.stream,
                         disable=not (self.show and self.tty))
        self._t_stage = self.t0

    def start(self, name: str) -> None:
        """Stage ``name`` begins."""
        self._t_stage = time.perf_counter()
        self._bar.set_description(f"{self.what}: {name}")
        if self.show and not self.tty:
            print(f"{self.what}: {name} [{self.done + 1}/{self.total}] ...", file=self.stream,
                  flush=True)

    def end(self, name: str) -> None:
        """Stage ``name`` ends: the line says its time, the elapsed time and an estimate of
        what is left (the mean stage time so far, times the stages left)."""
        now = time.perf_counter()
        self.done += 1
        self._bar.update()
        if self.show and not self.tty:
            elapsed = now - self.t0
            left = elapsed / self.done * (self.total - self.done)
            tail = f", about {_fmt(left)} left" if self.done < self.total else ""
            print(f"{self.what}: {name} done in {_fmt(now - self._t_stage)} [{self.done}/"
                  f"{self.total}, elapsed {_fmt(elapsed)}{tail}]", file=self.stream, flush=True)

    def close(self) -> None:
        """The work is over."""
        self._bar.close()


@contextmanager
def solver_warnings_rechecked(what: str):
    """Catch the conic solver's "Solution may be inaccurate" warnings inside the block: the
    caller re-checks the solution in numpy and accepts it only if it holds, so the warning is
    counted (:func:`solver_note_lines`) instead of printed. Other warnings pass through."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    for w in caught:
        if "Solution may be inaccurate" in str(w.message):
            _SOLVER_NOTES[what] = _SOLVER_NOTES.get(what, 0) + 1
        else:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)


def solver_note_lines(reset: bool = True) -> list[str]:
    """One line per kind of re-checked solver warning since the last call, in words."""
    out = [f"{n} {what} solve{'s' if n > 1 else ''} ended 'inaccurate' (the solver's own "
           f"tolerance); each solution was re-checked in numpy and kept only where its "
           f"conditions hold" for what, n in sorted(_SOLVER_NOTES.items())]
    if reset:
        _SOLVER_NOTES.clear()
    return out


__all__ = ["Stages", "solver_warnings_rechecked", "solver_note_lines"]
