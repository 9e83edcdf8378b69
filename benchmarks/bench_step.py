"""ns per RK4 step of the compiled closed loop, against baselines in the same run.

20,000 RK4 steps (2 s at dt = 1e-4) of the paper's pole-placement loop with limited actuators
and the LESO running (9 states), from z0 = 5 cm with ideal actuators so that it stays bounded.

    .venv/bin/python benchmarks/bench_step.py [--repeat N] [--json FILE]

Compares: the compiled C loop (one call, whole trajectory returned); the same RK4 in pure
Python floats (hssv_casadi.model.reference_python); the CasADi virtual machine called once per step;
scipy's solve_ivp (RK45, rtol 1e-6) over the same horizon on the pure-Python right-hand side.
Only ratios within one run mean anything: this machine is shared and varies 10-15 %.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys

import numpy as np
from scipy.integrate import solve_ivp

import hssv_casadi as hc
from hssv_casadi.model.functions import build
from hssv_casadi.model.reference_python import PythonClosedLoop
from hssv_casadi.control.controllers import pole_placement_gain
from timing import clock_ghz, interleaved, ratios

N_STEPS = 20_000
DT = 1e-4


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=9, help="rounds (every approach once a "
                    "round, the compiled loop best of 5)")
    ap.add_argument("--json", help="also write the table as JSON here")
    ap.add_argument("--smoke", action="store_true", help="a tiny size, every row once, targets unchecked (the test suite runs this)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.repeat = 1

    model = hc.load_compiled()
    params = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    p = params.to_vector()
    x0 = np.zeros(model.nx)
    x0[0] = 0.05
    bound = np.full(model.nx, 1e9)
    rows = {}

    py = PythonClosedLoop(params)
    step = build()["hssv_step"]
    cl_rhs = build()["hssv_cl_rhs"]
    zero_v = np.zeros(3)
    n_py, n_vm = 2_000, 2_000

    def vm_loop():
        x = x0
        for k in range(n_vm):
            x = step(x, k * DT, DT, p)[0]

    def ivp():
        return solve_ivp(lambda t, x: py.rhs(x, t), (0.0, N_STEPS * DT), x0, method="RK45",
                         rtol=1e-6)

    def ivp_vm():
        return solve_ivp(lambda t, x: np.array(cl_rhs(x, zero_v, t, p)[0]).ravel(),
                         (0.0, N_STEPS * DT), x0, method="RK45", rtol=1e-6)

    # name -> (callable, steps it covers, calls per round); the compiled loop takes 3-4 ms,
    # so each round keeps its best of 5 calls
    runs = {
        "compiled C loop, 20,000 steps in one call": (
            lambda: model.run_raw(x0, p, t0=0.0, dt=DT, n_steps=N_STEPS, record_every=1,
                                  bound=bound), N_STEPS, 5),
        "RK4 in pure Python floats": (lambda: py.rk4(list(x0), 0.0, DT, n_py), n_py, 1),
        "CasADi VM hssv_step, called per step": (vm_loop, n_vm, 1),
        "solve_ivp RK45 rtol 1e-6, pure-Python RHS (per 1e-4 of horizon)": (ivp, N_STEPS, 1),
        "solve_ivp RK45 rtol 1e-6, CasADi VM RHS (per 1e-4 of horizon)": (ivp_vm, N_STEPS, 1),
    }
    walls = interleaved({k: fn for k, (fn, _, _) in runs.items()}, args.repeat,
                        {k: calls for k, (_, _, calls) in runs.items()})
    per_step = {k: [w / runs[k][1] for w in v] for k, v in walls.items()}
    rows = {name: (min(v), statistics.median(v), v) for name, v in per_step.items()}

    comp = rows["compiled C loop, 20,000 steps in one call"]
    ref = comp[0]
    table = []
    ghz = clock_ghz()
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}; Python {sys.version.split()[0]}; clock "
          f"{ghz if ghz else float('nan'):.2f} GHz (calibrated); {args.repeat} rounds")
    if ghz:
        print(f"compiled: {ref * 1e9 * ghz:.0f} cycles per step; at 3.6 GHz that is "
              f"{ref * 1e9 * ghz / 3.6:.0f} ns")
    print(f"{'approach':62s} {'ns/step best':>13s} {'median':>9s} {'x compiled':>11s} "
          f"{'rounds':>13s}")
    for name, (best, med, v) in rows.items():
        r = ratios(v, comp[2])
        ratio = statistics.median(r)
        table.append({"approach": name, "ns_per_step_best": best * 1e9,
                      "ns_per_step_median": med * 1e9, "slowdown_vs_compiled": ratio,
                      "slowdown_rounds_min": r[0], "slowdown_rounds_max": r[-1]})
        print(f"{name:62s} {best * 1e9:13.1f} {med * 1e9:9.1f} {ratio:11.1f} "
              f"{r[0]:6.1f}-{r[-1]:<6.1f}")
    # The targets on this machine: ns on the best round, ratios the median of rounds
    by = {row["approach"]: row for row in table}
    checks = [
        ("compiled <= 150 ns per step", ref * 1e9 <= 150.0),
        ("compiled <= 150 ns per step at the 3.6 GHz of PERFORMANCE.md (from cycles)",
         bool(ghz) and ref * 1e9 * ghz / 3.6 <= 150.0),
        (">= 100x faster than pure Python", by["RK4 in pure Python floats"]
         ["slowdown_vs_compiled"] >= 100),
        (">= 20x faster than solve_ivp (pure-Python RHS)",
         by["solve_ivp RK45 rtol 1e-6, pure-Python RHS (per 1e-4 of horizon)"]
         ["slowdown_vs_compiled"] >= 20),
        (">= 20x faster than solve_ivp (CasADi VM RHS)",
         by["solve_ivp RK45 rtol 1e-6, CasADi VM RHS (per 1e-4 of horizon)"]
         ["slowdown_vs_compiled"] >= 20),
    ]
    for name, ok in checks:
        print(f"target {name}: {'met' if ok else 'NOT met'}")
    if args.json:
        from hssv_casadi.base.files import atomic_write_json

        atomic_write_json(args.json, {"rows": table, "targets": dict(checks),
                                      "clock_ghz": ghz})
    return 0 if args.smoke or all(ok for _, ok in checks) else 1


if __name__ == "__main__":
    raise SystemExit(main())
