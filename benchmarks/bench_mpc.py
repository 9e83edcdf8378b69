"""MPC solve times in the closed loop (docs/mpc.md): RTI (PIQP, OSQP, HPIPM; compiled and
symbolic stage functions), the full NLP (fatrop, IPOPT) and do-mpc on the same OCP.

Every approach flies the same scenario (the paper's 5 cm offset, 2 s, limited servos) over
the compiled plant, N = 20, Ts = 5 ms; approaches run in turn, round after round (the host is
shared). Per approach: p50 / p95 / p99 / max of the per-solve wall time over all rounds, the
deadline misses at Ts, the median of the round-by-round ratios of medians against RTI-PIQP,
and the accuracy: the largest |z| and |delta| difference of the closed-loop trajectory against
the IPOPT full solve's (the reference).

    .venv/bin/python benchmarks/bench_mpc.py [--rounds 3] [--horizon 20] [--json FILE]

do-mpc is a benchmark-only extra (``pip install -e '.[bench]'``); without it the row says so.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import hssv_casadi as hc
from hssv_casadi.control import mpc
from hssv_casadi.control.mpc import mpc_ocp as O
from hssv_casadi.control.mpc.mpc_loop import make_controller
from hssv_casadi.control.mpc.mpc_solvers import Solve, cpu_and_clock, timing_stats
from timing import busy_processes, clock_ghz

X0 = (0.05, 0.0, 0.0, 0.0)


class DoMpcSolver:
    """do-mpc (IPOPT inside) on the same OCP: the discrete model is our RK4 stage map, the
    same stage and terminal costs, input and servo-angle bounds, the rate rows as nonlinear
    constraints, the |w| bound as do-mpc's own soft constraint (its slack penalty)."""

    def __init__(self, ocp: O.OcpData) -> None:
        import casadi as ca
        import do_mpc

        F = O.stage_function(ocp.extra["substeps"])
        model = do_mpc.model.Model("discrete", "SX")
        x = model.set_variable("_x", "x", (O.NX, 1))
        v = model.set_variable("_u", "v", (O.NV, 1))
        model.set_rhs("x", F(x, v, ocp.theta))
        dx = x - ocp.x_trim
        dv = v - ocp.v_trim
        Qd, Rd, Sd = (ocp.H[:O.NX, :O.NX] / 2, ocp.H[O.NX:O.NX + O.NV, O.NX:O.NX + O.NV] / 2,
                      ocp.H[:O.NX, O.NX:O.NX + O.NV] / 2)
        model.set_expression("lterm", ca.bilin(Qd, dx, dx) + 2 * ca.dot(dx, Sd @ dv)
                             + ca.bilin(Rd, dv, dv))
        model.set_expression("mterm", ca.bilin(ocp.P, dx, dx))
        model.setup()
        m = do_mpc.controller.MPC(model)
        m.settings.n_horizon = ocp.N
        m.settings.t_step = ocp.Ts
        m.settings.store_full_solution = False
        m.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                                  "ipopt.tol": 1e-8}
        m.set_objective(lterm=model.aux["lterm"], mterm=model.aux["mterm"])
        m.set_rterm(v=0.0)
        a = ocp.params.actuators
        dmax = a.delta_max * (1 - O.LIMIT_BACKOFF)
        m.bounds["lower", "_u", "v"] = -dmax * np.ones(O.NV)
        m.bounds["upper", "_u", "v"] = dmax * np.ones(O.NV)
        lo = -np.inf * np.ones(O.NX)
        hi = np.inf * np.ones(O.NX)
        lo[4:6], hi[4:6] = -a.delta_max, a.delta_max
        m.bounds["lower", "_x", "x"] = lo
        m.bounds["upper", "_x", "x"] = hi
        rate = a.omega * (v - x[4:6])
        rmax = a.rate_max * (1 - O.LIMIT_BACKOFF)
        m.set_nl_cons("rate_hi", rate, ub=rmax)
        m.set_nl_cons("rate_lo", -rate, ub=rmax)
        m.set_nl_cons("w_hi", x[1], ub=ocp.w_soft, soft_constraint=True,
                      penalty_term_cons=ocp.weights.slack_l1 * ocp.Ts)
        m.set_nl_cons("w_lo", -x[1], ub=ocp.w_soft, soft_constraint=True,
                      penalty_term_cons=ocp.weights.slack_l1 * ocp.Ts)
        m.setup()
        self.m = m
        self.ocp = ocp
        self._started = False

    def set_target(self, x_t, v_t, d) -> None:
        """The benchmark runs every approach without the disturbance estimate (the same OCP
        as do-mpc's): the target stays the trim."""
        if np.any(np.asarray(d) != 0.0):
            raise RuntimeError("do-mpc baseline: run with offset_free=False")

    def solve(self, x0, guess) -> Solve:
        t0 = time.perf_counter()
        if not self._started:
            self.m.x0 = np.asarray(x0)
            self.m.set_initial_guess()
            self._started = True
        u = np.asarray(self.m.make_step(np.asarray(x0))).ravel()
        w = np.array(guess, float)
        w[self.ocp.u_index(0)] = np.concatenate([u, [0.0]])
        ok = bool(self.m.solver_stats["success"])
        return Solve(w, ok, time.perf_counter() - t0, str(self.m.solver_stats["return_status"]))


def approaches(horizon: int):
    p = hc.Params()
    rows = {}
    # the same OCP for every row, do-mpc's included: no disturbance estimate (offset_free)
    kw = {"horizon": horizon, "offset_free": False}
    for qp in ("piqp", "osqp", "hpipm"):
        rows[f"rti-{qp}"] = mpc.MpcOptions(qp=qp, **kw)
    rows["rti-piqp-symbolic"] = mpc.MpcOptions(functions="symbolic", **kw)
    rows["fatrop"] = mpc.MpcOptions(solver="fatrop", **kw)
    rows["ipopt"] = mpc.MpcOptions(solver="ipopt", **kw)
    ctls = {k: make_controller(p, o) for k, o in rows.items()}
    try:
        import do_mpc  # noqa: F401

        ctl = make_controller(p, mpc.MpcOptions(solver="ipopt", **kw))
        ctl.solver = DoMpcSolver(ctl.ocp)
        ctls["do-mpc (ipopt)"] = ctl
        have = True
    except ImportError:
        have = False
    return ctls, have


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--horizon", type=int, default=20)
    ap.add_argument("--t-final", type=float, default=2.0)
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("--smoke", action="store_true", help="a tiny size, every row once, targets unchecked (the test suite runs this)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.rounds, args.horizon, args.t_final = 1, 5, 0.02
    model = hc.load_compiled()
    ctls, have_dompc = approaches(args.horizon)
    times = {k: [] for k in ctls}
    medians = {k: [] for k in ctls}
    results = {}
    for r in range(args.rounds):
        for name, ctl in ctls.items():
            if name.startswith("do-mpc"):
                ctl.solver._started = False
            res = mpc.simulate_mpc(hc.Params(), model=model, x0=X0, t_final=args.t_final,
                                   controller=ctl)
            t = res.extra["mpc_solve_seconds"]
            times[name] += list(t)
            medians[name].append(float(np.median(t)))
            results[name] = res
    ref = results["ipopt"]
    Ts = ctls["rti-piqp"].options.period
    out = {"horizon": args.horizon, "period_s": Ts, "rounds": args.rounds,
           "solves_per_round": len(results["ipopt"].extra["mpc_solve_seconds"]),
           **cpu_and_clock(), "clock_ghz": clock_ghz(), "busy": busy_processes(), "rows": {}}
    base = medians["rti-piqp"]
    for name in ctls:
        st = timing_stats(times[name], Ts)
        res = results[name]
        ratio = [b / a for a, b in zip(base, medians[name])]
        out["rows"][name] = {
            **{k: st[k] for k in ("p50", "p95", "p99", "max")},
            "deadline_misses": st["deadline_misses"], "deadline_miss_rate": st["deadline_miss_rate"],
            "median_ratio_vs_rti_piqp": float(np.median(ratio)),
            "ratio_range": [float(min(ratio)), float(max(ratio))],
            "failed_solves": res.extra["mpc"]["failed_solves"],
            "max_abs_dz_vs_ipopt_m": float(np.max(np.abs(res.state("z") - ref.state("z")))),
            "max_abs_ddelta_vs_ipopt_deg": float(np.degrees(np.max(np.abs(
                res.states[:, 4:6] - ref.states[:, 4:6])))),
            "final_depth_error_m": res.summary["final_depth_error_m"],
            "settling_time_s": res.summary["settling_time_s"],
        }
    print(f"MPC solve times, N = {args.horizon}, Ts = {Ts * 1e3:g} ms, {args.rounds} rounds x "
          f"{out['solves_per_round']} solves; CPU {out['cpu']}, clock {out['clock']}, "
          f"calibrated {out['clock_ghz']} GHz; busy: {out['busy'] or 'none'}")
    print(f"{'approach':22s} {'p50':>7s} {'p95':>7s} {'p99':>7s} {'max':>7s} [ms]  misses  "
          f"x RTI-PIQP (range)   max|dz| vs IPOPT [m]  max|ddelta| [deg]  failed")
    for name, row in out["rows"].items():
        print(f"{name:22s} {row['p50']:7.3f} {row['p95']:7.3f} {row['p99']:7.3f} "
              f"{row['max']:7.3f}       {row['deadline_misses']:5d}  "
              f"{row['median_ratio_vs_rti_piqp']:6.2f} ({row['ratio_range'][0]:.2f}-"
              f"{row['ratio_range'][1]:.2f})   {row['max_abs_dz_vs_ipopt_m']:.2e}"
              f"             {row['max_abs_ddelta_vs_ipopt_deg']:.2e}         "
              f"{row['failed_solves']}")
    if not have_dompc:
        print("do-mpc: NOT INSTALLED (pip install -e '.[bench]'): no do-mpc baseline in this run")
    out["do_mpc_installed"] = have_dompc
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
