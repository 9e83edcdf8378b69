"""Rigid-body HSSV dynamics with the planing force (docs/model.md §3 and §4)."""

from __future__ import annotations

import casadi as ca

from .cavity import immersion, planing_force
from .coefficients import Coefficients


def plant_rhs(x: ca.SX, delta: ca.SX, c: Coefficients, d_w=0.0) -> ca.SX:
    """x' for x = [z, w, q, theta], delta = [delta_c, delta_f] and an extra acceleration
    ``d_w`` on w' [m/s^2]."""
    w, q, theta = x[1], x[2], x[3]
    fp = planing_force(w, c.planing)
    wq_dot = c.A_wq @ ca.vertcat(w, q) + c.B_wq @ delta + c.gravity + c.planing_per_newton * fp
    return ca.vertcat(w - c.V * theta, wq_dot[0] + d_w, wq_dot[1], q)


def planing_signals(x: ca.SX, c: Coefficients) -> tuple[ca.SX, ca.SX]:
    """(Fp [N], h' [-]) at state x."""
    return planing_force(x[1], c.planing), immersion(x[1], c.planing)
