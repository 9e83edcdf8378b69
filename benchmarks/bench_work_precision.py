"""Work-precision: error against a tight reference versus wall time (docs/envelope.md §4).

Methods: the compiled fixed-step RK4 loop at several dt; scipy's solve_ivp RK45, DOP853 and
LSODA at several tolerances on the pure-Python right-hand side (reference_python, the
fastest right-hand side scipy can call); CasADi's own integrators (cvodes, idas) on the
closed-loop graph. Cases: the paper's scenario (pole placement, limited servos, z0 = 5 cm,
2 s, no planing contact) and the same loop with ideal servos started in planing contact
(w0 = 2.2 m/s: the |w| kink and the immersion's max are crossed). The error is the largest
|z - z_ref| over the 201 samples of [0, 2] s, relative to max |z_ref|; the reference is DOP853 at
rtol 1e-13 (its own distance from the compiled RK4 at dt = 1e-6 is printed).

For each accuracy 1e-3 .. 1e-9 the table gives the fastest setting of each family that
reaches it (a setting's time counts only if its error is at most the accuracy) and the ratio
of the best scipy time to the compiled loop's.

    python benchmarks/bench_work_precision.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import casadi as ca  # noqa: E402

import hssv_casadi as hc  # noqa: E402
from hssv_casadi.functions import build  # noqa: E402
from hssv_casadi.reference_python import PythonClosedLoop  # noqa: E402
from hssv_casadi.scenarios import pole_placement_gain  # noqa: E402

T_END = 2.0
SAMPLES = np.linspace(0.0, T_END, 201)
ACCURACIES = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
RK4_DTS = (2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5, 1.5625e-5, 7.8125e-6)
#: A method's tighter tolerances are skipped once one run takes longer than this [s].
MAX_RUN_S = 4.0
TOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)


def cases():
    """The paper's pole-placement scenario with ideal servos (its limited-servo run diverges at
    0.29 s, docs/model.md §9, so it has no accuracy to compare), the same started in planing
    contact, and the LADRC-depth design with limited servos under the pulse disturbance of
    Figures 16-18 (two jumps of the right-hand side, rate-limit corners)."""
    from hssv_casadi import controllers
    from hssv_casadi.scenarios import DISTURBANCE

    K = pole_placement_gain()
    x0 = np.zeros(9)
    x0[0] = 0.05
    xp = x0.copy()
    xp[1] = 2.2
    lad = controllers.ladrc()
    return {
        "paper pp (ideal servos, no planing)": (
            hc.Params(K=K, actuators=hc.Actuators(mode="ideal")), x0),
        "pp in planing (ideal, w0 = 2.2 m/s)": (
            hc.Params(K=K, actuators=hc.Actuators(mode="ideal")), xp),
        "ladrc-depth, limited, pulse disturbance": (
            lad.params(hc.Params(disturbance=DISTURBANCE)), x0),
    }


def best_time(fn, repeat: int) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def rel_err(z, zref) -> float:
    return float(np.max(np.abs(np.asarray(z) - zref)) / np.max(np.abs(zref)))


def compiled_rk4(model, params, x0, dt, repeat, located=False):
    p = params.to_vector()
    n = int(round(T_END / dt))
    every = int(round(0.01 / dt)) if dt <= 0.01 else 1
    bound = np.full(model.nx, 1e9)

    def go():
        if located:
            return model.run_raw_located(x0, p, t0=0.0, dt=dt, n_steps=n, record_every=every,
                                         bound=bound)[0]
        return model.run_raw(x0, p, t0=0.0, dt=dt, n_steps=n, record_every=every, bound=bound)

    t, raw = best_time(go, repeat)
    return t, raw.x[:, 0]


def scipy_run(params, x0, method, tol, repeat):
    py = PythonClosedLoop(params)

    def go():
        return solve_ivp(lambda t, x: py.rhs(x, t), (0.0, T_END), x0, method=method, rtol=tol,
                         atol=tol * 1e-2, t_eval=SAMPLES)

    t, sol = best_time(go, repeat)
    if not sol.success:
        return t, None
    return t, sol.y[0]


def casadi_integrator(params, x0, plugin, tol, repeat):
    f = build()["hssv_cl_rhs"]
    x = ca.SX.sym("x", 9)
    t = ca.SX.sym("t")
    xdot = f(x, ca.DM.zeros(3), t, params.to_vector())[0]
    dae = {"x": x, "t": t, "ode": xdot} if plugin == "cvodes" else \
        {"x": x, "t": t, "ode": xdot}
    opts = {"abstol": tol * 1e-2, "reltol": tol, "max_num_steps": 1000000}
    F = ca.integrator("F", plugin, dae, 0.0, list(SAMPLES[1:]), opts)

    def go():
        return F(x0=x0)

    tt, out = best_time(go, repeat)
    xf = np.array(out["xf"])
    return tt, np.concatenate([[x0[0]], xf[0]])


def front(points):
    """[(err, time)] -> for each accuracy, the least time with err <= accuracy (or None)."""
    out = {}
    for a in ACCURACIES:
        ok = [t for e, t in points if e is not None and e <= a]
        out[a] = min(ok) if ok else None
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer settings, one repeat")
    ap.add_argument("--json", help="write the measurements to this file")
    args = ap.parse_args(argv)
    model = hc.load_compiled()
    repeat = 1 if args.quick else 3
    dts = RK4_DTS[::2] if args.quick else RK4_DTS
    tols = TOLS[::2] if args.quick else TOLS
    result = {}
    for name, (params, x0) in cases().items():
        py = PythonClosedLoop(params)
        ref = solve_ivp(lambda t, x: py.rhs(x, t), (0.0, T_END), x0, method="DOP853",
                        rtol=1e-13, atol=1e-15, t_eval=SAMPLES)
        zref = ref.y[0]
        _, zfine = compiled_rk4(model, params, x0, 1e-6, 1)
        rows = {"compiled RK4": [], "compiled RK4 located": [], "scipy RK45": [], "scipy DOP853": [], "scipy LSODA": [],
                "casadi cvodes": [], "casadi idas": []}
        for dt in dts:
            t, z = compiled_rk4(model, params, x0, dt, repeat)
            rows["compiled RK4"].append({"setting": dt, "err": rel_err(z, zref), "time": t})
            t, z = compiled_rk4(model, params, x0, dt, repeat, located=True)
            rows["compiled RK4 located"].append({"setting": dt, "err": rel_err(z, zref),
                                                 "time": t})
        for m in ("RK45", "DOP853", "LSODA"):
            for tol in tols:
                t, z = scipy_run(params, x0, m, tol, repeat)
                rows[f"scipy {m}"].append({"setting": tol, "err": None if z is None
                                           else rel_err(z, zref), "time": t})
                if t > MAX_RUN_S:  # tighter tolerances only cost more
                    break
        for plugin in ("cvodes", "idas"):
            for tol in tols:
                try:
                    t, z = casadi_integrator(params, x0, plugin, tol, repeat)
                    e = rel_err(z, zref)
                except RuntimeError:
                    t, e = math.nan, None
                rows[f"casadi {plugin}"].append({"setting": tol, "err": e, "time": t})
                if not t <= MAX_RUN_S:
                    break
        fronts = {k: front([(r["err"], r["time"]) for r in v]) for k, v in rows.items()}
        ratios = {}
        for a in ACCURACIES:
            cs = [fronts[k][a] for k in ("compiled RK4", "compiled RK4 located") if fronts[k][a]]
            c = min(cs) if cs else None
            s = [fronts[k][a] for k in rows if k.startswith("scipy") and fronts[k][a]]
            ratios[a] = (min(s) / c) if (c and s) else None
        result[name] = {"reference_vs_rk4_1e-6": rel_err(zfine, zref), "rows": rows,
                        "fronts": fronts, "ratio_best_scipy_over_compiled": ratios}
        print(f"\n== {name}: reference (DOP853 rtol 1e-13) vs compiled RK4 dt = 1e-6: "
              f"{rel_err(zfine, zref):.2e}")
        for k, v in rows.items():
            print(f"  {k:15s} " + "  ".join(
                f"{r['setting']:.3g}:{'-' if r['err'] is None else format(r['err'], '.1e')}"
                f"/{r['time'] * 1e3:.2f}ms" for r in v))
        print("  accuracy   compiled [ms]   best scipy [ms]   ratio   best casadi [ms]")
        for a in ACCURACIES:
            cs = [fronts[k][a] for k in ("compiled RK4", "compiled RK4 located") if fronts[k][a]]
            c = min(cs) if cs else None
            s = [fronts[k][a] for k in rows if k.startswith("scipy") and fronts[k][a]]
            cz = [fronts[k][a] for k in rows if k.startswith("casadi") and fronts[k][a]]
            print(f"  {a:8.0e}   {'-' if c is None else format(c * 1e3, '10.3f')}   "
                  f"{'-' if not s else format(min(s) * 1e3, '12.2f')}   "
                  f"{'-' if ratios[a] is None else format(ratios[a], '7.0f')}   "
                  f"{'-' if not cz else format(min(cz) * 1e3, '12.2f')}")
    if args.json:
        from hssv_casadi.io import atomic_write_json

        atomic_write_json(args.json, {k: {**v, "fronts": {n: {str(a): t for a, t in f.items()}
                                                          for n, f in v["fronts"].items()},
                                          "ratio_best_scipy_over_compiled": {
                                              str(a): r for a, r in
                                              v["ratio_best_scipy_over_compiled"].items()}}
                                      for k, v in result.items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
