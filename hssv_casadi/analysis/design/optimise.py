"""A generic minimiser: BFGS directions with an Armijo-Goldstein inexact line search.

The robust pole placement (Bai & Song 2022, section 3.1 step 3) asks for exactly this method,
with the analytic gradient of its objective; it is kept here, apart from the placement, because
it knows nothing of poles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..linear.conditioning import readonly


# --------------------------------------------------------------------------------------
# BFGS with the Armijo-Goldstein line search (step 3)
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Minimisation:
    """One BFGS run: where it ended and how it got there."""

    theta: np.ndarray
    phi: float
    gradient_norm: float      # ||d phi / d theta|| * ||theta|| (scale-free)
    iterations: int
    converged: bool
    message: str


def armijo_goldstein(f, phi0: float, slope: float, alpha0: float = 1.0, c: float = 0.1,
                     max_steps: int = 60) -> tuple[float, float]:
    """A step length alpha satisfying the Goldstein conditions
    phi0 + (1 - c) alpha slope <= f(alpha) <= phi0 + c alpha slope  (0 < c < 1/2,
    slope < 0): bisection between a step too long (Armijo fails) and a step too short
    (the lower Goldstein bound fails), doubling while no upper bracket is known.
    Returns (alpha, f(alpha)); (0, phi0) if no acceptable step was found."""
    lo, hi = 0.0, math.inf
    alpha = alpha0
    best = (0.0, phi0)
    for _ in range(max_steps):
        fa = f(alpha)
        if not fa <= phi0 + c * alpha * slope:          # too long (or inf/nan)
            hi = alpha
        elif fa < phi0 + (1.0 - c) * alpha * slope:     # too short
            best = (alpha, fa) if fa < best[1] else best
            lo = alpha
        else:
            return alpha, fa
        if fa <= phi0 + c * alpha * slope and fa < best[1]:
            best = (alpha, fa)
        alpha = 2.0 * lo if math.isinf(hi) else 0.5 * (lo + hi)
    return best


def bfgs_minimise(fun, theta0: np.ndarray, *, gtol: float = 1e-10, max_iter: int = 500,
                  noise=None) -> Minimisation:
    """Minimise ``fun(theta) -> (value, gradient)`` by BFGS (inverse-Hessian update, skipped
    when the curvature y^T s is not positive) with :func:`armijo_goldstein` steps.

    Stops when ||grad|| ||theta|| <= max(gtol, noise(theta)) (the objective here is invariant
    under a common scaling of theta, so this is the scale-free first-order condition), when
    no step decreases the objective, or when five successive steps decrease it by less than
    ``noise(theta)`` (the objective's own rounding level; 0 if ``noise`` is None).
    """
    theta = np.array(theta0, dtype=float)
    phi, g = fun(theta)
    if not np.isfinite(phi):
        return Minimisation(readonly(theta), phi, math.inf, 0, False, "singular start")
    H = np.eye(theta.size)
    it = 0
    message = "maximum iterations"
    converged = False
    first = True
    stalls = 0
    for it in range(1, max_iter + 1):
        level = 0.0 if noise is None else float(noise(theta))
        gn = float(np.linalg.norm(g) * np.linalg.norm(theta))
        if gn <= max(gtol, level):
            converged, message, it = True, "gradient", it - 1
            break
        d = -H @ g
        slope = float(g @ d)
        if slope >= 0:                                  # lost descent: restart
            H = np.eye(theta.size)
            d, slope = -g, -float(g @ g)
        alpha, _ = armijo_goldstein(lambda a: fun(theta + a * d)[0], phi, slope)
        if alpha == 0.0:
            converged = True
            message = "no decrease along the search direction (minimum to rounding)"
            break
        s = alpha * d
        theta_new = theta + s
        phi_new, g_new = fun(theta_new)
        stalls = stalls + 1 if phi - phi_new <= level else 0
        y = g_new - g
        ys = float(y @ s)
        if ys > 1e-12 * np.linalg.norm(y) * np.linalg.norm(s):
            if first:
                H = np.eye(theta.size) * ys / float(y @ y)
                first = False
            rho = 1.0 / ys
            Hy = H @ y
            H = H - rho * (np.outer(s, Hy) + np.outer(Hy, s)) \
                + (rho * rho * float(y @ Hy) + rho) * np.outer(s, s)
        theta, phi, g = theta_new, phi_new, g_new
        if stalls >= 5:
            converged, message = True, "decrease below the rounding level for 5 steps"
            break
    gn = float(np.linalg.norm(g) * np.linalg.norm(theta))
    return Minimisation(readonly(theta), float(phi), gn, it, converged, message)
