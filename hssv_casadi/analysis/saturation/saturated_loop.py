"""The loop with both servo limits, exactly: the closed loop about the level trim as a linear
system with nested (angle inside rate) saturations and the planing force (docs/saturation.md
§1); the certificates on it are :mod:`.saturation_lmi`'s.

The loop (docs/saturation.md §1). About the equilibrium x_eq of the loop flown at the level trim
(``delta_ff`` = the trim deflections, ``x_ref`` = the trim state), with dx = x - x_eq over the
loop's states (plant [z, w, q, theta], servo angles [delta_c, delta_f], and the LESO states for
a LADRC loop), the full nonlinear model with both limits is *exactly*

    dx' = A dx + B1 phi1 + B2 phi2 + B3 psi,
    v    = Kv dx                      (command deviation, delta_cmd - delta_ff)
    phi1 = v - sat_a(v)               (angle dead-zone, limits -delta_max - u_t .. delta_max - u_t)
    rho  = omega (Kv - E) dx - omega phi1   (servo rate demand, E dx = the servo angles)
    phi2 = rho - sat_r(rho)           (rate dead-zone, +-rate_max)
    psi  = -(Fp(w_eq + C dx) - Fp(w_eq))    (planing, in the sector [0, beta] on |C dx| <= y_max)

with A the exact CasADi Jacobian of the loop with unlimited servos at x_eq, B1 = -omega E^T,
B2 = -E^T, B3 = -(planing column). :meth:`SaturatedLoop.decomposition_residual` checks the
identity against the symbolic closed loop with the limits on.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.functions import build
from ...model.params import Params
from ..lure.lure import planing_column
from ..linear.trim import trim

@lru_cache(maxsize=16)
def _planing_map(n: int) -> ca.Function:
    """``hssv_planing`` mapped over n speeds (cached per n)."""
    return build()["hssv_planing"].map("hssv_planing_sat", "serial", n, [1], [])


@lru_cache(maxsize=1)
def _cl_functions():
    """(rhs, cmd Jacobian) CasADi functions of the closed loop (exact, from the graph)."""
    f = build()["hssv_cl_rhs"]
    n = f.size1_in(0)
    X = ca.SX.sym("x", n)
    Pp = ca.SX.sym("p", f.size1_in(3))
    xd, sig = f(X, ca.DM.zeros(f.size1_in(1)), 0.0, Pp)   # no exogenous input, t = 0
    ic = [layout.SIGNALS.index(f"{u}_cmd") for u in layout.INPUTS]
    cmd = ca.vertcat(*[sig[i] for i in ic])
    jac = ca.Function("hssv_sat_jac", [X, Pp], [ca.jacobian(xd, X), ca.jacobian(cmd, X), cmd],
                      ["x_cl", "p"], ["A_cl", "dcmd_dx", "cmd"])
    return f, jac


def _ideal(params: Params) -> Params:
    return dataclasses.replace(params, actuators=dataclasses.replace(params.actuators,
                                                                     mode="ideal"))


def _limited(params: Params) -> Params:
    return dataclasses.replace(params, actuators=dataclasses.replace(params.actuators,
                                                                     mode="limited"))


@dataclass(frozen=True)
class SaturatedLoop:
    """The closed loop about its trimmed equilibrium, in the form of the module docstring.

    Attributes
    ----------
    state_names : the loop's states (plant, servos, LESO states for a LADRC loop)
    x_eq : (n,) equilibrium
    A : (n, n) linear part (unlimited servos), exact CasADi Jacobian at x_eq
    Kv : (2, n) command deviation v = Kv dx (state feedback plus the LADRC's u)
    B_cmd : (n, 2) d dx'/d v of the unlimited loop (omega on the servo rows)
    E : (2, n) selects the servo angles
    omega : servo bandwidths [rad/s] (2,)
    u0 : angle margins about the trim, min(delta_max - u_t, delta_max + u_t) [rad] (2,)
    angle_lo, angle_hi : the true (asymmetric) dead-zone limits of v [rad] (2,)
    rate_max : rate limits [rad/s] (2,)
    B_planing : (n,) column of psi (= minus the planing column)
    C : (n,) selects w
    w_eq, w_onset_margin : w at x_eq, distance to the nearer planing contact [m/s]
    params : the loop's Params, limited servos, delta_ff and x_ref set (for simulation)
    trim_u : trim deflections [rad]
    """

    state_names: tuple
    x_eq: np.ndarray
    A: np.ndarray
    Kv: np.ndarray
    B_cmd: np.ndarray
    E: np.ndarray
    omega: np.ndarray
    u0: np.ndarray
    angle_lo: np.ndarray
    angle_hi: np.ndarray
    rate_max: np.ndarray
    B_planing: np.ndarray
    C: np.ndarray
    w_eq: float
    w_onset_margin: float
    params: Params
    trim_u: np.ndarray
    name: str = ""
    R_aw: np.ndarray | None = None
    aw: np.ndarray | None = None

    @property
    def n(self) -> int:
        """The number of the loop's states."""
        return self.A.shape[0]

    @property
    def B1(self) -> np.ndarray:
        """Column of phi1: the servo's -omega, plus the LESO anti-windup if any."""
        return -self.E.T * self.omega + self._aw(0)

    @property
    def B2(self) -> np.ndarray:
        """Column of phi2, the rate dead-zone: -E^T, plus the LESO anti-windup if any."""
        return -self.E.T + self._aw(1)

    def _aw(self, k: int) -> np.ndarray:
        if self.R_aw is None or self.aw is None:
            return np.zeros((self.n, len(self.omega)))
        nu = len(self.omega)
        return self.R_aw @ self.aw[:, k * nu:(k + 1) * nu]

    @property
    def Cr(self) -> np.ndarray:
        """rho = Cr dx - omega phi1: the rate demand's linear part."""
        return self.omega[:, None] * (self.Kv - self.E)

    @property
    def poles(self) -> np.ndarray:
        """The eigenvalues of the linear part A (unlimited servos) [1/s]."""
        return np.linalg.eigvals(self.A)

    def psi(self, y) -> np.ndarray:
        """psi(y) = -(Fp(w_eq + y) - Fp(w_eq)) [N] on the symbolic planing force."""
        y = np.atleast_1d(np.asarray(y, float))
        p = self.params.to_vector()
        f_eq = float(build()["hssv_planing"](self.w_eq, p)[0])
        vals = np.asarray(_planing_map(y.size)(self.w_eq + y.reshape(1, -1), p)[0]).ravel()
        return -(vals - f_eq).reshape(y.shape)

    def full_state(self, x) -> np.ndarray:
        """Rows of loop states -> rows of the compiled loop's states (LESO at 0 if absent)."""
        x = np.atleast_2d(np.asarray(x, float))
        ncl = len(layout.cl_states(self.params.ladrc.order))
        full = np.zeros((x.shape[0], ncl))
        idx = [layout.cl_states(self.params.ladrc.order).index(s) for s in self.state_names]
        full[:, idx] = x
        return full

    def rhs_model(self, dx) -> np.ndarray:
        """dx' of the decomposition (module docstring) for rows dx (m, n)."""
        dx = np.atleast_2d(np.asarray(dx, float))
        v = dx @ self.Kv.T
        phi1 = v - np.clip(v, self.angle_lo, self.angle_hi)
        rho = dx @ self.Cr.T - self.omega * phi1
        phi2 = rho - np.clip(rho, -self.rate_max, self.rate_max)
        psi = self.psi(dx @ self.C)
        return dx @ self.A.T + phi1 @ self.B1.T + phi2 @ self.B2.T + np.outer(psi, self.B_planing)

    def rhs_true(self, dx) -> np.ndarray:
        """dx' of the symbolic closed loop with both limits (the compiled model's graph)."""
        f, _ = _cl_functions()
        dx = np.atleast_2d(np.asarray(dx, float))
        full = self.full_state(self.x_eq + dx)
        p = self.params.to_vector()
        idx = [layout.cl_states(self.params.ladrc.order).index(s) for s in self.state_names]
        out = np.empty_like(dx)
        for k, row in enumerate(full):
            out[k] = np.asarray(f(row, np.zeros(len(layout.CL_INPUTS)), 0.0, p)[0]).ravel()[idx]
        return out

    def decomposition_residual(self, dx) -> float:
        """max |rhs_true - rhs_model| / (1 + |rhs_true|) over rows dx: the form is exact."""
        t, m = self.rhs_true(dx), self.rhs_model(dx)
        return float(np.max(np.abs(t - m) / (1.0 + np.abs(t))))


def saturated_loop(params: Params, *, name: str = "", trim_point=None) -> SaturatedLoop:
    """The loop of ``params`` (K, LADRC, servos) flown about the level trim (default
    :func:`hssv_casadi.analysis.linear.trim.trim`, w = 0): delta_ff = the trim deflections,
    x_ref = [trim state, trim deflections]; its equilibrium and exact linear part.

    Raises ParameterError for a trim beyond the angle limits, or when no equilibrium is found.
    """
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    tp = trim_point if trim_point is not None else trim(params)
    u_t = np.asarray(tp.u, float)
    act = params.actuators
    dmax = act.delta_max
    if np.any(np.abs(u_t) >= dmax):
        raise ParameterError("trim deflections", np.degrees(u_t).tolist(),
                             f"inside the angle limit +-{math.degrees(dmax):g} deg")
    nx, nu = len(layout.PLANT_STATES), len(layout.INPUTS)
    order = params.ladrc.order
    names_cl = layout.cl_states(order)
    x_ref = np.concatenate([np.asarray(tp.x, float), u_t])
    p_lim = dataclasses.replace(_limited(params), delta_ff=tuple(u_t), x_ref=tuple(x_ref))
    p_ideal = _ideal(p_lim)
    f, jac = _cl_functions()
    pv = p_ideal.to_vector()
    lad = params.ladrc.enabled
    n = len(names_cl) if lad else nx + nu
    x = np.zeros(len(names_cl))
    x[:nx + nu] = x_ref
    v0 = np.zeros(len(layout.CL_INPUTS))
    scale = 1.0 + np.abs(np.asarray(f(np.zeros(len(names_cl)), v0, 0.0, pv)[0]).ravel()[:n])
    for _ in range(30):
        res = np.asarray(f(x, v0, 0.0, pv)[0]).ravel()[:n]
        if np.max(np.abs(res) / scale) <= 1e-13:
            break
        J = np.asarray(jac(x, pv)[0])[:n, :n]
        try:
            x[:n] -= np.linalg.solve(J, res)
        except np.linalg.LinAlgError:
            raise ParameterError("params", "a loop with a singular Jacobian at the trim",
                                 "a loop with an isolated equilibrium") from None
    else:
        raise ParameterError("params", f"loop with Newton residual {np.max(np.abs(res)):.3g}",
                             "a loop with an equilibrium near the trim")
    Jx, Jc, cmd = (np.asarray(a) for a in jac(x, pv))
    A = Jx[:n, :n].copy()
    Kv = Jc[:, :n].copy()
    om = np.full(nu, act.omega)
    E = np.zeros((nu, n))
    E[:, nx:nx + nu] = np.eye(nu)
    B_cmd = E.T * om
    col = np.zeros(n)
    col[:nx] = planing_column(params)
    C = np.zeros(n)
    C[layout.PLANT_STATES.index("w")] = 1.0
    w_eq = float(x[1])
    onset = params.vehicle.planing_onset_w
    cmd = np.asarray(cmd).ravel()
    v_eq = cmd - u_t        # 0 at the equilibrium (to rounding)
    lo = -dmax - u_t - v_eq
    hi = dmax - u_t - v_eq
    u0 = np.minimum(-lo, hi)
    x_eq = x[:n].copy()
    R_aw = np.zeros((n, len(layout.AW_ROWS)))
    if lad:   # the LESO's input row z_hat_p and disturbance estimate z_hat_{p+1}
        R_aw[nx + nu + order - 1, 0] = 1.0
        R_aw[nx + nu + order, 1] = 1.0
    aw = np.array(params.anti_windup, float)
    if not lad and np.any(aw != 0):
        raise ParameterError("Params.anti_windup", params.anti_windup,
                             "zero without an enabled LADRC (it acts on the LESO)")
    for a in (x_eq, A, Kv, B_cmd, E, om, u0, lo, hi, col, C, u_t, R_aw, aw):
        a.setflags(write=False)
    return SaturatedLoop(state_names=tuple(names_cl[:n]), x_eq=x_eq, A=A, Kv=Kv, B_cmd=B_cmd,
                         E=E, omega=om, u0=u0, angle_lo=lo, angle_hi=hi,
                         rate_max=np.full(nu, act.rate_max), B_planing=-col, C=C, w_eq=w_eq,
                         w_onset_margin=float(onset - abs(w_eq)), params=p_lim, trim_u=u_t,
                         name=name, R_aw=R_aw, aw=aw)
