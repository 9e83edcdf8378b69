"""Exact linearisation from the CasADi Jacobians of the symbolic model (no finite differences).

Works without a C compiler: the Jacobians are evaluated from the graph in memory.
"""

from __future__ import annotations

import numpy as np
import control

from .. import layout
from ..errors import ParameterError
from ..functions import build
from ..params import Params


def _vec(name: str, value, n: int) -> np.ndarray:
    a = np.zeros(n) if value is None else np.asarray(value, dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ParameterError(name, value, f"{n} finite numbers")
    return a


def plant_jacobians(params: Params, x=None, u=None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) = (df/dx, df/du) of the plant at (x, u) [default 0], orders of :mod:`layout`.

    One-sided at the planing kink and the w = 0 switch (the graph's if_else branch at x).
    """
    x = _vec("x", x, len(layout.PLANT_STATES))
    u = _vec("u", u, len(layout.INPUTS))
    A, B = build()["hssv_plant_jac"](x, u, params.to_vector())
    return np.array(A), np.array(B)


def plant_rhs_value(params: Params, x=None, u=None) -> np.ndarray:
    """f(x, u) of the plant."""
    x = _vec("x", x, len(layout.PLANT_STATES))
    u = _vec("u", u, len(layout.INPUTS))
    return np.array(build()["hssv_plant_rhs"](x, u, params.to_vector())).ravel()


def linearize(params: Params, x=None, u=None) -> control.StateSpace:
    """The plant linearised at (x, u) as a named ``control.StateSpace`` (outputs = states).

    Examples
    --------
    >>> import hssv_casadi as hc
    >>> from hssv_casadi.analysis.linearize import linearize
    >>> sys = linearize(hc.Params())
    >>> sys.state_labels
    ['z', 'w', 'q', 'theta']
    """
    A, B = plant_jacobians(params, x, u)
    n = A.shape[0]
    return control.ss(A, B, np.eye(n), np.zeros((n, B.shape[1])),
                      states=list(layout.PLANT_STATES), inputs=list(layout.INPUTS),
                      outputs=list(layout.PLANT_STATES), name="hssv_plant")


def level_trim(params: Params) -> dict:
    """Level-flight trim without planing: x = 0 (w = q = theta = 0), u solving w' = q' = 0.

    Returns ``{"delta_c": rad, "delta_f": rad, "within_limits": bool}``.
    """
    f0 = plant_rhs_value(params)
    _, B = plant_jacobians(params)
    Bwq = B[1:3, :]
    if abs(np.linalg.det(Bwq)) < 1e-12 * np.linalg.norm(Bwq) ** 2:
        raise ParameterError("params", "the operating point",
                             "a vehicle whose cavitator and fin can balance gravity (B singular)")
    u = np.linalg.solve(Bwq, -f0[1:3])
    dmax = params.actuators.delta_max
    return {"delta_c": float(u[0]), "delta_f": float(u[1]),
            "within_limits": bool(np.all(np.abs(u) <= dmax))}
