"""The MPC in C against the Python-driven RTI (docs/mpc.md "The MPC in C").

Per solve, in the same run, the 5 cm offset scenario in closed loop (2 s, N = 20, Ts = 5 ms),
round after round (the host is shared):
- **C**: the flight MPC (generated/libhssv_mpc_flight.so) in its C closed loop, each
  ``hssv_mpc_step`` timed inside C (wall clock and the thread's CPU time); the cold first
  solve named apart;
- **Python**: the Python-driven RTI as ``hssv simulate --controller mpc`` flies it (PIQP, the
  compiled stage functions; ``Solve.seconds``, wall clock), and the Python RTI with qrqp in
  CasADi's VM (the C's reference, bit for bit), whose QP statistics give the active-set
  iterations of every solve (the C's are the same solves).

Targets: C p99 (warm) <= half the Python p50; the worst case bounded by the iteration cap:
the cold solve's CPU time (on a workspace already touched) over its iterations + 1
factorisations, times the cap + 1, twice (a QP not accepted is solved once more); every warm
solve's CPU time within it (how it compares with Ts is printed). Then the closed-loop runs a
second: the C loop on 1 and 2 threads against the Python loop (one process).

    .venv/bin/python benchmarks/bench_mpc_c.py [--rounds 3] [--runs 8] [--json FILE] [--smoke]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

import hssv_casadi as hc
from hssv_casadi.control.mpc import mpc_loop as L
from hssv_casadi.control.mpc.mpc_solvers import cpu_and_clock, timing_stats
from hssv_casadi.flight import mpc_c_loop as C, mpc_export as X
from hssv_casadi.reproduction import mpc_study as M
from timing import busy_processes, clock_ghz

X0 = (0.05, 0.0, 0.0, 0.0)


def qrqp_controller(plant):
    """The Python RTI with qrqp in the VM, recording each solve's active-set iterations."""
    ctl = L.make_controller(plant, L.MpcOptions(functions="symbolic"))
    solver = X.rti_solver(ctl.ocp, stage_jac=ctl.solver.graph["stage_jac"])
    qp = solver.graph["qp"]
    iters: list[int] = []

    def wrap(fn):
        def call(*a, **k):
            s = fn(*a, **k)
            iters.append(int(qp.stats(1)["iter_count"]))   # the step's call of the conic
            return s
        return call

    solver.solve, solver.solve_shifted = wrap(solver.solve), wrap(solver.solve_shifted)
    ctl.solver = solver
    return ctl, iters


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=8, help="closed loops for the runs/s rows")
    ap.add_argument("--t-final", type=float, default=2.0)
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("--smoke", action="store_true",
                    help="a tiny size, every row once, targets unchecked (the test suite runs this)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.rounds, args.runs, args.t_final = 1, 1, 0.02
    model = hc.load_compiled()
    lib = C.load_flight_mpc()
    plant = hc.Params()
    Ts = L.MpcOptions().period
    py_ctl = L.make_controller(plant, L.MpcOptions())
    c_wall, c_cpu, c_cold, c_cold_cpu, py, py_cold = [], [], [], [], [], []
    for _ in range(args.rounds):
        rc = C.simulate_mpc_c(plant, model=model, library=lib, x0=X0, t_final=args.t_final,
                              dt=1e-4)
        w, cpu = rc.extra["mpc_solve_seconds"], rc.extra["mpc_solve_cpu_seconds"]
        c_cold.append(w[0])
        c_cold_cpu.append(cpu[0])
        c_wall += list(w[1:])
        c_cpu += list(cpu[1:])
        rp = L.simulate_mpc(plant, model=model, x0=X0, t_final=args.t_final, controller=py_ctl)
        t = rp.extra["mpc_solve_seconds"]
        py_cold.append(t[0])
        py += list(t[1:])
    q_ctl, iters = qrqp_controller(plant)
    rq = L.simulate_mpc(plant, model=model, x0=X0, t_final=args.t_final, controller=q_ctl)
    same = bool(np.array_equal(rq.states, rc.states))
    it = np.array(iters[:len(rc.extra["mpc_solve_seconds"])])
    cs, ps = timing_stats(c_wall, Ts), timing_stats(py, Ts)
    # the worst case at the cap: the cold solve (the most iterations, cold_iters) repeated on a
    # workspace whose pages are touched (reset, then one solve from the same state), its CPU
    # time scaled to cap + 1 factorisations, twice (a QP not accepted is solved once more)
    ws = lib.new_workspace()
    y0 = np.array([*X0, *hc.Params().actuators.delta_max * np.zeros(2)])
    cold_cpu = []
    for _ in range(2 if args.smoke else 5):
        lib.step(ws, y0, 0.0, reset=True)
        cold_cpu.append(lib.last_cpu_s)
    cold_iters = int(it[0]) if it.size else 1
    worst_ms = 1e3 * float(np.median(cold_cpu)) * 2 * (X.QP_MAX_ITER + 1) / (cold_iters + 1)
    out = {"period_s": Ts, "rounds": args.rounds, "t_final_s": args.t_final,
           **cpu_and_clock(), "clock_ghz": None if args.smoke else clock_ghz(),
           "busy": busy_processes(),
           "c_warm_ms": {k: cs.get(k) for k in ("p50", "p95", "p99", "max")},
           "c_warm_cpu_ms": {k: timing_stats(c_cpu, Ts).get(k) for k in ("p50", "p99", "max")},
           "c_cold_ms": [1e3 * v for v in c_cold], "c_cold_cpu_ms": [1e3 * v for v in c_cold_cpu],
           "python_warm_ms": {k: ps.get(k) for k in ("p50", "p95", "p99", "max")},
           "python_cold_ms": [1e3 * v for v in py_cold],
           "qp_iterations": {"cold": int(it[0]) if it.size else None,
                             "warm_max": int(it[1:].max()) if it.size > 1 else None,
                             "warm_median": float(np.median(it[1:])) if it.size > 1 else None,
                             "cap": X.QP_MAX_ITER},
           "c_equals_python_qrqp": same,
           "worst_case_at_cap_cpu_ms": worst_ms,
           "cold_solve_touched_workspace_cpu_ms": 1e3 * float(np.median(cold_cpu)),
           "capped_solves": int(rc.extra["mpc"]["capped_solves"])}
    p99_ratio = cs["p99"] / ps["p50"]
    out["c_p99_over_python_p50"] = p99_ratio
    # closed-loop runs a second (the Monte Carlo's plants, the nominal-model MPC)
    plants = M.mc_samples(max(args.runs, 2))[:args.runs]
    rates = {}
    for th in (1, 2):
        t0 = time.perf_counter()
        C.run_many([dataclasses.replace(hc.Params(), vehicle=p.vehicle) for p in plants],
                   [X0] * len(plants), L.MpcOptions(model=hc.Params()), threads=th,
                   model=model, library=lib, t_final=args.t_final, dt=1e-4)
        rates[f"c_{th}_threads"] = len(plants) / (time.perf_counter() - t0)
    n_py = max(1, min(2, args.runs))
    assert M.VARIANTS["mpc"] == L.MpcOptions()
    t0 = time.perf_counter()
    for p in plants[:n_py]:   # the Monte Carlo's controller: MpcOptions() on Params()
        cp = dataclasses.replace(py_ctl, loop_params=dataclasses.replace(py_ctl.loop_params,
                                                                          vehicle=p.vehicle))
        L.simulate_mpc(p, model=model, controller=cp, x0=X0, t_final=args.t_final)
    rates["python_1_process"] = n_py / (time.perf_counter() - t0)
    out["runs_per_s"] = rates
    print(f"The MPC in C vs the Python-driven RTI, N = 20, Ts = {Ts * 1e3:g} ms, {args.rounds} "
          f"rounds x {len(rc.extra['mpc_solve_seconds'])} solves; CPU {out['cpu']}, "
          f"calibrated {out['clock_ghz']} GHz; busy: {out['busy'] or 'none'}")
    print(f"{'per solve [ms]':28s} {'p50':>7s} {'p95':>7s} {'p99':>7s} {'max':>7s}   cold")
    print(f"{'C (flight MPC, qrqp)':28s} {cs['p50']:7.3f} {cs['p95']:7.3f} {cs['p99']:7.3f} "
          f"{cs['max']:7.3f}   {1e3 * max(c_cold):.3f}")
    print(f"{'Python RTI (PIQP)':28s} {ps['p50']:7.3f} {ps['p95']:7.3f} {ps['p99']:7.3f} "
          f"{ps['max']:7.3f}   {1e3 * max(py_cold):.3f}")
    q = out["qp_iterations"]
    print(f"qrqp active-set iterations: cold {q['cold']}, warm median {q['warm_median']}, "
          f"warm max {q['warm_max']}, cap {q['cap']}; capped solves {out['capped_solves']}; "
          f"C == Python RTI with qrqp bit for bit: {same}")
    warm_cpu_max = 1e3 * max(c_cpu)
    out["c_warm_cpu_max_ms"] = warm_cpu_max
    print(f"C p99 / Python p50 = {p99_ratio:.3f} (target <= 0.5); worst case at the cap "
          f"(CPU, 2 x {X.QP_MAX_ITER} iterations) {worst_ms:.3f} ms = {worst_ms / (Ts * 1e3):.2f} "
          f"periods; largest warm solve (CPU) {warm_cpu_max:.3f} ms (target: within the "
          f"worst case)")
    print("closed loops a second: " + ", ".join(f"{k} {v:.2f}" for k, v in rates.items()))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    if args.smoke:
        return 0
    missed = [n for n, ok in (("C p99 <= Python p50 / 2", p99_ratio <= 0.5),
                              ("warm solves within the worst case at the cap",
                               warm_cpu_max <= worst_ms),
                              ("C == Python qrqp", same)) if not ok]
    if missed:
        print("MISSED: " + "; ".join(missed))
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
