"""What both benchmarks need to time on a shared machine: the clock, who else is busy, and
round-robin timing with ratios taken round by round.

The host's speed drifts (the calibration read 1.7-3.1 GHz within one day here), so rows that
are compared run in turn, round after round, and a ratio is the median of the round-by-round
ratios, given with their range.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

CALIBRATE_C = r"""
#include <stdio.h>
#include <time.h>
int main(void) {
    struct timespec a, b;
    unsigned long x = 0, n = 500000000UL;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &a);
    __asm__ volatile("1: add %2, %0\n\t add %2, %0\n\t add %2, %0\n\t add %2, %0\n\t"
                     "dec %1\n\t jnz 1b" : "+r"(x), "+r"(n) : "r"(3UL) : "cc");
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &b);
    double s = (b.tv_sec - a.tv_sec) + 1e-9 * (b.tv_nsec - a.tv_nsec);
    printf("%.4f\n", 2.0e9 / s / 1e9 + 0.0 * (double)(x & 1));
    return 0;
}
"""


def clock_ghz() -> float | None:
    """Effective clock from 2e9 dependent adds (one a cycle) on thread CPU time, best of 3;
    None without gcc."""
    with tempfile.TemporaryDirectory() as d:
        src, exe = Path(d) / "cal.c", Path(d) / "cal"
        src.write_text(CALIBRATE_C)
        try:
            subprocess.run(["gcc", "-O1", str(src), "-o", str(exe)], check=True,
                           capture_output=True)
            return max(float(subprocess.run([str(exe)], capture_output=True, text=True,
                                            check=True).stdout) for _ in range(3))
        except (OSError, subprocess.CalledProcessError, ValueError):
            return None


def busy_processes() -> list[str]:
    """Other processes using CPU now (from ps), to say what else was running."""
    try:
        out = subprocess.run(["ps", "-eo", "pcpu,pid,comm", "--sort=-pcpu"], capture_output=True,
                             text=True, check=True).stdout.splitlines()[1:8]
    except (OSError, subprocess.CalledProcessError):
        return []
    me = os.getpid()
    return [line.strip() for line in out if float(line.split()[0]) > 5.0
            and int(line.split()[1]) != me]


def interleaved(fns: dict, rounds: int, calls: dict | None = None) -> dict:
    """Wall seconds of each of ``fns`` per round: every round calls each in turn (``calls[name]``
    times, keeping the best; default once), so that the host's drift hits each alike."""
    walls: dict = {k: [] for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            best = None
            for _ in range((calls or {}).get(k, 1)):
                t = time.perf_counter()
                fn()
                dt = time.perf_counter() - t
                best = dt if best is None else min(best, dt)
            walls[k].append(best)
    return walls


def ratios(num: list[float], den: list[float]) -> list[float]:
    """Round-by-round ratios num/den, sorted (median: ``statistics.median``)."""
    return sorted(a / b for a, b in zip(num, den))


def speedup(base: list[float], other: list[float]) -> str:
    """Speed-up of ``other`` over ``base``: median of the round ratios, and their range."""
    r = ratios(base, other)
    return f"{statistics.median(r):.2f}x (rounds {r[0]:.2f}-{r[-1]:.2f}x)"


def overhead(base: list[float], other: list[float]) -> str:
    """Extra wall time of ``other`` over ``base``: median of the round ratios, and their
    range."""
    r = [100 * (x - 1) for x in ratios(other, base)]
    return f"{statistics.median(r):+.1f} % (rounds {r[0]:+.1f} to {r[-1]:+.1f} %)"
