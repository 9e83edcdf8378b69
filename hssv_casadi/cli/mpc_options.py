"""The MPC's part of ``hssv simulate``: ``--controller mpc|mpc-cascade`` and ``--mpc-*``."""

from __future__ import annotations

import argparse

from ..control.mpc.mpc_loop import MpcOptions
from ..control.mpc.mpc_solvers import QP_SOLVERS, SOLVERS

MPC_CONTROLLERS = ("mpc", "mpc-cascade")
#: The destinations of the --mpc-* options (noted as ignored without an MPC controller).
MPC_DESTS = ("mpc_horizon", "mpc_period", "mpc_solver", "mpc_qp", "mpc_depth", "mpc_robust")
#: The values of --mpc-robust (none: the nominal MPC; docs/mpc.md, "Robust MPC").
ROBUST_CHOICES = ("none", "tighten", "multistage")
#: What a run's description and provenance say of each MPC controller.
DESCRIPTIONS = {"mpc": "constrained nonlinear MPC, its command held over each period (K = 0)",
                "mpc-cascade": "constrained nonlinear MPC choosing the feed-forward of the "
                               "lqr-rate inner loop"}
#: Why a gain does not apply to the MPC (the refusal of --gain/--gain-file with it).
GAIN_NOTE = "K = 0 for mpc, the lqr-rate inner loop for mpc-cascade"
HELP = ("mpc: constrained nonlinear MPC, its command held over each period (K = 0); "
        "mpc-cascade: the MPC choosing the feed-forward of the lqr-rate inner loop (docs/mpc.md)")


def add_arguments(s: argparse.ArgumentParser) -> None:
    """Add the MPC options to a command's parser, defaults from :class:`MpcOptions`.

    ``--mpc-horizon`` (shooting intervals), ``--mpc-period`` [s], ``--mpc-solver``,
    ``--mpc-qp``, ``--mpc-depth`` (the depth target [m]) and ``--mpc-robust``.

    Parameters
    ----------
    s : argparse.ArgumentParser
        The command's parser.
    """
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
    s.add_argument("--mpc-robust", choices=ROBUST_CHOICES, default="none",
                   help="tighten: the transom bound from the planing onset's certified lower "
                        "bound over the +-10 %% box; multistage: a scenario-tree RTI over "
                        "vertices of the box (default none: the nominal MPC)")


def options(args) -> MpcOptions:
    """The MpcOptions of the ``--mpc-*`` options and ``--controller mpc|mpc-cascade``."""
    return MpcOptions(horizon=args.mpc_horizon, period=args.mpc_period, solver=args.mpc_solver,
                      qp=args.mpc_qp, cascade=args.controller == "mpc-cascade",
                      z_ref=args.mpc_depth, **_robust(args))


def _robust(args) -> dict:
    r = getattr(args, "mpc_robust", "none")
    return {} if r in (None, "none") else {"robust": r}
