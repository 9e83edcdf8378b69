"""Exact linearisation from the CasADi Jacobians of the symbolic model (no finite differences).

Works without a C compiler: the Jacobians are evaluated from the graph in memory.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.functions import build
from ...model.params import Params

if TYPE_CHECKING:   # the return type's module, imported where linearize builds it
    import control


def _vec(name: str, value, n: int) -> np.ndarray:
    a = np.zeros(n) if value is None else np.asarray(value, dtype=float)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ParameterError(name, value, f"{n} finite numbers")
    return a


def plant_jacobians(params: Params, x=None, u=None) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) = (df/dx, df/du) of the plant at (x, u), the exact CasADi Jacobians.

    One-sided at the planing kink and the w = 0 switch (the graph's if_else branch at x).

    Parameters
    ----------
    params : Params
        The parameters (vehicle, speed, cavitation number, convention) to linearise with.
    x : sequence of float, optional
        Plant state [z [m], w [m/s], q [rad/s], theta [rad]]
        (:data:`~hssv_casadi.base.vectors.PLANT_STATES` order); default 0.
    u : sequence of float, optional
        Inputs [delta_c, delta_f] [rad] (:data:`~hssv_casadi.base.vectors.INPUTS` order);
        default 0.

    Returns
    -------
    A : numpy.ndarray
        (4, 4) df/dx, SI units (rows x' [m/s, m/s^2, rad/s^2, rad/s]).
    B : numpy.ndarray
        (4, 2) df/du, per radian of deflection.

    Raises
    ------
    ParameterError
        ``x`` or ``u`` is not 4 (2) finite numbers.
    """
    x = _vec("x", x, len(layout.PLANT_STATES))
    u = _vec("u", u, len(layout.INPUTS))
    A, B = build()["hssv_plant_jac"](x, u, params.to_vector())
    return np.array(A), np.array(B)


def plant_rhs_value(params: Params, x=None, u=None) -> np.ndarray:
    """f(x, u) of the plant: x' [m/s, m/s^2, rad/s^2, rad/s] at state x and inputs u [rad]
    (default 0 each, orders of :mod:`hssv_casadi.base.vectors`)."""
    x = _vec("x", x, len(layout.PLANT_STATES))
    u = _vec("u", u, len(layout.INPUTS))
    return np.array(build()["hssv_plant_rhs"](x, u, params.to_vector())).ravel()


def linearize(params: Params, x=None, u=None, *, order: str = "paper") -> control.StateSpace:
    """The plant linearised at (x, u) as a named ``control.StateSpace`` (outputs = states).

    The matrices are the exact CasADi Jacobians (one-sided at the planing kink and the w = 0
    switch in contact). The sign convention (docs/model.md §3, s = +1 "consistent" or
    s = -1 "published") is ``params.vehicle.convention``.

    Parameters
    ----------
    params : Params
        The parameters (vehicle, speed, cavitation number, convention) to linearise with.
    x, u : sequence of float, optional
        Operating point (default 0): plant state [z [m], w [m/s], q [rad/s], theta [rad]]
        and inputs [delta_c, delta_f] [rad], in the paper's order of
        :mod:`hssv_casadi.base.vectors` whatever ``order`` is.
    order : {"paper", "benchmark"}, optional
        The order of the result: "paper" ([z, w, q, theta] / [delta_c, delta_f]) or
        "benchmark" ([z, theta, w, q] / [delta_f, delta_c]).

    Returns
    -------
    control.StateSpace
        ``hssv_plant``: A, B the Jacobians (SI units, radians), C the identity, D zero,
        with named states, inputs and outputs.

    Raises
    ------
    ParameterError
        ``order`` is neither "paper" nor "benchmark", or ``x``/``u`` are malformed.

    Examples
    --------
    >>> import hssv_casadi as hc
    >>> from hssv_casadi.analysis.linear.linearize import linearize
    >>> sys = linearize(hc.Params())
    >>> sys.state_labels
    ['z', 'w', 'q', 'theta']
    """
    if order not in ("paper", "benchmark"):
        raise ParameterError("order", order, "'paper' or 'benchmark'")
    A, B = plant_jacobians(params, x, u)
    states, inputs = layout.PLANT_STATES, layout.INPUTS
    if order == "benchmark":
        A, B = layout.to_benchmark_order(A, B)
        states, inputs = layout.BENCHMARK_STATES, layout.BENCHMARK_INPUTS
    n = A.shape[0]
    import control   # deferred: python-control is 1 s of a start (docs/architecture.md)

    return control.ss(A, B, np.eye(n), np.zeros((n, B.shape[1])),
                      states=list(states), inputs=list(inputs),
                      outputs=list(states), name="hssv_plant")


def linearize_trim(point, *, order: str = "paper") -> control.StateSpace:
    """:func:`linearize` at a :class:`~hssv_casadi.analysis.linear.trim.TrimPoint`."""
    return linearize(point.params, point.x, point.u, order=order)

