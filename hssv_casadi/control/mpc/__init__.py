"""Constrained nonlinear MPC on the project's CasADi graphs (docs/mpc.md).

>>> import hssv_casadi as hc
>>> from hssv_casadi.control import mpc
>>> res = mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(horizon=20))   # doctest: +SKIP
>>> res.extra["mpc"]["solve_time_ms"]["p95"], res.summary["final_depth_error_m"]  # doctest: +SKIP
"""

from .mpc_loop import MpcOptions, make_controller, simulate_mpc
from .mpc_ocp import Weights, build_ocp
from .mpc_solvers import NlpSolver, RtiSolver

__all__ = ["MpcOptions", "Weights", "build_ocp", "make_controller", "simulate_mpc",
           "NlpSolver", "RtiSolver"]
