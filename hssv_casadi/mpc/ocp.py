"""The MPC's optimal control problem, built from the project's own symbolic graphs (docs/mpc.md).

States ``x = [z, w, q, theta, delta_c, delta_f]`` (the plant and its servos), input
``delta_cmd`` (2) plus one slack ``s`` of the soft transom constraint, multiple shooting with
RK4 (``M`` sub-steps a period) over ``hssv_plant_rhs`` (rigid body with the planing force,
docs/model.md §3-4) and the servo lag ``omega_a (c - delta)`` (docs/model.md §5) without its
clip: the limits are constraints of the OCP instead.

The command seen by the servos is ``c = v + K_in ([x] - x_t)`` with the decision ``v``: ``K_in``
is zero for pure MPC (``c = v``, the held ``delta_ff`` of the compiled loop) and the inner
rate-penalised LQR for the cascade (the MPC choosing the feed-forward of the inner loop; with
the inner loop's set point at the trim ``x_t`` this is the same as choosing its reference).

Decision vector (the order fatrop's structure detection and HPIPM need)::

    w = [x_0, u_0, x_1, u_1, ..., x_{N-1}, u_{N-1}, x_N],   u_k = [v_k (2), s_k (1)]

Constraints, stage by stage: the gap-closing ``x_{k+1} - F(x_k, u_k) = 0`` then the path rows
of stage k::

    -rate_max' <= omega_a (c_k - delta_k) <= rate_max'      (rate limit, hard, linear)
    -delta_max' <= c_k <= delta_max'                        (command angle, hard, linear)
    w_k - s_k <= w_soft,  -w_k - s_k <= w_soft,  s_k >= 0   (transom off the cavity wall, soft)

and bounds ``|delta_k| <= delta_max`` (k >= 1), ``x_0`` fixed to the measurement. ``'`` marks
the limits backed off by :data:`LIMIT_BACKOFF` (the plant's own limits are not reached even at
the solver's tolerance). Cost: least squares on ``z - z_ref``, w, q, theta, the servo rates and
``c - c_trim``, plus the exact L1 penalty ``rho s_k``, plus ``(x_N - x_t)' P (x_N - x_t)`` with
P from the discrete LQR of the linearisation at the trim (exact CasADi Jacobians).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg

from .. import layout, validation
from ..analysis.linearize import plant_jacobians
from ..analysis.trim import trim
from ..errors import ParameterError
from ..functions import build, rk4
from ..params import Params

NX = 6          # [z, w, q, theta, delta_c, delta_f]
NV = 2          # delta_cmd (or the inner loop's feed-forward)
NU = NV + 1     # plus the slack of the soft transom constraint
NG_PATH = 6     # 2 rate rows, 2 command-angle rows, 2 soft |w| rows (pure MPC: 4, the angle
                # rows are then bounds on v)
#: Relative back-off of the angle and rate limits inside the OCP.
LIMIT_BACKOFF = 1.0e-3
#: The soft |w| bound as a fraction of the planing onset (Vehicle.planing_onset_w).
W_SOFT_FRACTION = 0.9
#: RK4 sub-steps per period in the prediction (structural: part of the compiled stage map).
SUBSTEPS = 2
#: The stage function's parameter vector theta = [p (raw), K_in (12, row-major), Ts, x_t (6),
#: d (2)]: d is the estimated disturbance on [w', q'] (offset-free MPC), x_t the target.
N_THETA_CONST = layout.N_PARAMS + 12 + 1
N_STAGE_PARAMS = N_THETA_CONST + NX + 2


@dataclass(frozen=True, kw_only=True)
class Weights:
    """Stage weights (SI, radians) of the least-squares cost, and the L1 penalty."""

    z: float = 1.0e3
    """On (z - z_ref)^2 [1/m^2]."""
    w: float = 10.0
    q: float = 1.0
    theta: float = 1.0e3
    rate: float = 1.0e-3
    """On each servo rate^2 [per (rad/s)^2]."""
    cmd: float = 1.0
    """On (c - c_trim)^2 [per rad^2]."""
    slack_l1: float = 1.0e4
    """Exact L1 penalty on the slack of the soft |w| constraint [per m/s]."""
    slack_l2: float = 1.0e-2
    """A small quadratic weight on the slack (keeps the QP Hessian positive definite)."""

    def __post_init__(self) -> None:
        for name in ("z", "w", "q", "theta", "rate", "cmd", "slack_l1", "slack_l2"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise ParameterError(f"mpc.Weights.{name}", v, "a finite number >= 0")
        if self.cmd <= 0 and self.rate <= 0:
            raise ParameterError("mpc.Weights.cmd", self.cmd,
                                 "> 0 when the rate weight is 0 (a positive input weight)")


def _check_int(name, v, lo, hi):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not lo <= v <= hi:
        raise ParameterError(name, v, f"an integer from {lo} to {hi}")
    return int(v)


def _check_period(v):
    # a real number only (validation.real: a string, bool or complex is refused, not coerced)
    f = validation.real("mpc period", v, "a period from 1e-4 s to 0.05 s")
    if not 1.0e-4 <= f <= 0.05:
        raise ParameterError("mpc period", v, "a period from 1e-4 s to 0.05 s")
    return f


# --- the symbolic stage map --------------------------------------------------------------
def stage_function(substeps: int = SUBSTEPS) -> ca.Function:
    """F(x[6], v[2], theta) -> x_next over one period Ts, from ``hssv_plant_rhs`` (plus the
    disturbance estimate d on w' and q') and the servo lag (no clip), with the command
    ``c = v + K_in (x - x_t)``; theta = [p, K_in (row-major 2x6), Ts, x_t, d]."""
    plant = build()["hssv_plant_rhs"]
    x = ca.SX.sym("x", NX)
    v = ca.SX.sym("v", NV)
    th = ca.SX.sym("theta", N_STAGE_PARAMS)
    p = th[:layout.N_PARAMS]
    K = ca.reshape(th[layout.N_PARAMS:layout.N_PARAMS + 12], NX, NV).T
    ts = th[layout.N_PARAMS + 12]
    xt = th[N_THETA_CONST:N_THETA_CONST + NX]
    dist = th[N_THETA_CONST + NX:N_THETA_CONST + NX + 2]
    omega = p[layout.param_names().index("omega_a")]

    def f(xx, _t, _stage):
        c = v + K @ (xx - xt)
        delta = xx[4:6]
        xd = plant(xx[:4], delta, p) + ca.vertcat(0.0, dist, 0.0)
        return ca.vertcat(xd, omega * (c - delta)), 0

    xn = x
    h = ts / substeps
    for _ in range(substeps):
        xn, _ = rk4(f, xn, 0.0, h)
    return ca.Function("hssv_mpc_stage", [x, v, th], [xn], ["x", "v", "theta"], ["x_next"])


def stage_jacobian_function(substeps: int = SUBSTEPS) -> ca.Function:
    """(x, v, theta) -> (x_next, A = dF/dx, B = dF/dv, d = A x + B v - x_next): the QP data
    of one stage (the gap row of the linearised dynamics is A x_k + B v_k - x_{k+1} = d)."""
    F = stage_function(substeps)
    x = ca.SX.sym("x", NX)
    v = ca.SX.sym("v", NV)
    th = ca.SX.sym("theta", N_STAGE_PARAMS)
    xn = F(x, v, th)
    A = ca.densify(ca.jacobian(xn, x))
    B = ca.densify(ca.jacobian(xn, v))
    xn, A, B, d = ca.cse([xn, A, B, A @ x + B @ v - xn])
    return ca.Function("hssv_mpc_stage_jac", [x, v, th], [xn, A, B, d],
                       ["x", "v", "theta"], ["x_next", "A", "B", "d"])


# --- the problem for given parameters ------------------------------------------------------
@dataclass(frozen=True)
class OcpData:
    """Numbers of one OCP instance (everything but the measured state)."""

    N: int
    Ts: float
    params: Params
    K_in: np.ndarray          # (2, 6)
    x_trim: np.ndarray        # (6,) [z_ref, 0, 0, 0, delta_trim]
    c_trim: np.ndarray        # (2,) servo command at the trim
    v_trim: np.ndarray        # (2,) decision at the trim
    theta: np.ndarray         # stage parameters
    weights: Weights
    P: np.ndarray             # terminal weight (6, 6)
    H: np.ndarray             # dense (nw, nw) cost Hessian
    c: np.ndarray             # (nw,) linear cost
    lbw: np.ndarray
    ubw: np.ndarray
    G_path: np.ndarray        # (NG_PATH, NX + NU) path rows of one stage over [x_k, u_k]
    lbg_path: np.ndarray
    ubg_path: np.ndarray
    w_soft: float
    u_trim0: np.ndarray = None    # (2,) the trim without disturbance
    B_wq_inv: np.ndarray = None   # (2, 2) inverse of d[w', q']/d delta at the trim
    cost_map: np.ndarray = None   # (nw, 8): c = c0 + cost_map @ [x_t; v_t]
    c0: np.ndarray = None
    path_map: np.ndarray = None   # (NG_PATH, 6): path bounds = lbg0/ubg0 + path_map @ x_t
    lbg0: np.ndarray = None
    ubg0: np.ndarray = None
    extra: dict = field(default_factory=dict)

    def target(self, d=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """(x_t, v_t): the steady state at the depth target under the constant disturbance d
        on [w', q'] (the plant is affine in delta: the trim moves by -B_wq^-1 d), the
        command kept within 90 % of the angle limit."""
        c_t = self.u_trim0 - self.B_wq_inv @ np.asarray(d, float)
        lim = 0.9 * self.params.actuators.delta_max
        c_t = np.clip(c_t, -lim, lim)
        return np.concatenate([[self.x_trim[0], 0.0, 0.0, 0.0], c_t]), c_t.copy()

    def theta_for(self, x_t, d) -> np.ndarray:
        return np.concatenate([self.theta[:N_THETA_CONST], x_t, d])

    @property
    def ng_path(self) -> int:
        """Path rows a stage (6; 4 for pure MPC, whose angle rows are bounds)."""
        return self.G_path.shape[0]

    @property
    def nw(self) -> int:
        return (self.N + 1) * NX + self.N * NU

    def x_index(self, k: int) -> slice:
        s = k * (NX + NU)
        return slice(s, s + NX)

    def u_index(self, k: int) -> slice:
        s = k * (NX + NU) + NX
        return slice(s, s + NU)


def _cost_rows(params: Params, K_in: np.ndarray, wt: Weights):
    """Residual r = Cx (x - x_t) + Dv (v - v_t) over one stage (all linear)."""
    omega = params.actuators.omega
    Cx = np.zeros((8, NX))
    Dv = np.zeros((8, NV))
    for i, (name, val) in enumerate((("z", wt.z), ("w", wt.w), ("q", wt.q),
                                     ("theta", wt.theta))):
        Cx[i, i] = math.sqrt(val)
    # rates: omega (c - delta), c - c_t = (v - v_t) + K_in (x - x_t); delta - delta_t
    sr, sc = math.sqrt(wt.rate), math.sqrt(wt.cmd)
    E = np.zeros((NV, NX))
    E[:, 4:6] = np.eye(2)
    Cx[4:6] = sr * omega * (K_in - E)
    Dv[4:6] = sr * omega * np.eye(2)
    Cx[6:8] = sc * K_in
    Dv[6:8] = sc * np.eye(2)
    return Cx, Dv


def build_ocp(params: Params, *, N: int = 20, Ts: float = 5.0e-3, K_in=None,
              z_ref: float = 0.0, weights: Weights | None = None,
              substeps: int = SUBSTEPS, backoff: float = LIMIT_BACKOFF,
              w_soft: float | None = None) -> OcpData:
    """The OCP's numbers for ``params`` (the prediction model) and a depth target ``z_ref``.

    Raises ParameterError for a bad horizon, period or weight, and when the trim is beyond
    the angle limits (no feasible steady state).
    """
    N = _check_int("mpc horizon", N, 2, 200)
    Ts = _check_period(Ts)
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    weights = weights or Weights()
    if not isinstance(weights, Weights):
        raise ParameterError("mpc weights", weights, "a hssv_casadi.mpc.Weights")
    try:
        z_ref = float(z_ref)
    except (TypeError, ValueError):
        raise ParameterError("z_ref", z_ref, "a depth [m]") from None
    if not math.isfinite(z_ref):
        raise ParameterError("z_ref", z_ref, "a finite depth [m]")
    K_in = np.zeros((NV, NX)) if K_in is None else np.asarray(K_in, float)
    if K_in.shape != (NV, NX) or not np.all(np.isfinite(K_in)):
        raise ParameterError("mpc K_in", K_in, "a finite 2x6 gain")
    a = params.actuators
    tp = trim(params)
    if not tp.within_limits:
        raise ParameterError("params", "trim beyond the angle limits",
                             f"a vehicle whose level trim ({np.degrees(tp.u)} deg) is within "
                             f"+-{math.degrees(a.delta_max):g} deg")
    x_trim = np.concatenate([[z_ref, 0.0, 0.0, 0.0], tp.u])
    c_trim = np.array(tp.u, float)
    v_trim = c_trim.copy()  # K_in (x_t - x_t) = 0
    theta = np.concatenate([params.to_vector(), K_in.ravel(), [Ts], x_trim, [0.0, 0.0]])

    # terminal weight: discrete LQR of the stage map linearised at the trim
    J = stage_jacobian_function(substeps)
    xn, A, B, _ = (np.array(m) for m in J(x_trim, v_trim, theta))
    if np.max(np.abs(xn.ravel() - x_trim)) > 1e-9 * max(1.0, abs(z_ref)):
        raise RuntimeError("internal: the trim is not a fixed point of the stage map")
    Cx, Dv = _cost_rows(params, K_in, weights)
    Qd, Rd, Sd = Ts * Cx.T @ Cx, Ts * Dv.T @ Dv, Ts * Cx.T @ Dv
    try:
        P = scipy.linalg.solve_discrete_are(A, B, Qd, Rd, s=Sd)
    except (np.linalg.LinAlgError, ValueError) as exc:   # no stabilising solution
        raise ParameterError("params", "no LQR terminal cost",
                             f"a vehicle whose prediction linearised at the trim has a "
                             f"stabilising discrete LQR (scipy: {exc})") from None
    if not np.all(np.isfinite(P)):
        raise ParameterError("params", "no LQR terminal cost", "a vehicle whose prediction "
                             "linearised at the trim has a finite discrete LQR solution")
    P = 0.5 * (P + P.T)

    nw = (N + 1) * NX + N * NU
    H = np.zeros((nw, nw))
    c = np.zeros(nw)
    stride = NX + NU
    for k in range(N):
        ix = slice(k * stride, k * stride + NX)
        iv = slice(k * stride + NX, k * stride + NX + NV)
        isl = k * stride + NX + NV
        H[ix, ix] += 2 * Qd
        H[iv, iv] += 2 * Rd
        H[ix, iv] += 2 * Sd
        H[iv, ix] += 2 * Sd.T
        # linear terms of (x - x_t), (v - v_t)
        c[ix] += -2 * (Qd @ x_trim + Sd @ v_trim)
        c[iv] += -2 * (Rd @ v_trim + Sd.T @ x_trim)
        H[isl, isl] += 2 * Ts * weights.slack_l2
        c[isl] += Ts * weights.slack_l1
    ixN = slice(N * stride, N * stride + NX)
    H[ixN, ixN] += 2 * P
    c[ixN] += -2 * P @ x_trim
    # c is affine in the target: c = c0 + cost_map [x_t; v_t]
    cost_map = np.zeros((nw, NX + NV))
    for k in range(N):
        ix = slice(k * stride, k * stride + NX)
        iv = slice(k * stride + NX, k * stride + NX + NV)
        cost_map[ix, :NX] = -2 * Qd
        cost_map[ix, NX:] = -2 * Sd
        cost_map[iv, :NX] = -2 * Sd.T
        cost_map[iv, NX:] = -2 * Rd
    cost_map[ixN, :NX] = -2 * P
    c0 = c - cost_map @ np.concatenate([x_trim, v_trim])
    _, Bp = plant_jacobians(params, tp.x, tp.u)
    try:
        B_wq_inv = np.linalg.inv(Bp[1:3, :])
    except np.linalg.LinAlgError:
        raise ParameterError("params", "servos without authority on w', q'",
                             "a vehicle whose fin and cavitator move w' and q' independently "
                             "(the offset-free target needs B_wq invertible)") from None

    if not (isinstance(backoff, (int, float)) and 0.0 <= backoff < 0.5):
        raise ParameterError("mpc backoff", backoff, "a fraction in [0, 0.5)")
    dmax = a.delta_max * (1 - backoff)
    rmax = a.rate_max * (1 - backoff)
    lbw = np.full(nw, -np.inf)
    ubw = np.full(nw, np.inf)
    for k in range(N + 1):
        s = k * stride
        if k >= 1:
            lbw[s + 4:s + 6] = -a.delta_max
            ubw[s + 4:s + 6] = a.delta_max
        if k < N:
            lbw[s + NX + NV] = 0.0
    if w_soft is None:
        w_soft = W_SOFT_FRACTION * params.vehicle.planing_onset_w
    elif not (isinstance(w_soft, (int, float)) and math.isfinite(w_soft) and w_soft > 0):
        raise ParameterError("mpc transom_w_max", w_soft, "a speed > 0 [m/s] or None")
    omega = a.omega
    G = np.zeros((NG_PATH, NX + NU))
    E = np.zeros((NV, NX))
    E[:, 4:6] = np.eye(2)
    G[0:2, :NX] = omega * (K_in - E)
    G[0:2, NX:NX + NV] = omega * np.eye(2)
    G[2:4, :NX] = K_in
    G[2:4, NX:NX + NV] = np.eye(2)
    G[4, 1], G[4, NX + NV] = 1.0, -1.0     # w - s <= w_soft
    G[5, 1], G[5, NX + NV] = 1.0, 1.0      # w + s >= -w_soft
    Kxt = K_in @ x_trim
    lbg = np.array([-rmax, -rmax, -dmax + Kxt[0], -dmax + Kxt[1], -np.inf, -w_soft])
    ubg = np.array([rmax, rmax, dmax + Kxt[0], dmax + Kxt[1], w_soft, np.inf])
    # the rows use c = v + K_in x - K_in x_t: G x holds v + K_in x, hence the shift by K_in x_t
    # in the angle rows; the rate row omega (c - delta) likewise
    lbg[0:2] = -rmax + omega * Kxt
    ubg[0:2] = rmax + omega * Kxt
    path_map = np.zeros((NG_PATH, NX))
    path_map[0:2] = omega * K_in
    path_map[2:4] = K_in
    lbg0, ubg0 = lbg - path_map @ x_trim, ubg - path_map @ x_trim
    if not np.any(K_in):
        # pure MPC: c = v, the angle rows are bounds on v (a smaller QP)
        keep = [0, 1, 4, 5]
        G, lbg, ubg = G[keep], lbg[keep], ubg[keep]
        path_map, lbg0, ubg0 = path_map[keep], lbg0[keep], ubg0[keep]
        for k in range(N):
            s = k * stride + NX
            lbw[s:s + NV] = -dmax
            ubw[s:s + NV] = dmax
    return OcpData(N=N, Ts=Ts, params=params, K_in=K_in, x_trim=x_trim, c_trim=c_trim,
                   v_trim=v_trim, theta=theta, weights=weights, P=P, H=H, c=c, lbw=lbw,
                   ubw=ubw, G_path=G, lbg_path=lbg, ubg_path=ubg, w_soft=w_soft,
                   u_trim0=c_trim.copy(), B_wq_inv=B_wq_inv, cost_map=cost_map, c0=c0,
                   path_map=path_map, lbg0=lbg0, ubg0=ubg0,
                   extra={"substeps": substeps, "backoff": backoff})


def initial_guess(ocp: OcpData, x0) -> np.ndarray:
    """The trim everywhere, x_0 = the measurement (a cold start)."""
    w = np.zeros(ocp.nw)
    for k in range(ocp.N + 1):
        w[ocp.x_index(k)] = ocp.x_trim
        if k < ocp.N:
            w[ocp.u_index(k)] = np.concatenate([ocp.v_trim, [0.0]])
    w[ocp.x_index(0)] = x0
    return w


def shift(ocp: OcpData, w: np.ndarray) -> np.ndarray:
    """The plan moved one period on: stage k takes stage k+1's values, the last repeats."""
    out = np.empty_like(w)
    stride = NX + NU
    out[:-stride - NX] = w[stride:-NX]
    out[-stride - NX:-NX - NU] = w[-NX:]              # x_{N-1} <- x_N
    out[-NX - NU:-NX] = w[-NX - NU:-NX]               # u_{N-1} <- u_{N-1}
    out[-NX:] = w[-NX:]                               # x_N <- x_N
    return out


def command(ocp: OcpData, w: np.ndarray) -> np.ndarray:
    """The first decision v_0 of a plan."""
    return w[ocp.u_index(0)][:NV].copy()


def constraint_violation(ocp: OcpData, w: np.ndarray, F: ca.Function | None = None) -> dict:
    """Largest violation of each constraint family on a plan (0 when all hold), with the
    nonlinear (RK4) dynamics of the prediction model."""
    F = F or stage_function(ocp.extra.get("substeps", SUBSTEPS))
    gap = path = bound = 0.0
    for k in range(ocp.N):
        xk, uk = w[ocp.x_index(k)], w[ocp.u_index(k)]
        xn = np.array(F(xk, uk[:NV], ocp.theta)).ravel()
        gap = max(gap, float(np.max(np.abs(w[ocp.x_index(k + 1)] - xn))))
        r = ocp.G_path @ np.concatenate([xk, uk])
        path = max(path, float(np.max(np.maximum(ocp.lbg_path - r, r - ocp.ubg_path))))
    bound = float(np.max(np.maximum(ocp.lbw - w, w - ocp.ubw)))
    return {"dynamics": gap, "path_rows": max(path, 0.0), "bounds": max(bound, 0.0)}
