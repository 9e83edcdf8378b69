"""The shipped designs as sampled controller Functions ``hssv_ctrl_<kind>`` (docs/flight-code.md §2).

Every Function has the interface the exporter is generic over: inputs ``y`` (measurements),
``r`` (depth reference [m], its rate [m/s]), ``xhat`` (controller state), ``pc`` (the flat
parameters); outputs ``u`` (the servo commands [rad], held over one period) and ``xhat_next``.

Two kinds, built from the shipped continuous designs of :mod:`hssv_casadi.control.controllers`:

``hssv_ctrl_sf``     the state feedback ``u = delta_ff + K (x_c - x_ref - r e_z)`` on the
                     current estimate ``x_c`` of ``[x; delta]`` from a steady-state Kalman
                     filter on the 6-state model (the exact Jacobians at the level trim,
                     discretised with a zero-order hold over the period);
``hssv_ctrl_ladrc``  the same filter and inner ``K``, plus the LADRC with its LESO discretised
                     (zero-order hold, the observer's poles at ``exp(-omega_o Ts)``) and the
                     LESO's static anti-windup from the dead-zones of the servo limits.

The measurements are :data:`MEASURED` (a depth sensor, a rate gyro, an attitude estimate and
the two servo angles); ``w`` is not measured, the filter estimates it. The reference enters the
state feedback as the depth set point; in the LADRC it is the LESO's reference, as in the
continuous loop (docs/model.md §6), and the inner ``K`` regulates about ``x_ref``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import scipy.linalg

from ..analysis.linear.linearize import plant_jacobians
from ..analysis.linear.trim import trim
from ..base import vectors as layout
from ..base.errors import ParameterError
from ..control.controllers import Controller
from ..model import actuators, vehicle
from ..model.actuators import clip
from ..model.coefficients import derive, unpack
from ..model.functions import rk4
from ..model.leso_ladrc import leso_matrices
from ..model.params import Params
from .export import Block

#: The measured entries of [z, w, q, theta, delta_c, delta_f].
MEASURED = ("z", "q", "theta", "delta_c", "delta_f")
#: Default controller period [s]: ten plant steps of the project's loops (dt = 1e-4 s).
DEFAULT_PERIOD = 1.0e-3
#: Process noise of the Kalman design, a standard deviation per sqrt(s) on each state's rate
#: [z, w, q, theta, delta_c, delta_f] (w' and q' carry the unmodelled planing and the
#: disturbance; the servos are trusted).
PROCESS_NOISE = (0.01, 0.1, 0.1, 0.01, 10.0, 10.0)
#: Measurement noise standard deviations [m, rad/s, rad, rad, rad] over :data:`MEASURED`.
MEASUREMENT_NOISE = (0.01, 0.005, 0.001, 0.001, 0.001)


@dataclass(frozen=True)
class SampledDesign:
    """A controller Function with what the exporter and the loops need around it."""

    name: str
    fn: ca.Function
    blocks: tuple
    xhat0: np.ndarray
    period: float
    measure: np.ndarray
    description: str = ""
    y_names: tuple = MEASURED
    xhat_names: tuple = field(default_factory=tuple)
    measure_fn: ca.Function | None = None
    """The noise-free measurement x_f -> y when it is not the selection ``measure``."""

    def measurement(self) -> ca.Function:
        """``hssv_measure``: x_f[6] -> y (``measure_fn``, or the selection rows ``measure``)."""
        if self.measure_fn is not None:
            return self.measure_fn
        x = ca.SX.sym("x_f", 6)
        return ca.Function("hssv_measure", [x], [ca.DM(self.measure) @ x], ["x_f"], ["y"])

    @property
    def pc(self) -> np.ndarray:
        """The flat parameter vector, blocks in order."""
        return np.concatenate([np.ravel(b.values) for b in self.blocks])


def _zoh(A: np.ndarray, B: np.ndarray, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * Ts)
    return E[:n, :n], E[:n, n:]


def _model(params: Params, Ts: float):
    """(Ad, Bd, xf_t, cmd_t) of [x; delta] with the servo lag, at the level trim."""
    t = trim(params)
    x_t, u_t = np.asarray(t.x, float), np.array([t.delta_c, t.delta_f], float)
    A, B = plant_jacobians(params, x_t, u_t)
    om = params.actuators.omega
    A6 = np.block([[A, B], [np.zeros((2, 4)), -om * np.eye(2)]])
    B6 = np.vstack([np.zeros((4, 2)), om * np.eye(2)])
    Ad, Bd = _zoh(A6, B6, Ts)
    return Ad, Bd, np.concatenate([x_t, u_t]), u_t


def _kalman(Ad: np.ndarray, C: np.ndarray, Ts: float) -> np.ndarray:
    """The steady-state filter gain M (current estimate x_c = x_p + M (y - C x_p))."""
    Q = np.diag(np.square(PROCESS_NOISE)) * Ts
    R = np.diag(np.square(MEASUREMENT_NOISE))
    P = scipy.linalg.solve_discrete_are(Ad.T, C.T, Q, R)
    return P @ C.T @ np.linalg.inv(C @ P @ C.T + R)


def _leso(order: int, b: float, omega_o: float, Ts: float):
    """(Phi, Gamma, L_d) of the LESO: zero-order hold of (A_o, B_o), the predictor gain
    placing every pole of Phi - L_d C at exp(-omega_o Ts) (Ackermann)."""
    n = order + 1
    A_o = np.eye(n, k=1)
    B_o = np.zeros((n, 1))
    B_o[order - 1, 0] = b
    Phi, Gam = _zoh(A_o, B_o, Ts)
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    beta = np.exp(-omega_o * Ts)
    coeffs = np.poly(np.full(n, beta))
    pPhi = sum(c * np.linalg.matrix_power(Phi, n - i) for i, c in enumerate(coeffs))
    O = np.vstack([C @ np.linalg.matrix_power(Phi, i) for i in range(n)])
    e = np.zeros(n)
    e[-1] = 1.0
    return Phi, Gam.ravel(), pPhi @ np.linalg.solve(O, e)


#: RK4 steps of the prediction over one period (the plant's own loop takes Ts / 1e-4).
PREDICTION_STEPS = 1


def predict(xf, cmd, c, Ts: float, steps: int = PREDICTION_STEPS):
    """[x; delta] one period on: RK4 of the project's plant with the planing force and of the
    servos with both limits, the command held (the filter's prediction)."""
    def f(xx, tt, stage):
        _, rate = actuators.servo(xx[4:], cmd, c)
        applied = actuators.select(c.lag_on, xx[4:], cmd)
        return ca.vertcat(vehicle.plant_rhs(xx[:4], applied, c),
                          actuators.select(c.lag_on, rate, ca.DM.zeros(2, 1))), None
    h = Ts / steps
    for _ in range(steps):
        xf, _ = rk4(f, xf, 0.0, h)
    return xf


def sampled_design(controller: Controller, params: Params | None = None,
                   period: float = DEFAULT_PERIOD) -> SampledDesign:
    """The sampled controller Function of ``controller`` at ``period`` [s].

    Parameters
    ----------
    controller : Controller
        A shipped design (:func:`hssv_casadi.control.controllers.by_name`) or a gain file's.
    params : Params, optional
        The vehicle and servos it is designed for (default ``Params()``).
    period : float, optional
        The controller period [s], 1e-4 to 0.05.

    Returns
    -------
    SampledDesign
        ``hssv_ctrl_sf`` or ``hssv_ctrl_ladrc`` with its parameter blocks.
    """
    if not (isinstance(period, float) and 1e-4 <= period <= 0.05):
        raise ParameterError("period", period, "a float from 1e-4 s to 0.05 s")
    p = controller.params(params or Params())
    Ts = period
    Ad, _, xf_t, _ = _model(p, Ts)
    idx = [layout.FEEDBACK_STATES.index(s) for s in MEASURED]
    C = np.eye(6)[idx]
    M = _kalman(Ad, C, Ts)
    lad = p.ladrc
    blocks = [
        Block("K", p.gain, "state-feedback gain, 2 x 6 row-major [rad per SI unit]"),
        Block("delta_ff", np.asarray(p.delta_ff), "command feed-forward [rad]"),
        Block("x_ref", np.asarray(p.x_ref), "set point of [z, w, q, theta, delta_c, delta_f]"),
        Block("M", M, "the Kalman filter's gain, 6 x 5 row-major"),
        Block("plant", p.to_vector(), "the prediction model's parameters (vehicle, flow, "
              "servos and their limits) in the order of hssv_casadi.base.vectors.param_names"),
    ]
    y = ca.SX.sym("y", len(MEASURED))
    r = ca.SX.sym("r", 2)
    ladrc_on = lad.enabled
    if ladrc_on and lad.order != 2:
        raise ParameterError("Ladrc.order", lad.order, "2 (the reference gives r and r' only)")
    nz = lad.order + 1 if ladrc_on else 0
    xhat = ca.SX.sym("xhat", 6 + nz)
    if ladrc_on:
        Phi, Gam, Ld = _leso(lad.order, lad.b, lad.omega_o, Ts)
        K_o = leso_matrices(lad.order, lad.b, lad.omega_c, lad.omega_o)[4]
        blocks += [
            Block("Phi", Phi, "the LESO's discrete state matrix, 3 x 3 row-major"),
            Block("Gamma", Gam, "the LESO's discrete input column"),
            Block("L_d", Ld, "the LESO's predictor gain"),
            Block("K_o", K_o, "the LADRC gains K_o"),
            Block("c_y", np.asarray(lad.output_row), "the LESO's output row over [x; delta]"),
            Block("g_u", np.asarray(lad.input_row), "the LADRC command's input row"),
            Block("aw", np.asarray(p.anti_windup), "static anti-windup 2 x 4 [rows z_p, "
                  "z_p+1; columns angle dead-zones, rate dead-zones]"),
        ]
    sizes = [int(np.size(b.values)) for b in blocks]
    pc = ca.SX.sym("pc", sum(sizes))
    parts, off = {}, 0
    for b, n in zip(blocks, sizes):
        v = pc[off:off + n]
        shape = np.shape(b.values)
        parts[b.name] = ca.reshape(v, shape[1], shape[0]).T if len(shape) == 2 else v
        off += n
    xp = xhat[:6]
    xc = xp + parts["M"] @ (y - ca.DM(C) @ xp)
    c = unpack(derive(parts["plant"], 2), 2)
    dmax = c.delta_max
    if ladrc_on:
        zh = xhat[6:]
        K_o = parts["K_o"]
        r_hat = ca.vertcat(r[0], r[1], ca.DM.zeros(nz - 2, 1))
        u_l = ca.dot(K_o, r_hat - zh)
        cmd = parts["delta_ff"] + parts["K"] @ (xc - parts["x_ref"]) + parts["g_u"] * u_l
        target = clip(cmd, -dmax, dmax)
        demand = c.omega_a * (target - xc[4:6])
        rate = clip(demand, -c.rate_max, c.rate_max)
        aw_in = parts["aw"] @ ca.vertcat(cmd - target, demand - rate)
        Y = ca.dot(parts["c_y"], xc)
        zn = parts["Phi"] @ zh + parts["Gamma"] * u_l + parts["L_d"] * (Y - zh[0])
        zn = zn + Ts * ca.vertcat(ca.DM.zeros(nz - 2, 1), aw_in)
        kind = "ladrc"
    else:
        ref = ca.vertcat(r[0], ca.DM.zeros(5, 1))
        cmd = parts["delta_ff"] + parts["K"] @ (xc - parts["x_ref"] - ref)
        target = clip(cmd, -dmax, dmax)
        kind = "sf"
    xp_next = predict(xc, cmd, c, Ts)
    xn = ca.vertcat(xp_next, zn) if ladrc_on else xp_next
    u_out, xn = ca.cse([cmd, xn])
    fn = ca.Function(f"hssv_ctrl_{kind}", [y, r, xhat, pc], [u_out, xn],
                     ["y", "r", "xhat", "pc"], ["u", "xhat_next"])
    xhat0 = np.concatenate([xf_t, np.zeros(nz)])
    names = tuple(f"{s}_pred" for s in layout.FEEDBACK_STATES) \
        + tuple(f"zhat_{i + 1}" for i in range(nz))
    return SampledDesign(controller.name, fn, tuple(blocks), xhat0, Ts, C,
                         f"{controller.description}; sampled at Ts = {Ts:g} s, "
                         f"steady-state Kalman filter on [x; delta]", xhat_names=names)
