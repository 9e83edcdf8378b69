"""ns per RK4 step of the compiled closed loop, against baselines in the same run.

20,000 RK4 steps (2 s at dt = 1e-4) of the paper's pole-placement loop with limited actuators
and the LESO running (9 states), from z0 = 5 cm with ideal actuators so that it stays bounded.

    .venv/bin/python benchmarks/bench_step.py [--repeat N] [--json FILE]

Compares: the compiled C loop (one call, whole trajectory returned); the same RK4 in pure
Python floats (hssv_casadi.reference_python); the CasADi virtual machine called once per step;
scipy's solve_ivp (RK45, rtol 1e-6) over the same horizon on the pure-Python right-hand side.
Only ratios within one run mean anything: this machine is shared and varies 10-15 %.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

import hssv_casadi as hc
from hssv_casadi.functions import build
from hssv_casadi.reference_python import PythonClosedLoop
from hssv_casadi.scenarios import pole_placement_gain

N_STEPS = 20_000
DT = 1e-4


def timeit(fn, repeat: int) -> tuple[float, float]:
    """(best, median) seconds of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times), statistics.median(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--json", help="also write the table as JSON here")
    args = ap.parse_args(argv)

    model = hc.load_compiled()
    params = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    p = params.to_vector()
    x0 = np.zeros(model.nx)
    x0[0] = 0.05
    bound = np.full(model.nx, 1e9)
    rows = {}

    best, med = timeit(lambda: model.run_raw(x0, p, t0=0.0, dt=DT, n_steps=N_STEPS,
                                             record_every=1, bound=bound), args.repeat)
    rows["compiled C loop, 20,000 steps in one call"] = (best, med, N_STEPS)

    py = PythonClosedLoop(params)
    n_py = 2_000
    best, med = timeit(lambda: py.rk4(list(x0), 0.0, DT, n_py), max(3, args.repeat // 7))
    rows["RK4 in pure Python floats"] = (best, med, n_py)

    step = build()["hssv_step"]
    n_vm = 2_000

    def vm_loop():
        x = x0
        for k in range(n_vm):
            x = step(x, k * DT, DT, p)[0]
    best, med = timeit(vm_loop, max(3, args.repeat // 7))
    rows["CasADi VM hssv_step, called per step"] = (best, med, n_vm)

    def ivp():
        return solve_ivp(lambda t, x: py.rhs(x, t), (0.0, N_STEPS * DT), x0, method="RK45",
                         rtol=1e-6)
    best, med = timeit(ivp, max(3, args.repeat // 7))
    rows["solve_ivp RK45 rtol 1e-6, same 2 s (per fixed step of 1e-4)"] = (best, med, N_STEPS)

    ref = rows["compiled C loop, 20,000 steps in one call"][0] / N_STEPS
    table = []
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}; Python {sys.version.split()[0]}")
    print(f"{'approach':62s} {'ns/step best':>13s} {'median':>9s} {'x compiled':>11s}")
    for name, (best, med, n) in rows.items():
        ns_best, ns_med = best / n * 1e9, med / n * 1e9
        ratio = (best / n) / ref
        table.append({"approach": name, "ns_per_step_best": ns_best,
                      "ns_per_step_median": ns_med, "slowdown_vs_compiled": ratio})
        print(f"{name:62s} {ns_best:13.1f} {ns_med:9.1f} {ratio:11.1f}")
    if args.json:
        from hssv_casadi.io import atomic_write_json

        atomic_write_json(args.json, table)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
