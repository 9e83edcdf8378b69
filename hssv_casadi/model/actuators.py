"""Servo model: omega/(s + omega) with angle and rate limits (MODEL.md section 5)."""

from __future__ import annotations

import casadi as ca

from .coefficients import Coefficients


def clip(v, lo, hi):
    """min(max(v, lo), hi), elementwise."""
    return ca.fmin(ca.fmax(v, lo), hi)


def servo(delta: ca.SX, cmd: ca.SX, c: Coefficients) -> tuple[ca.SX, ca.SX]:
    """(rate demand, applied rate) for actuator angles ``delta`` and commands ``cmd``.

    ``delta' = clip(omega (clip(cmd, +-delta_max) - delta), +-rate_max)`` when the limits are on,
    ``omega (cmd - delta)`` when they are off.
    """
    lim = c.limits_on > 0.5
    target = ca.if_else(lim, clip(cmd, -c.delta_max, c.delta_max), cmd)
    demand = c.omega_a * (target - delta)
    rate = ca.if_else(lim, clip(demand, -c.rate_max, c.rate_max), demand)
    return demand, rate
