"""The robust MPC against the nominal one in the same run (docs/mpc.md, "Robust MPC"): the
depth change of reproduction/robust_mpc_study.py (0.2 m, every MPC predicting with the
nominal vehicle) flown on the vehicles of the planing onset's worst corner of the +-10 % box
by the nominal, the tightened and the multi-stage MPC; per variant and vehicle the time in
planing contact, whether it diverged, the peak |w| against the vehicle's onset; per variant
the solve times p50 / p95 / p99 / max over every solve and the ratio of medians to the
nominal MPC's.

    .venv/bin/python benchmarks/bench_mpc_robust.py [--vehicles 10] [--t-final 1.0] [--json F]

Target: the multi-stage MPC has no planing contact on every vehicle where the nominal MPC
has one (exit 1 when it misses, naming the vehicles).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import hssv_casadi as hc
from hssv_casadi.base.files import jsonable
from hssv_casadi.report.robust_mpc_section import section
from hssv_casadi.reproduction.robust_mpc_study import N_VEHICLES, MANOEUVRE_T, robust_mpc_study
from timing import busy_processes, clock_ghz


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vehicles", type=int, default=N_VEHICLES)
    ap.add_argument("--t-final", type=float, default=MANOEUVRE_T)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--smoke", action="store_true",
                    help="one vehicle, 0.05 s, target unchecked (the test suite runs this)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.vehicles, args.t_final = 1, 0.05
    st = robust_mpc_study(hc.load_compiled(), n_vehicles=args.vehicles, t_final=args.t_final)
    b = st.bound
    md, _ = section(st)   # the report's own tables (report/robust_mpc_section.py)
    print(md)
    print(f"\n{st.machine['cpu']}; calibrated {clock_ghz()} GHz; busy: "
          f"{busy_processes() or 'none'}")
    if args.json:
        args.json.write_text(json.dumps(jsonable({"runs": st.runs, "timing": st.timing,
                                                  "bound": [b.lower, b.upper],
                                                  "transom_w_max": st.transom_w_max}),
                                        indent=1))
    if args.smoke:
        return 0
    missed = [n["label"] for n, r in zip(st.runs["nominal"], st.runs["multistage"])
              if n["time_in_planing_s"] > 0 and r["time_in_planing_s"] > 0]
    if missed:
        print(f"target missed: the multi-stage MPC has planing contact where the nominal one "
              f"has, on: {', '.join(missed)}")
        return 1
    print("target met: no planing contact of the multi-stage MPC where the nominal one has")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
