"""Servo model: omega/(s + omega) with angle and rate limits (docs/model.md §5)."""

from __future__ import annotations

import casadi as ca

from .coefficients import Coefficients


def clip(v, lo, hi):
    """min(max(v, lo), hi), elementwise."""
    return ca.fmin(ca.fmax(v, lo), hi)


def select(flag, when_on, when_off):
    """``when_on`` if the 0/1 flag is on, else ``when_off``.

    A symbolic flag becomes an ``if_else``; a Python number (a mode fixed at code generation,
    for the specialised steps) picks the branch while the graph is built.
    """
    if isinstance(flag, (int, float)):
        return when_on if flag > 0.5 else when_off
    return ca.if_else(flag > 0.5, when_on, when_off)


def servo_parts(delta: ca.SX, cmd: ca.SX, c: Coefficients) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(angle target clip(cmd) or cmd, rate demand, applied rate) of :func:`servo`."""
    target = select(c.limits_on, clip(cmd, -c.delta_max, c.delta_max), cmd)
    demand = c.omega_a * (target - delta)
    rate = select(c.limits_on, clip(demand, -c.rate_max, c.rate_max), demand)
    return target, demand, rate


def servo(delta: ca.SX, cmd: ca.SX, c: Coefficients) -> tuple[ca.SX, ca.SX]:
    """(rate demand, applied rate) for actuator angles ``delta`` and commands ``cmd``.

    ``delta' = clip(omega (clip(cmd, +-delta_max) - delta), +-rate_max)`` when the limits are on,
    ``omega (cmd - delta)`` when they are off.
    """
    _, demand, rate = servo_parts(delta, cmd, c)
    return demand, rate
