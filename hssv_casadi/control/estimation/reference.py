"""Plain numpy implementations of the sampled controllers (kf, tvkf, leso), written from the
equations of docs/estimation.md §3 and the design's matrices (not from the packed pc): the
reference the CasADi Functions ``hssv_ctrl_<kind>`` are tested against."""

from __future__ import annotations

import numpy as np

from .output_feedback import OutputFeedback, leso_zoh, untri, tri


def _sat(v, lim):
    return np.minimum(np.maximum(v, -lim), lim)


def reference_step(ctrl: OutputFeedback, y, r, xhat) -> tuple[np.ndarray, np.ndarray]:
    """(u, xhat_next) of ``ctrl`` by direct numpy (kinds kf, tvkf, leso)."""
    pl, law = ctrl.plant, ctrl.law
    y, r, xhat = (np.asarray(v, dtype=float) for v in (y, r, xhat))
    xp = xhat[:6]
    x_ref = law.x_ref.copy()
    if ctrl.kind in ("kf", "tvkf"):
        x_ref[0] += r[0]
    if ctrl.kind == "tvkf":
        P = untri(xhat[6:])
        S = pl.C @ P @ pl.C.T + pl.R
        M = P @ pl.C.T @ np.linalg.inv(S)
    else:
        M = ctrl.kalman.M
    innovation = y - pl.C @ xp - pl.y0
    xf = xp + M @ innovation
    u = law.delta_ff + law.K @ (xf - x_ref)
    if ctrl.kind == "leso":
        zhat = xhat[6:]
        u_l = law.K_o @ (np.array([r[0], r[1], 0.0]) - zhat)
        u = u + law.g_u * u_l
        Y = law.c_y @ xf
    xp_next = pl.Ad @ xf + pl.Bd @ u + pl.cd
    if ctrl.kind == "kf":
        return u, xp_next
    if ctrl.kind == "tvkf":
        I_MC = np.eye(6) - M @ pl.C
        Pf = I_MC @ P @ I_MC.T + M @ pl.R @ M.T
        Pn = pl.Ad @ Pf @ pl.Ad.T + pl.Qd
        return u, np.concatenate([xp_next, tri(0.5 * (Pn + Pn.T))])
    # leso: the anti-windup's dead-zones with the servo limits of the design's actuators
    omega, dmax, rmax = ctrl.limits
    target = _sat(u, dmax)
    demand = omega * (target - xf[4:])
    phi = np.concatenate([u - target, demand - _sat(demand, rmax)])
    aw_in = law.aw @ phi
    Phi, Gu, GY, Gaw = leso_zoh(law, ctrl.Ts)
    z_next = Phi @ zhat + Gu * u_l + GY * Y + Gaw @ aw_in
    return u, np.concatenate([xp_next, z_next])
