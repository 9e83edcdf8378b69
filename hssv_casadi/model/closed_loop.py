"""The closed loop: plant, servos, state feedback, LESO/LADRC, reference and disturbance.

State ``x_cl = [z, w, q, theta, delta_c, delta_f, zhat_1 .. zhat_{p+1}]``
(:func:`hssv_casadi.base.vectors.cl_states`); exogenous input ``v = [d_w, r, r_dot]`` added to the
internal disturbance pulse and reference (:data:`hssv_casadi.base.vectors.CL_INPUTS`).
"""

from __future__ import annotations

import casadi as ca

from ..base import vectors as layout
from . import actuators, leso_ladrc as ladrc, vehicle
from .coefficients import Coefficients


def reference_derivatives(t: ca.SX, c: Coefficients, count: int, phase=None) -> list:
    """[r, r', ..., r^(count-1)] of r(t) = step 1(t >= t_s) + A sin(omega t).

    ``phase = (sin(omega t), cos(omega t))`` when the caller has them (the RK4 step rotates
    them from stage to stage instead of calling sin and cos at every stage).
    """
    e = c.exo
    amp, om = e["r_sin_amp"], e["r_sin_omega"]
    sn, cs = phase if phase is not None else (ca.sin(om * t), ca.cos(om * t))
    out = []
    for k in range(count):
        # d^k/dt^k sin(omega t) = omega^k sin(omega t + k pi/2): cycles through sin, cos, -sin, -cos
        base = (sn, cs, -sn, -cs)[k % 4]
        val = amp * om**k * base
        if k == 0:
            val = val + ca.if_else(t >= e["r_step_time"], e["r_step"], 0.0)
        out.append(val)
    return out


def disturbance(t: ca.SX, c: Coefficients) -> ca.SX:
    """The pulse on w' [m/s^2]: amplitude on [start, start + width)."""
    e = c.exo
    on = ca.logic_and(t >= e["d_start"], t < e["d_start"] + e["d_width"])
    return ca.if_else(on, e["d_amp"], 0.0)


def closed_loop(x_cl: ca.SX, v: ca.SX, t: ca.SX, c: Coefficients, order: int, phase=None,
                z_delayed=None, held_cmd=None):
    """(x_cl', signals) with signals in :data:`hssv_casadi.base.vectors.SIGNALS` order.

    ``phase``: optional symbols (sin(omega t), cos(omega t)) of the reference sinusoid; when
    given, time derivatives through them are taken by the chain rule. ``z_delayed``: the
    cavitator's depth one cavity delay earlier (the cavity's memory, docs/envelope.md §5), or
    None (the memoryless immersion). ``held_cmd``: the servo command held by a sampled
    controller (docs/sensors.md §4): it replaces the command law, the LADRC's u is zero and the
    LESO states are frozen (the sampled controller's state lives outside the RK4).
    """
    nx, nu = len(layout.PLANT_STATES), len(layout.INPUTS)
    x = x_cl[:nx]
    delta = x_cl[nx:nx + nu]
    zhat = x_cl[nx + nu:]
    if zhat.numel() != order + 1:
        raise ValueError(f"x_cl has {x_cl.numel()} entries, expected {nx + nu + order + 1}")
    xf = ca.vertcat(x, delta)

    r = reference_derivatives(t, c, max(order, 2), phase)
    r[0] = r[0] + v[1]
    r[1] = r[1] + v[2]
    d_w = disturbance(t, c) + v[0]

    y = ca.dot(c.c_y, xf)
    if held_cmd is None:
        u_l = c.ladrc_on * ladrc.ladrc_law(zhat, r, c.K_o, order)
        # The command law: delta_cmd = delta_ff + K (x_f - x_ref) + g_u u (docs/model.md §6).
        # With delta_ff = 0 and x_ref = 0 (the defaults) every operation is exact, so results
        # are bit for bit those of the law K x_f + g_u u.
        cmd = c.delta_ff + c.K @ (xf - c.x_ref) + c.g_u * u_l
    else:
        u_l = ca.SX(0.0)
        cmd = held_cmd
    target, demand, rate = actuators.servo_parts(delta, cmd, c)
    applied = actuators.select(c.lag_on, delta, cmd)

    x_dot = vehicle.plant_rhs(x, applied, c, d_w, z_delayed)
    delta_dot = actuators.select(c.lag_on, rate, ca.DM.zeros(nu, 1))
    zhat_dot = ladrc.leso_rhs(zhat, y, u_l, c.b, c.L_o, order)
    # Static anti-windup (docs/saturation.md §6): the dead-zones of the angle and rate limits
    # fed into the LESO's input row and disturbance estimate; aw = 0 (default) adds exact zeros.
    phi = ca.vertcat(cmd - target, demand - rate)
    aw_in = c.aw @ phi
    zhat_dot = ca.vertcat(zhat_dot[:order - 1], zhat_dot[order - 1] + aw_in[0],
                          zhat_dot[order] + aw_in[1])
    if held_cmd is not None:    # the LESO frozen: the sampled controller is outside the RK4
        zhat_dot = ca.SX.zeros(order + 1, 1)
    x_cl_dot = ca.vertcat(x_dot, delta_dot, zhat_dot)

    # Without lag the applied angle is the command; its rate is d(cmd)/dt, exactly.
    if isinstance(c.lag_on, (int, float)) and c.lag_on > 0.5:
        cmd_dot = ca.DM.zeros(nu, 1)   # not used: the mode is fixed to "with lag"
    else:
        cmd_dot = ca.jtimes(cmd, x_cl, x_cl_dot) + ca.jacobian(cmd, t)
        if phase is not None:
            om = c.exo["r_sin_omega"]
            cmd_dot += ca.jacobian(cmd, phase[0]) * om * phase[1] \
                - ca.jacobian(cmd, phase[1]) * om * phase[0]
    applied_rate = actuators.select(c.lag_on, rate, cmd_dot)
    rate_demand = actuators.select(c.lag_on, demand, cmd_dot)
    fp, h = vehicle.planing_signals(x, c, z_delayed)
    signals = ca.vertcat(applied, applied_rate, rate_demand, cmd, fp, h, u_l, y, r[0], d_w)
    if signals.numel() != len(layout.SIGNALS):
        raise RuntimeError("internal: signals do not match layout.SIGNALS")
    return x_cl_dot, signals
