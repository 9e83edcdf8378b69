"""Work-precision: error against a tight reference versus wall time (docs/envelope.md §4).

Methods: the compiled fixed-step RK4 loop at several dt, plain and switch-located
(``locate_switches``, docs/envelope.md §4); scipy's solve_ivp RK45, DOP853 and
LSODA at several tolerances on the pure-Python right-hand side (reference_python, the
fastest right-hand side scipy can call); CasADi's own integrators (cvodes, idas) on the
closed-loop graph. Cases (hssv_casadi.work_precision.cases): the paper's pole-placement
scenario with ideal servos (z0 = 5 cm, 2 s, no planing contact; with limited servos it
diverges), the same started in planing contact (w0 = 2.2 m/s: the planing corner is crossed),
and the LADRC-depth design with limited servos under the pulse disturbance; then the planing
case with the cavity memory (a delay equation: scipy by the method of steps; the compiled
memory loop plain and switch-located, ``locate_switches`` with ``cavity_memory``). The error
is the largest |z - z_ref| over the 201 samples of [0, 2] s, relative to max |z_ref|; the
reference is DOP853 at rtol 1e-13 (its own distance from the compiled RK4 at dt = 1e-6 is
printed), with the memory DOP853 at rtol 1e-12 by the method of steps (its distance from the
located memory loop at dt = 3.9e-6 is printed).

For each accuracy 1e-3 .. 1e-9 the table gives the fastest setting of each family that
reaches it (a setting's time counts only if its error is at most the accuracy) and the ratio
of the best scipy time to the compiled loop's.

    python benchmarks/bench_work_precision.py [--quick] [--memory-only] [--json FILE]
"""

from __future__ import annotations

import argparse
import math

import hssv_casadi as hc
from hssv_casadi.base.files import atomic_write_json
from hssv_casadi.reproduction.work_precision import (ACCURACIES, MAX_RUN_S, RK4_DTS, TOLS,
                                                     casadi_integrator, cases, compiled_memory,
                                                     compiled_rk4, front, memory_case, reference,
                                                     rel_err, scipy_memory_run, scipy_run)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer settings, one repeat")
    ap.add_argument("--memory-only", action="store_true",
                    help="only the case with the cavity memory")
    ap.add_argument("--json", help="write the measurements to this file")
    ap.add_argument("--smoke", action="store_true", help="a tiny size, every row once, targets unchecked (the test suite runs this)")
    args = ap.parse_args(argv)
    model = hc.load_compiled()
    repeat = 1 if args.quick or args.smoke else 3
    dts = RK4_DTS[::2] if args.quick else RK4_DTS
    tols = TOLS[::2] if args.quick else TOLS
    if args.smoke:
        dts, tols = [d for d in RK4_DTS if d <= 1e-3][:1], TOLS[:2]
    result = {}
    all_cases = {} if args.memory_only else cases()
    if args.smoke:
        all_cases = dict(list(all_cases.items())[:1])
    for name, (params, x0) in all_cases.items():
        zref = reference(params, x0)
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
    # the cavity's memory: a delay equation; scipy by the method of steps (segments of one
    # delay, history from the dense output), the reference DOP853 at rtol 1e-12 that way
    params, x0 = memory_case()
    _, zref = scipy_memory_run(params, x0, "DOP853", 1e-12, 1)
    _, zfine = compiled_memory(model, params, x0, 3.90625e-6, 1, located=True)
    rows = {"compiled RK4 memory": [], "compiled RK4 memory located": [], "scipy RK45": [],
            "scipy DOP853": [], "scipy LSODA": []}
    for dt in [d for d in dts if d <= 1e-3]:
        t, z = compiled_memory(model, params, x0, dt, repeat)
        rows["compiled RK4 memory"].append({"setting": dt, "err": rel_err(z, zref), "time": t})
        t, z = compiled_memory(model, params, x0, dt, repeat, located=True)
        rows["compiled RK4 memory located"].append({"setting": dt, "err": rel_err(z, zref),
                                                    "time": t})
    for m in ("RK45", "DOP853", "LSODA"):
        for tol in tols[:-1]:
            t, z = scipy_memory_run(params, x0, m, tol, repeat)
            rows[f"scipy {m}"].append({"setting": tol, "err": None if z is None
                                       else rel_err(z, zref), "time": t})
            if t > MAX_RUN_S:
                break
    fronts = {k: front([(r["err"], r["time"]) for r in v]) for k, v in rows.items()}
    print("\n== pp in planing with the cavity memory (method-of-steps reference, DOP853 1e-12)"
          f": vs the located memory loop at dt = 3.9e-6: {rel_err(zfine, zref):.2e}")
    for k, v in rows.items():
        print(f"  {k:27s} " + "  ".join(
            f"{r['setting']:.3g}:{'-' if r['err'] is None else format(r['err'], '.1e')}"
            f"/{r['time'] * 1e3:.2f}ms" for r in v))
    print("  accuracy   compiled [ms]   best scipy [ms]   ratio")
    ratios = {}
    for a in ACCURACIES:
        cs = [fronts[k][a] for k in ("compiled RK4 memory", "compiled RK4 memory located")
              if fronts[k][a]]
        c = min(cs) if cs else None
        sc = [fronts[k][a] for k in rows if k.startswith("scipy") and fronts[k][a]]
        ratios[a] = min(sc) / c if (c and sc) else None
        print(f"  {a:8.0e}   {'-' if c is None else format(c * 1e3, '10.3f')}   "
              f"{'-' if not sc else format(min(sc) * 1e3, '12.2f')}   "
              f"{'-' if ratios[a] is None else format(ratios[a], '7.0f')}")
    result["pp in planing, cavity memory"] = {"reference_vs_located_3.9e-6": rel_err(zfine, zref),
                                              "rows": rows, "fronts": fronts,
                                              "ratio_best_scipy_over_compiled": ratios}
    if args.json:
        atomic_write_json(args.json, {k: {**v, "fronts": {n: {str(a): t for a, t in f.items()}
                                                          for n, f in v["fronts"].items()},
                                          "ratio_best_scipy_over_compiled": {
                                              str(a): r for a, r in
                                              v["ratio_best_scipy_over_compiled"].items()}}
                                      for k, v in result.items()})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
