"""Rigid-body HSSV dynamics with the planing force (docs/model.md §3 and §4)."""

from __future__ import annotations

import casadi as ca

from .cavity import immersion, planing_force
from .coefficients import Coefficients


def transom_offset(x: ca.SX, c: Coefficients, z_delayed):
    """The transom's offset from the cavity centreline laid down by the cavitator one delay
    earlier, in body radii: (z + L theta - z(t - tau))/R (docs/envelope.md §5); None without
    the cavity's memory."""
    if z_delayed is None:
        return None
    return (x[0] + c.L * x[3] - z_delayed) * c.inv_R


def plant_rhs(x: ca.SX, delta: ca.SX, c: Coefficients, d_w=0.0, z_delayed=None) -> ca.SX:
    """x' for x = [z, w, q, theta], delta = [delta_c, delta_f] and an extra acceleration
    ``d_w`` on w' [m/s^2]; ``z_delayed``: the cavitator's depth one cavity delay earlier (the
    cavity's memory), or None (the memoryless immersion)."""
    w, q, theta = x[1], x[2], x[3]
    fp = planing_force(w, c.planing, transom_offset(x, c, z_delayed))
    wq_dot = c.A_wq @ ca.vertcat(w, q) + c.B_wq @ delta + c.gravity + c.planing_per_newton * fp
    return ca.vertcat(w - c.V * theta, wq_dot[0] + d_w, wq_dot[1], q)


def planing_signals(x: ca.SX, c: Coefficients, z_delayed=None) -> tuple[ca.SX, ca.SX]:
    """(Fp [N], h' [-]) at state x."""
    off = transom_offset(x, c, z_delayed)
    return planing_force(x[1], c.planing, off), immersion(x[1], c.planing, off)
