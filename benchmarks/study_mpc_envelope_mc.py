"""The MPC's Monte Carlo along the speed profiles (docs/envelope.md §3): the plants of the
state feedbacks' Latin hypercube flown by the nominal MPC, one run at a time on the compiled
loop. Not in ``make reproduce`` (about 2 s a run on a quiet host, 64 runs at n = 16).

    .venv/bin/python benchmarks/study_mpc_envelope_mc.py [--n 16] [--seed 0] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

import hssv_casadi as hc
from hssv_casadi.base.files import jsonable
from hssv_casadi.control.mpc.mpc_scheduled import plant_table, simulate_mpc_profile
from hssv_casadi.reproduction import envelope_study as E
from hssv_casadi.base.errors import SimulationDiverged


def mpc_monte_carlo(model, n: int = 16, seed: int = 0, scenarios=None, ways=None,
                    t_final: float = E.T_FINAL) -> dict:
    """{("mpc", scenario, way): summary} of the MPC's Monte Carlo: the plants of
    :func:`mc_samples` (same seed: the first n of the state feedbacks' samples are not the
    same draw unless n is theirs) flown by the nominal MPC, one run at a time on the compiled
    loop (the MPC is not in the batch engine). Not in the report (about 2 s a run on a quiet
    host); docs/envelope.md §3 gives its numbers."""
    samples, rejected = E.mc_samples(n, seed)
    out = {"n": n, "rejected_samples": rejected}
    for sc in scenarios or E.SCENARIOS:
        prof, _ = E.SCENARIOS[sc]
        for way in ways or E.MPC_WAYS:
            ctl = E.mpc_controller(prof, way)
            nominal = plant_table(ctl)
            zf, div = [], 0
            for f, fs in samples:
                try:
                    r = simulate_mpc_profile(ctl, table=E.perturbed_table(nominal, f, fs),
                                             t_final=t_final, dt=E.DT, record_every=100,
                                             model=model)
                except SimulationDiverged:
                    div += 1
                    continue
                zf.append(r.summary["final_depth_error_m"])   # against the profile's depth
            out[("mpc", sc, way)] = {
                "fraction_diverged": div / n,
                "final_depth_error_p95_m": float(np.percentile(np.abs(zf), 95))
                if zf else math.nan}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=16)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--smoke", action="store_true", help="a tiny size, every row once, targets unchecked (the test suite runs this): one plant, one scenario and way, 0.2 s)")
    args = ap.parse_args(argv)
    kw = {}
    if args.smoke:
        args.n = 1
        kw = {"scenarios": list(E.SCENARIOS)[:1], "ways": E.MPC_WAYS[:1], "t_final": 0.2}
    out = mpc_monte_carlo(hc.load_compiled(), n=args.n, seed=args.seed, **kw)
    rows = {" ".join(k) if isinstance(k, tuple) else k: v for k, v in out.items()}
    print(json.dumps(jsonable(rows), indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(jsonable(rows), f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
