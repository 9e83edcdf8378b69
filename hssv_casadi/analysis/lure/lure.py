"""The closed loop under state feedback as a Lur'e system with the planing force as its
sector nonlinearity (paper Eq. 33, docs/model.md §7).

With ideal servos the closed loop is linear except for the planing force Fp(w), so it is
*exactly*

    x' = A (x - x_eq) + B u,   y = C (x - x_eq) = w - w_eq,   u = -psi(y),

about its equilibrium x_eq (gravity, no trim feed-forward: x_eq != 0), with

    psi(y) = -k [Fp(w_eq + y) - Fp(w_eq)]                                          (1)

The planing force opposes w (Fp(w) has the sign of -w), so psi(y) y >= 0: the sector [0, beta]
of Eq. 34. Two injections (the column B and the gain k of (1)):

``"transom"`` (the direct one)
    B = dx'/dFp, the planing column of the plant (Mn^-1 Pn / (rho pi R^2)) [per newton],
    k = 1: psi in newtons, beta in N s/m. Exact: f(x) = A (x - x_eq) - B psi(y) for every x.
``"delta_c"`` (the paper's)
    B = the delta_c column of the plant's B, and k = |P_w / B_wc| (P_w: the planing column's
    w entry, B_wc: the cavitator column's): psi is the cavitator deflection [rad] that gives
    the same w' as the planing force; its sign is taken into B so that psi stays in [0, beta].
    Exact in the w row only: the pitch effect of a cavitator deflection is not that of a force
    at the transom, which is why this injection is an approximation.

The linear part is the plant under ``u = K x`` with no servo lag (4 states, the paper's,
``servos=False``; the simulator's ``Actuators(mode="no_lag")``), or the plant with the two
300/(s+300) servos (6 states, ``servos=True``; ``Actuators(mode="ideal")``). Its matrices are
the exact CasADi Jacobians of the symbolic closed loop at x_eq, where the planing force is zero
and flat.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import control
import numpy as np

from ...base import vectors as layout
from ...base.errors import LureError, ParameterError
from ...model.functions import DEFAULT_OPTIONS, build
from ...base.paper import PAPER_POLES
from ...model.params import Actuators, Params, Vehicle
from ..linear.linearize import plant_jacobians
from ..design.placement import robust_place

INJECTIONS: tuple[str, ...] = ("transom", "delta_c")
"""Where the planing force enters the Lur'e form: at the transom (direct) or through the
cavitator column of B (the paper's)."""

_LADRC_ORDER = DEFAULT_OPTIONS.ladrc_order  # the LESO states do not enter the linear part


@lru_cache(maxsize=16)
def _planing_batch(n: int) -> ca.Function:
    """(w (1 x n), p) -> Fp (1 x n): ``hssv_planing`` mapped over n speeds, p shared
    (cached per n)."""
    return build()["hssv_planing"].map("hssv_planing_batch", "serial", n, [1], [])


def planing_column(params: Params) -> np.ndarray:
    """dx'/dFp of the plant [1/(N) in the units of x'] in :data:`layout.PLANT_STATES` order."""
    return np.array(build()["hssv_planing_column"](params.to_vector())).ravel()


@dataclass(frozen=True)
class LureSystem:
    """x' = A (x - x_eq) + B u, y = C (x - x_eq), u = -psi(y) (the linear part is Hurwitz
    only if the gain stabilises the loop: see :attr:`hurwitz`).

    Attributes
    ----------
    A : (n, n) linear part (closed loop under K without planing)
    B : (n,) injection column
    C : (n,) output row (selects w)
    injection : ``"transom"`` or ``"delta_c"``
    psi_gain : k of psi(y) = -k [Fp(w_eq + y) - Fp(w_eq)] (1 for "transom" [N -> N];
        [rad/N] for "delta_c")
    psi_unit : unit of psi (``"N"`` or ``"rad"``)
    state_names : names of the n states
    x_eq : (n,) equilibrium of the nonlinear closed loop (gravity offset)
    params : the :class:`Params` (K, vehicle; actuators as in the linear part)
    servos : whether the servo states are part of the linear part
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    injection: str
    psi_gain: float
    psi_unit: str
    state_names: tuple[str, ...]
    x_eq: np.ndarray
    params: Params
    servos: bool

    @property
    def n(self) -> int:
        """The number of states of the linear part."""
        return self.A.shape[0]

    @property
    def w_eq(self) -> float:
        """w at the equilibrium [m/s] (the nonlinearity is centred there)."""
        return float(self.x_eq[1])

    @property
    def poles(self) -> np.ndarray:
        """The eigenvalues of the linear part's A [1/s]."""
        return np.linalg.eigvals(self.A)

    @property
    def hurwitz(self) -> bool:
        """Whether every pole of the linear part has a negative real part."""
        return bool(np.all(self.poles.real < 0.0))

    def psi(self, y) -> np.ndarray:
        """psi(y) of (1), evaluated on the symbolic planing force (numpy in, numpy out)."""
        y = np.atleast_1d(np.asarray(y, dtype=float))
        p = self.params.to_vector()
        fp = build()["hssv_planing"]
        f_eq = float(fp(self.w_eq, p)[0])
        vals = _planing_batch(y.size)(self.w_eq + y.reshape(1, -1), p)[0]
        return (-self.psi_gain * (np.asarray(vals).ravel() - f_eq)).reshape(y.shape)

    def frequency_response(self, omega) -> np.ndarray:
        """G(j omega) = C (j omega I - A)^-1 B for an array of omega [rad/s]."""
        return transfer(self.A, self.B, self.C, 1j * np.asarray(omega, dtype=float))

    def linear_rhs(self, x, u) -> np.ndarray:
        """A (x - x_eq) + B u for x of shape (..., n) and u of shape (...)."""
        dx = np.asarray(x, float) - self.x_eq
        return dx @ self.A.T + np.multiply.outer(np.asarray(u, float), self.B)

    def output(self, x) -> np.ndarray:
        """y = C (x - x_eq)."""
        return (np.asarray(x, float) - self.x_eq) @ self.C

    def to_statespace(self):
        """The linear part from u to y as a named ``control.StateSpace``."""
        return control.ss(self.A, self.B.reshape(-1, 1), self.C.reshape(1, -1), 0.0,
                          states=list(self.state_names), inputs=["u"], outputs=["y"],
                          name=f"lure_{self.injection}")


def transfer(A, B, C, s) -> np.ndarray:
    """C (s I - A)^-1 B for an array of complex s.

    Modal form sum_k r_k / (s - lambda_k) when A's eigenvector matrix is well conditioned
    (cond < 1e6: the evaluation then loses at most ~1e-10 relative); a batched solve otherwise.
    """
    return transfer_function(A, B, C)(s)


def transfer_function(A, B, C):
    """``s -> C (s I - A)^-1 B`` as a callable, A's eigen-decomposition done once (for
    callers that evaluate one system at many separate points: a frequency search)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float).ravel()
    C = np.asarray(C, float).ravel()
    n = A.shape[0]
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e6:
        r = (C @ V) * np.linalg.solve(V, B.astype(complex))

        def modal(s) -> np.ndarray:
            s = np.asarray(s, dtype=complex)
            return (r / (s.reshape(-1, 1) - lam)).sum(axis=1).reshape(s.shape)
        return modal
    rhs1 = B.reshape(1, n, 1).astype(complex)

    def solved(s) -> np.ndarray:
        s = np.asarray(s, dtype=complex)
        M = s.reshape(-1, 1, 1) * np.eye(n) - A
        x = np.linalg.solve(M, np.broadcast_to(rhs1, (M.shape[0], n, 1)))[..., 0]
        return (x @ C).reshape(s.shape)
    return solved


def _closed_loop_params(params: Params, servos: bool) -> Params:
    mode = "ideal" if servos else "no_lag"
    K = params.gain
    if not servos and np.any(K[:, len(layout.PLANT_STATES):] != 0.0):
        raise ParameterError("Params.K", "non-zero actuator-angle columns",
                             "a 2x4 gain (or zero delta columns) for the 4-state linear part "
                             "(servos=False); use servos=True for a 2x6 gain")
    return dataclasses.replace(params, actuators=Actuators(mode=mode,
                                                           omega=params.actuators.omega))


def _cl_rhs_jac(cl_params: Params, x_cl: np.ndarray):
    f = build()
    p = cl_params.to_vector()
    v = np.zeros(len(layout.CL_INPUTS))
    xd = np.array(f["hssv_cl_rhs"](x_cl, v, 0.0, p)[0]).ravel()
    J = np.array(f["hssv_cl_jac"](x_cl, v, 0.0, p)[0])
    return xd, J


def equilibrium(params: Params, servos: bool = False, *, tol: float = 1e-12,
                max_iter: int = 20) -> np.ndarray:
    """The equilibrium of the closed loop under K near the origin (Newton on the exact
    Jacobian of ``hssv_cl_rhs``), over the plant states (and the servo angles if ``servos``).

    Gravity with no trim feed-forward moves it away from 0. ``tol``: on the max-norm of the
    scaled residual |f| / (1 + |f(0)|), a few ulps of the problem's numbers.
    """
    cl = _closed_loop_params(params, servos)
    n = len(layout.PLANT_STATES) + (len(layout.INPUTS) if servos else 0)
    x_cl = np.zeros(len(layout.cl_states(_LADRC_ORDER)))
    f0, _ = _cl_rhs_jac(cl, x_cl)
    scale = 1.0 + np.abs(f0[:n])
    for _ in range(max_iter):
        f, J = _cl_rhs_jac(cl, x_cl)
        res = f[:n]
        if np.max(np.abs(res) / scale) <= tol:
            return x_cl[:n].copy()
        try:
            x_cl[:n] -= np.linalg.solve(J[:n, :n], res)
        except np.linalg.LinAlgError:
            raise LureError("the closed loop's Jacobian is singular: no isolated equilibrium "
                            "(is K stabilising?)") from None
    raise LureError(f"no equilibrium found in {max_iter} Newton steps "
                    f"(scaled residual {np.max(np.abs(res) / scale):.3g})")


def lure_system(params: Params | None = None, K=None, *, injection: str = "transom",
                servos: bool = False, vehicle: Vehicle | None = None) -> LureSystem:
    """The Lur'e decomposition of the closed loop under K about its equilibrium.

    Parameters
    ----------
    params : Params, optional
        Vehicle (and servo bandwidth); its K is used unless ``K`` is given.
    K : (2, 4) or (2, 6) array, optional
        delta_cmd = +K [x; delta]. Default: ``params.K`` if ``params`` is given, else
        :func:`hssv_casadi.control.controllers.pole_placement_gain` for ``vehicle``.
    injection : {"transom", "delta_c"}, optional
        Where the planing force enters: ``"transom"`` (direct) or ``"delta_c"`` (the
        paper's, through the cavitator column).
    servos : bool, optional
        Include the two servo states in the linear part (6 states) or not (4 states).
    vehicle : Vehicle, optional
        Used when ``params`` is not given.

    Returns
    -------
    LureSystem
        (A, B, C) of the linear part, the nonlinearity psi of y = w - w_eq and its gain and
        unit, the states and the equilibrium.

    Raises
    ------
    ParameterError
        An unknown ``injection``, a non-boolean ``servos``, or ``params`` not Params.
    LureError
        No Lur'e form for the injection asked (e.g. the cavitator column has no w entry).

    Examples
    --------
    >>> from hssv_casadi.analysis.lure.lure import lure_system
    >>> sys = lure_system(injection="transom")
    >>> sys.state_names, sys.hurwitz, sys.psi_unit
    (('z', 'w', 'q', 'theta'), True, 'N')
    """
    if injection not in INJECTIONS:
        raise ParameterError("injection", injection, f"one of {INJECTIONS}")
    if not isinstance(servos, (bool, np.bool_)):
        raise ParameterError("servos", servos, "True or False")
    if params is None:
        vehicle = vehicle or Vehicle()
        if K is None:
            # the robust placement of the paper's poles, as controllers.pole_placement_gain
            K = np.array(robust_place(*plant_jacobians(Params(vehicle=vehicle)), PAPER_POLES).K)
        params = Params(vehicle=vehicle, K=K)
    elif not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    elif K is not None:
        params = dataclasses.replace(params, K=K)
    cl = _closed_loop_params(params, servos)
    nx, nu = len(layout.PLANT_STATES), len(layout.INPUTS)
    n = nx + (nu if servos else 0)
    x_eq = equilibrium(params, servos)
    x_cl = np.zeros(len(layout.cl_states(_LADRC_ORDER)))
    x_cl[:n] = x_eq
    _, J = _cl_rhs_jac(cl, x_cl)
    A = J[:n, :n].copy()
    col = planing_column(params)
    if injection == "transom":
        B, k, unit = col, 1.0, "N"
    else:
        f = build()
        u_eq = params.gain @ np.concatenate([x_eq[:nx], x_eq[nx:] if servos else np.zeros(nu)])
        _, Bp = f["hssv_plant_jac"](x_eq[:nx], u_eq, params.to_vector())
        bc = np.array(Bp)[:, layout.INPUTS.index("delta_c")]
        iw = layout.PLANT_STATES.index("w")
        if bc[iw] == 0.0:
            raise LureError("the cavitator column has no w entry: the paper's injection "
                            "is undefined")
        ratio = col[iw] / bc[iw]
        B, k, unit = np.sign(ratio) * bc, abs(ratio), "rad"
    if servos:
        B = np.concatenate([B, np.zeros(nu)])
    C = np.zeros(n)
    C[layout.PLANT_STATES.index("w")] = 1.0
    names = layout.PLANT_STATES + (layout.INPUTS if servos else ())
    return LureSystem(A=A, B=np.asarray(B, float), C=C, injection=injection,
                      psi_gain=float(k), psi_unit=unit, state_names=names, x_eq=x_eq,
                      params=cl, servos=bool(servos))
