"""The MPC's part of ``hssv simulate``: ``--controller mpc|mpc-cascade`` and ``--mpc-*``."""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import SimulationDiverged
from ..mpc.loop import MpcOptions, simulate_mpc
from ..mpc.solvers import QP_SOLVERS, SOLVERS

MPC_CONTROLLERS = ("mpc", "mpc-cascade")
HELP = ("mpc: constrained nonlinear MPC, its command held over each period (K = 0); "
        "mpc-cascade: the MPC choosing the feed-forward of the lqr-rate inner loop (docs/mpc.md)")


def add_arguments(s: argparse.ArgumentParser) -> None:
    d = MpcOptions()
    s.add_argument("--mpc-horizon", type=int, default=d.horizon, metavar="N",
                   help=f"MPC horizon, shooting intervals (default {d.horizon})")
    s.add_argument("--mpc-period", type=float, default=d.period, metavar="TS",
                   help=f"MPC period [s] (default {d.period:g})")
    s.add_argument("--mpc-solver", choices=SOLVERS, default=d.solver,
                   help="rti: one real-time iteration a period (default); fatrop, ipopt: the "
                        "full NLP a period")
    s.add_argument("--mpc-qp", choices=QP_SOLVERS, default=d.qp,
                   help=f"QP solver of the real-time iteration (default {d.qp})")
    s.add_argument("--mpc-depth", type=float, default=d.z_ref, metavar="Z",
                   help="MPC depth target [m] (default 0)")


def run(args, scenario):
    """(SimResult or None, SimulationDiverged or None, summary additions) for the MPC."""
    opts = MpcOptions(horizon=args.mpc_horizon, period=args.mpc_period, solver=args.mpc_solver,
                      qp=args.mpc_qp, cascade=args.controller == "mpc-cascade",
                      z_ref=args.mpc_depth)
    diverged = None
    try:
        res = simulate_mpc(scenario.params, opts, x0=scenario.x0, t_final=scenario.t_final,
                           dt=scenario.dt, record_every=args.record_every or 1)
    except SimulationDiverged as exc:
        diverged, res = exc, exc.partial
    extra = {"mpc": res.extra["mpc"]} if res is not None else {}
    return res, diverged, extra


def command_table(res) -> tuple[list[str], list[np.ndarray]]:
    """Header and columns of the held decisions (one row a period) for ``mpc_commands.csv``."""
    t = res.extra["mpc_command_times"]
    c = res.extra["mpc_commands"]
    sec = res.extra["mpc_solve_seconds"]
    return (["t", "v_delta_c", "v_delta_f", "solve_ms"],
            [t, c[:, 0], c[:, 1], sec[:t.size] * 1e3])
