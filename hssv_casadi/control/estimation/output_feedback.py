"""Sampled output-feedback controllers of every shipped design, as named CasADi Functions.

Each controller is ``hssv_ctrl_<kind>`` with inputs ``y`` (the suite's measurements), ``r``
([depth reference [m], its rate [m/s]]), ``xhat`` (the controller's state), ``pc`` (its
numbers, packed) and outputs ``u`` (the two servo commands [rad], held over the period) and
``xhat_next`` (the interface shared with the compiled loops and the flight-code export).
Kinds (docs/estimation.md §3):

``kf``    steady-state Kalman filter (DARE, :mod:`~hssv_casadi.analysis.sampled.kalman`) on the
          exact ZOH of the plant and servos, and the design's state feedback on the corrected
          estimate; xhat = the predicted x6 (6). Affine: also a :class:`LinearLaw`.
``tvkf``  the time-varying Kalman filter: xhat = [predicted x6 (6); its covariance, upper
          triangle by rows (21)].
``ekf``   the extended Kalman filter generated from the CasADi graph: the prediction is the
          nonlinear plant (planing) with the limited servos, RK4 over Ts in ``substeps`` steps,
          its Jacobian the exact CasADi Jacobian of that map; the measurement the sensors'
          CasADi expression and its Jacobian. xhat as tvkf.
``leso``  the LADRC designs: the LESO discretised exactly (ZOH of its linear dynamics with its
          inputs u and Y held) with the LADRC law and the static anti-windup on its LESO
          (docs/ladrc.md, docs/saturation.md §6), the inner state feedback on the kf estimate;
          xhat = [predicted x6 (6); z_hat (3)]. Affine (a LinearLaw) when the anti-windup is 0.

The law is the continuous loop's (docs/model.md §6), sampled: ``delta_cmd = delta_ff +
K (x6_hat - x_ref) + g_u u``; state-feedback designs follow a depth reference r by shifting
x_ref's depth by r[0] (none in the continuous loop: at r = 0 the same law); LADRC designs
take r as their LESO reference [r, r', 0], as the continuous loop does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...analysis.sampled.discretize import check_period, zoh
from ...analysis.sampled.kalman import SteadyKalman, require_observable, steady_state_kalman
from ...analysis.sampled.loop_analysis import LinearLaw
from ...analysis.sampled.sampled_plant import PROCESS_NOISE, SampledPlant, sampled_plant
from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.actuators import clip
from ...model.functions import build
from ...model.leso_ladrc import leso_matrices
from ...model.params import Params
from ...model import sampled_law
from ...model.sensors import SensorSuite, measurement
from ...runtime import sampled as runtime_sampled
from .. import controllers

KINDS = ("kf", "tvkf", "ekf", "leso")
#: Largest RK4 sub-step of the EKF's prediction [s]: omega_a h = 0.075 at 300 rad/s, an RK4
#: local error of (omega h)^5 / 120 = 2e-8 per sub-step on the servo (and far less on the
#: plant's slower modes).
EKF_MAX_SUBSTEP = 2.5e-4
NX = 6
N_TRI = NX * (NX + 1) // 2
_TRI = [(i, j) for i in range(NX) for j in range(i, NX)]


# -------------------------------------------------------------------------------------------
# the law, from a Controller


@dataclass(frozen=True)
class Law:
    """The numbers of a design's law (docs/model.md §6), as the sampled controller flies it."""

    name: str
    K: np.ndarray            # 2 x 6 over [x; delta]
    delta_ff: np.ndarray     # 2
    x_ref: np.ndarray        # 6
    ladrc_on: bool
    K_o: np.ndarray          # 3
    L_o: np.ndarray          # 3
    b: float
    c_y: np.ndarray          # 6
    g_u: np.ndarray          # 2
    aw: np.ndarray           # 2 x 4


def law_of(controller: controllers.Controller) -> Law:
    """The :class:`Law` of a :class:`~hssv_casadi.control.controllers.Controller`."""
    K = np.asarray(controller.K, dtype=float)
    if K.shape == (2, 4):
        K = np.hstack([K, np.zeros((2, 2))])
    if K.shape != (2, 6):
        raise ParameterError(f"{controller.name}.K", K.shape, "a 2x4 or 2x6 gain")
    lad = controller.ladrc
    if lad.order != 2:
        raise ParameterError("Ladrc.order", lad.order, "2 (the order the LESO is built for)")
    _, _, _, L_o, K_o = leso_matrices(lad.order, lad.b, lad.omega_c, lad.omega_o)
    return Law(controller.name, K, np.asarray(controller.delta_ff, float),
               np.asarray(controller.x_ref, float), bool(lad.enabled), np.asarray(K_o, float),
               np.asarray(L_o, float), float(lad.b), np.asarray(lad.output_row, float),
               np.asarray(lad.input_row, float), np.asarray(controller.anti_windup, float))


def leso_zoh(law: Law, Ts: float):
    """(Phi, Gu, GY, Gaw) of the LESO z_hat' = (A_o - L_o C_o) z_hat + B_o u + L_o Y + R_aw a,
    exactly sampled with u, Y and the anti-windup input a (2: into rows p-1 and p) held."""
    A_o, B_o, C_o, L_o, _ = leso_matrices(2, law.b, 1.0, 1.0)
    L_o = law.L_o.reshape(3, 1)
    F = A_o - L_o @ C_o
    R_aw = np.zeros((3, 2))
    R_aw[1, 0], R_aw[2, 1] = 1.0, 1.0
    Phi, G, _ = zoh(F, np.hstack([B_o, L_o, R_aw]), Ts)
    return Phi, G[:, 0], G[:, 1], G[:, 2:]


# -------------------------------------------------------------------------------------------
# packing


def _layout(kind: str, ny: int) -> tuple[tuple[str, tuple[int, int]], ...]:
    law = (("K", (2, 6)), ("delta_ff", (2, 1)), ("x_ref", (6, 1)))
    meas = (("C", (ny, 6)), ("y0", (ny, 1)))
    model = (("Ad", (6, 6)), ("Bd", (6, 2)), ("cd", (6, 1)))
    if kind == "kf":
        return model + meas + (("M", (6, ny)),) + law
    if kind == "tvkf":
        return model + meas + (("R", (ny, ny)), ("Qd", (6, 6))) + law
    if kind == "ekf":
        return (("p", (layout.N_PARAMS, 1)), ("Ts", (1, 1)), ("imu_arm", (1, 1)),
                ("R", (ny, ny)), ("Qd", (6, 6))) + law
    if kind == "leso":
        return model + meas + (("M", (6, ny)),) + law + (
            ("ladrc_on", (1, 1)), ("K_o", (3, 1)), ("c_y", (6, 1)), ("g_u", (2, 1)),
            ("Phi", (3, 3)), ("Gu", (3, 1)), ("GY", (3, 1)), ("Gaw", (3, 2)), ("aw", (2, 4)),
            ("limits", (3, 1)))
    raise ParameterError("estimator", kind, f"one of {KINDS}")


def pc_size(kind: str, ny: int) -> int:
    """Length of the pc vector of ``hssv_ctrl_<kind>`` reading ``ny`` measurements."""
    return sum(r * c for _, (r, c) in _layout(kind, ny))


def pack(kind: str, ny: int, values: dict) -> np.ndarray:
    """The pc vector: each named matrix of the kind's layout, column-major (CasADi's order)."""
    out = []
    for name, (r, c) in _layout(kind, ny):
        v = np.asarray(values[name], dtype=float).reshape(r, c) if np.size(values[name]) \
            == r * c else None
        if v is None or not np.all(np.isfinite(v)):
            raise ParameterError(f"pc[{name}]", np.shape(values[name]), f"{r} x {c} finite")
        out.append(v.ravel(order="F"))
    return np.concatenate(out)


def unpack(kind: str, ny: int, pc) -> dict:
    """The named matrices of a pc vector (numpy arrays or CasADi expressions)."""
    out, k = {}, 0
    for name, (r, c) in _layout(kind, ny):
        seg = pc[k:k + r * c]
        out[name] = ca.reshape(seg, r, c) if isinstance(pc, (ca.SX, ca.MX)) \
            else np.asarray(seg).reshape(r, c, order="F")
        k += r * c
    return out


def _tri_to_mat(v):
    P = ca.SX.zeros(NX, NX)
    for k, (i, j) in enumerate(_TRI):
        P[i, j] = v[k]
        P[j, i] = v[k]
    return P


def _mat_to_tri(P):
    return ca.vertcat(*[P[i, j] for (i, j) in _TRI])


def tri(P: np.ndarray) -> np.ndarray:
    """The upper triangle of a symmetric 6x6, by rows (21): the covariance part of xhat."""
    return np.array([P[i, j] for (i, j) in _TRI])


def untri(v) -> np.ndarray:
    """The symmetric 6x6 of :func:`tri`'s vector."""
    P = np.zeros((NX, NX))
    for k, (i, j) in enumerate(_TRI):
        P[i, j] = P[j, i] = v[k]
    return P


# -------------------------------------------------------------------------------------------
# the Functions


def _state_feedback(d, xf, r):
    ez = ca.DM([1.0, 0, 0, 0, 0, 0])
    return d["delta_ff"] + d["K"] @ (xf - d["x_ref"] - ez * r[0])


def _joseph(P, H, M, R):
    I_MH = ca.DM.eye(NX) - M @ H
    return I_MH @ P @ I_MH.T + M @ R @ M.T


def _ekf_model(substeps: int, names: tuple):
    """(x6, cmd, p, Ts, imu_arm) -> (x6 after Ts, its Jacobian), and x6 -> (h, dh/dx6)."""
    fn = build()["hssv_plant_rhs"]
    x6, cmd = ca.SX.sym("x6", NX), ca.SX.sym("cmd", 2)
    p, Ts, arm = ca.SX.sym("p", layout.N_PARAMS), ca.SX.sym("Ts"), ca.SX.sym("imu_arm")
    names_p = layout.param_names()
    om, dmax, rmax = (p[names_p.index(n)] for n in ("omega_a", "delta_max", "rate_max"))
    limits_on = p[names_p.index("limits_on")]

    def f6(x):
        delta = x[4:]
        target = ca.if_else(limits_on > 0.5, clip(cmd, -dmax, dmax), cmd)
        demand = om * (target - delta)
        rate = ca.if_else(limits_on > 0.5, clip(demand, -rmax, rmax), demand)
        return ca.vertcat(fn(x[:4], delta, p), rate)

    h = Ts / substeps
    x = x6
    for _ in range(substeps):
        k1 = f6(x)
        k2 = f6(x + 0.5 * h * k1)
        k3 = f6(x + 0.5 * h * k2)
        k4 = f6(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    F = ca.Function("ekf_predict", [x6, cmd, p, Ts], [x, ca.jacobian(x, x6)])
    xdot = fn(x6[:4], x6[4:], p)
    g = fn(ca.DM.zeros(4), ca.DM.zeros(2), p)[1]
    V = p[names_p.index("V")]
    y = measurement(names, x6[:4], x6[4:], xdot, V=V, g=g, imu_arm=arm)
    Hf = ca.Function("ekf_measure", [x6, p, arm], [y, ca.jacobian(y, x6)])
    return F, Hf


@lru_cache(maxsize=64)
def controller_function(kind: str, names: tuple, substeps: int = 1) -> ca.Function:
    """``hssv_ctrl_<kind>`` for the channels ``names`` (y in that order).

    Parameters
    ----------
    kind : {"kf", "tvkf", "ekf", "leso"}
        The estimator (module docstring).
    names : tuple of str
        The measurement's channels (:data:`hssv_casadi.model.sensors.CHANNELS`).
    substeps : int
        RK4 sub-steps of the EKF's prediction (ignored by the other kinds).

    Returns
    -------
    casadi.Function
        Inputs ``y`` (ny), ``r`` (2), ``xhat``, ``pc``; outputs ``u`` (2), ``xhat_next``.
    """
    ny = len(names)
    nxh = {"kf": NX, "leso": NX + 3, "tvkf": NX + N_TRI, "ekf": NX + N_TRI}[kind] \
        if kind in KINDS else None
    if nxh is None:
        raise ParameterError("estimator", kind, f"one of {KINDS}")
    y, r = ca.SX.sym("y", ny), ca.SX.sym("r", 2)
    xhat, pc = ca.SX.sym("xhat", nxh), ca.SX.sym("pc", pc_size(kind, ny))
    d = unpack(kind, ny, pc)
    xp = xhat[:NX]
    if kind in ("kf", "leso"):
        xf = xp + d["M"] @ (y - d["C"] @ xp - d["y0"])
    if kind == "kf":
        u = _state_feedback(d, xf, r)
        nxt = d["Ad"] @ xf + d["Bd"] @ u + d["cd"]
    elif kind == "leso":
        zhat = xhat[NX:]
        r_hat = ca.vertcat(r[0], r[1], 0.0)
        u_l = d["ladrc_on"] * ca.dot(d["K_o"], r_hat - zhat)
        u = d["delta_ff"] + d["K"] @ (xf - d["x_ref"]) + d["g_u"] * u_l
        Y = ca.dot(d["c_y"], xf)
        om, dmax, rmax = d["limits"][0], d["limits"][1], d["limits"][2]
        target = clip(u, -dmax, dmax)
        demand = om * (target - xf[4:])
        phi = ca.vertcat(u - target, demand - clip(demand, -rmax, rmax))
        a = d["aw"] @ phi
        zn = d["Phi"] @ zhat + d["Gu"] * u_l + d["GY"] * Y + d["Gaw"] @ a
        nxt = ca.vertcat(d["Ad"] @ xf + d["Bd"] @ u + d["cd"], zn)
    else:
        P = _tri_to_mat(xhat[NX:])
        if kind == "tvkf":
            H, yp = d["C"], d["C"] @ xp + d["y0"]
        else:
            F, Hf = _ekf_model(substeps, tuple(names))
            yp, H = Hf(xp, d["p"], d["imu_arm"])
        S = H @ P @ H.T + d["R"]
        M = ca.solve(S, H @ P).T
        xf = xp + M @ (y - yp)
        Pf = _joseph(P, H, M, d["R"])
        u = _state_feedback(d, xf, r)
        if kind == "tvkf":
            xn, Fx = d["Ad"] @ xf + d["Bd"] @ u + d["cd"], d["Ad"]
        else:
            xn, Fx = F(xf, u, d["p"], d["Ts"])
        Pn = Fx @ Pf @ Fx.T + d["Qd"]
        nxt = ca.vertcat(xn, _mat_to_tri(0.5 * (Pn + Pn.T)))
    return ca.Function(f"hssv_ctrl_{kind}", [y, r, xhat, pc], [u, nxt],
                       ["y", "r", "xhat", "pc"], ["u", "xhat_next"])


# -------------------------------------------------------------------------------------------
# a design's sampled controller


@dataclass(frozen=True)
class OutputFeedback:
    """A design's sampled output-feedback controller.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    design : str
        The design's name.
    function : casadi.Function
        ``hssv_ctrl_<kind>`` (the shared interface).
    pc : numpy.ndarray
        Its numbers.
    xhat0 : numpy.ndarray
        The initial controller state (the estimate at rest; for tvkf/ekf with the steady-state
        covariance).
    plant : SampledPlant
        The sampled model the filter was designed on.
    kalman : SteadyKalman
        The steady-state filter (the kf gain; the tvkf/ekf start from its covariance).
    law : Law
        The design's law.
    suite : SensorSuite
        The sensors.
    linear : LinearLaw or None
        The law as an affine map, when it is one (kf; leso without anti-windup).
    limits : tuple of float
        The servos' (omega [rad/s], delta_max [rad], rate_max [rad/s]) the anti-windup uses.
    """

    kind: str
    design: str
    function: ca.Function
    pc: np.ndarray
    xhat0: np.ndarray
    plant: SampledPlant
    kalman: SteadyKalman
    law: Law
    suite: SensorSuite
    linear: LinearLaw | None
    limits: tuple

    @property
    def Ts(self) -> float:
        """Controller period [s]."""
        return self.plant.Ts

    def step(self, y, r, xhat) -> tuple[np.ndarray, np.ndarray]:
        """(u, xhat_next) of one sample, numerically."""
        u, xn = self.function(np.asarray(y, float), np.asarray(r, float),
                              np.asarray(xhat, float), self.pc)
        return np.array(u).ravel(), np.array(xn).ravel()


def compiled(ctrl: OutputFeedback) -> runtime_sampled.SampledController:
    """The controller as the compiled loops fly it: ``hssv_ctrl_linear`` with the pc of its
    affine form (:func:`hssv_casadi.model.sampled_law.pack`: y0 = 0, Bu = 0, cx = the affine
    term), its rate and initial state.

    Raises
    ------
    ParameterError
        The law is not affine (tvkf, ekf, a LESO with anti-windup), or its state does not fit
        the compiled law (more than :data:`hssv_casadi.model.sampled_law.NXH_MAX` entries:
        the LADRC's 6 + 3).
    """
    lin = ctrl.linear
    if lin is None:
        raise ParameterError("estimator", ctrl.kind,
                             "an affine law for hssv_ctrl_linear (kf, or leso without "
                             "anti-windup); tvkf, ekf and the anti-windup are nonlinear")
    if lin.nxc > sampled_law.NXH_MAX or ctrl.plant.ny > sampled_law.NY_MAX:
        raise ParameterError(f"{ctrl.design} controller state", lin.nxc,
                             f"at most {sampled_law.NXH_MAX} entries (hssv_ctrl_linear's "
                             f"NXH_MAX)")
    pc = sampled_law.pack(ny=ctrl.plant.ny, nxh=lin.nxc, u0=lin.u0, Ac=lin.Ac, By=lin.By,
                          Br=lin.Br, Cu=lin.Cu, Dy=lin.Dy, Dr=lin.Dr, cx=lin.c)
    names = tuple(f"{n}_pred" for n in layout.FEEDBACK_STATES) + \
        tuple(f"zhat{i + 1}" for i in range(lin.nxc - NX))
    return runtime_sampled.SampledController(
        pc=pc, rate_hz=1.0 / ctrl.Ts, nxh=lin.nxc, kind="linear", xhat0=tuple(ctrl.xhat0),
        state_names=names, state_units=("-",) * lin.nxc,
        description=f"{ctrl.design}, {ctrl.kind}, {'+'.join(ctrl.plant.names)}")


def linear_law_of(function: ca.Function, pc: np.ndarray) -> LinearLaw:
    """The affine map of a controller Function that is affine in (y, r, xhat): its exact
    CasADi Jacobians at 0 and its value there."""
    y, r, x = (ca.SX.sym(n, function.size1_in(i)) for i, n in enumerate(("y", "r", "xhat")))
    u, xn = function(y, r, x, ca.DM(pc))
    J = ca.Function("J", [y, r, x], [ca.jacobian(xn, x), ca.jacobian(xn, y), ca.jacobian(xn, r),
                                     xn, ca.jacobian(u, x), ca.jacobian(u, y), ca.jacobian(u, r),
                                     u])
    z = [np.zeros(function.size1_in(i)) for i in range(3)]
    Ac, By, Br, c, Cu, Dy, Dr, u0 = (np.array(M) for M in J(*z))
    return LinearLaw(Ac, By, Br, c.ravel(), Cu, Dy, Dr, u0.ravel())


def output_feedback(design, suite: SensorSuite, kind: str = "kf", params: Params | None = None,
                    Ts: float | None = None, *, process_noise=PROCESS_NOISE,
                    substeps: int | None = None) -> OutputFeedback:
    """The sampled output-feedback controller of ``design`` reading ``suite``.

    Parameters
    ----------
    design : str or Controller
        A name of :data:`hssv_casadi.control.controllers.CONTROLLERS` (designed at
        ``params.vehicle``) or a Controller.
    suite : SensorSuite
        The sensors (R from its noise densities at Ts).
    kind : {"kf", "tvkf", "ekf", "leso"}
        The estimator; a LADRC design (its LADRC enabled) flies "leso" (its LESO) with the kf
        for its inner feedback, and "kf" is taken to mean that; "tvkf"/"ekf" are refused
        for it.
    params : Params, optional
        The vehicle and servos (default ``Params()``); its law is not used.
    Ts : float, optional
        Controller period [s] (default the suite's).
    process_noise : sequence of 4 float
        The filter's process-noise densities (:data:`~hssv_casadi.analysis.sampled.sampled_plant.PROCESS_NOISE`).
    substeps : int, optional
        The EKF's RK4 sub-steps (default: the smallest with a step <= :data:`EKF_MAX_SUBSTEP`).

    Returns
    -------
    OutputFeedback

    Raises
    ------
    UnobservableSuite
        The suite leaves a state unobservable (named).
    ParameterError
        An unknown design or kind, or a kind the design cannot fly.
    """
    params = params or Params()
    if kind not in KINDS:
        raise ParameterError("estimator", kind, f"one of {KINDS}")
    ctrl = controllers.by_name(design, params.vehicle) if isinstance(design, str) else design
    law = law_of(ctrl)
    if law.ladrc_on and kind == "kf":
        kind = "leso"
    if law.ladrc_on and kind != "leso":
        raise ParameterError("estimator", kind,
                             f"'leso' or 'kf' for the LADRC design {ctrl.name} (its LESO and "
                             f"the steady-state filter for its inner feedback)")
    if kind == "leso" and not law.ladrc_on:
        raise ParameterError("estimator", kind,
                             f"one of kf, tvkf, ekf for {ctrl.name}: it has no active LADRC")
    Ts = suite.Ts if Ts is None else check_period(Ts)
    plant = sampled_plant(params, suite, Ts, process_noise=process_noise)
    require_observable(plant, suite.name)
    kf = steady_state_kalman(plant, suite_name=suite.name)
    ny = plant.ny
    vals = {"Ad": plant.Ad, "Bd": plant.Bd, "cd": plant.cd, "C": plant.C, "y0": plant.y0,
            "M": kf.M, "R": plant.R, "Qd": plant.Qd, "K": law.K, "delta_ff": law.delta_ff,
            "x_ref": law.x_ref}
    n_sub = 1
    if kind == "ekf":
        n_sub = substeps or max(1, math.ceil(Ts / EKF_MAX_SUBSTEP - 1e-9))
        vals.update(p=params.to_vector(), Ts=Ts, imu_arm=suite.imu_arm)
    if kind == "leso":
        Phi, Gu, GY, Gaw = leso_zoh(law, Ts)
        act = params.actuators
        vals.update(ladrc_on=1.0, K_o=law.K_o, c_y=law.c_y, g_u=law.g_u, Phi=Phi, Gu=Gu,
                    GY=GY, Gaw=Gaw, aw=law.aw, limits=[act.omega, act.delta_max, act.rate_max])
    pc = pack(kind, ny, vals)
    fn = controller_function(kind, tuple(plant.names), n_sub)
    x_rest = np.concatenate([np.zeros(4), law.delta_ff])
    xhat0 = {"kf": x_rest, "leso": np.concatenate([x_rest, np.zeros(3)]),
             "tvkf": np.concatenate([x_rest, tri(kf.P)]),
             "ekf": np.concatenate([x_rest, tri(kf.P)])}[kind]
    affine = kind == "kf" or (kind == "leso" and not np.any(law.aw))
    lin = linear_law_of(fn, pc) if affine else None
    a = params.actuators
    return OutputFeedback(kind, ctrl.name, fn, pc, xhat0, plant, kf, law, suite, lin,
                             (a.omega, a.delta_max, a.rate_max))
