"""How fast the ``hssv`` command starts (issue "A CLI that starts at once", docs/architecture.md):
wall time of ``hssv --help`` and of ``hssv simulate`` (the default 2 s run, summary to stdout),
each against ``python -c pass`` (the interpreter's own start) in the same run, p50/p95/max over
repetitions, interleaved so that a change of the machine's load hits all three alike.

Targets: ``hssv --help`` at most 0.3 s above the interpreter (p50); ``hssv simulate`` of the
default run at most 1.5 s wall (p50). Name the load when quoting the numbers.

    .venv/bin/python benchmarks/bench_cli_start.py [--reps 9] [--smoke]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HELP_ABOVE_PYTHON_S = 0.3
SIMULATE_WALL_S = 1.5


def _pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]


def _wall(cmd: list[str]) -> float:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    t = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   cwd=ROOT, env=env)
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=9)
    ap.add_argument("--smoke", action="store_true",
                    help="each command once, targets unchecked (the test suite runs this)")
    a = ap.parse_args()
    reps = 1 if a.smoke else a.reps
    py = sys.executable
    cmds = {"python -c pass": [py, "-c", "pass"],
            "hssv --help": [py, "-m", "hssv_casadi", "--help"],
            "hssv simulate": [py, "-m", "hssv_casadi", "simulate"]}
    _wall(cmds["hssv simulate"])   # warm: the library's first load and the file cache
    times: dict[str, list[float]] = {k: [] for k in cmds}
    for _ in range(reps):
        for k, c in cmds.items():
            times[k].append(_wall(c))
    print(f"{'command':16s} {'p50 [s]':>8s} {'p95 [s]':>8s} {'max [s]':>8s}   ({reps} runs each, "
          f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f})")
    for k, v in times.items():
        print(f"{k:16s} {statistics.median(v):8.3f} {_pct(v, 0.95):8.3f} {max(v):8.3f}")
    base = statistics.median(times["python -c pass"])
    above = statistics.median(times["hssv --help"]) - base
    sim = statistics.median(times["hssv simulate"])
    print(f"hssv --help above the interpreter: {above:.3f} s (target <= {HELP_ABOVE_PYTHON_S} s)")
    print(f"hssv simulate, default 2 s run: {sim:.3f} s wall (target <= {SIMULATE_WALL_S} s); "
          f"{sim / base:.1f}x the interpreter's start")
    if a.smoke:
        return 0
    missed = [name for name, ok in (("--help", above <= HELP_ABOVE_PYTHON_S),
                                    ("simulate", sim <= SIMULATE_WALL_S)) if not ok]
    if missed:
        print("missed:", ", ".join(missed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
