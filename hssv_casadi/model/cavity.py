"""Cavity shape at the transom and the planing force (docs/model.md §4).

Pure expressions: every function works on Python floats and on CasADi SX/MX alike
(only arithmetic, ``**``, and the ``fmax``/``fabs``/``if_else`` passed in).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca


def cavity_half_length(Rn, sigma):
    """Lk = Rn (1.92/sigma - 3) [m]."""
    return Rn * (1.92 / sigma - 3.0)


def cavity_k1(L, Rn, sigma):
    """K1 = L/Lk - 1 (uses L/Rn: docs/model.md §8, error 2)."""
    return L / cavity_half_length(Rn, sigma) - 1.0


def cavity_k2_radicand(L, Rn, sigma):
    """1 - (1 - 4.5 sigma/(1+sigma)) K1^(40/17): must be positive for a real K2."""
    return 1.0 - (1.0 - 4.5 * sigma / (1.0 + sigma)) * cavity_k1(L, Rn, sigma) ** (40.0 / 17.0)


def cavity_radius(L, Rn, sigma):
    """Rc: cavity radius at the transom [m]."""
    k2 = cavity_k2_radicand(L, Rn, sigma) ** 0.5
    return Rn * (0.82 * (1.0 + sigma) / sigma) ** 0.5 * k2


def cavity_radius_rate(L, Rn, sigma, V):
    """Rc_dot = V dRc/dx at x = L [m/s] (docs/model.md §8, error 3)."""
    k1 = cavity_k1(L, Rn, sigma)
    k2 = cavity_k2_radicand(L, Rn, sigma) ** 0.5
    return (-(20.0 / 17.0) * (0.82 * (1.0 + sigma) / sigma) ** 0.5 * V
            * (1.0 - 4.5 * sigma / (1.0 + sigma)) * k1 ** (23.0 / 17.0)
            / (k2 * (1.92 / sigma - 3.0)))


@dataclass(frozen=True)
class PlaningCoefficients:
    """What the planing force needs, computed once from the parameters.

    Attributes
    ----------
    force_scale : rho pi R^2 V^2 [N]
    gap : R' = (Rc - R)/R [-]
    immersion_per_w : L/(R V) [s/m]; h' = max(immersion_per_w |w| - gap, 0)
    rc_dot : Rc_dot [m/s]
    V : speed [m/s]
    inv_V : 1/V [s/m]
    """

    force_scale: object
    gap: object
    immersion_per_w: object
    rc_dot: object
    V: object
    inv_V: object


def planing_coefficients(L, Rn, R, V, sigma, rho) -> PlaningCoefficients:
    """The planing-force coefficients for the given parameters (floats or symbols)."""
    Rc = cavity_radius(L, Rn, sigma)
    return PlaningCoefficients(
        force_scale=rho * ca.pi * R**2 * V**2,
        gap=(Rc - R) / R,
        immersion_per_w=L / (R * V),
        rc_dot=cavity_radius_rate(L, Rn, sigma, V),
        V=V,
        inv_V=1.0 / V,
    )


def immersion(w, c: PlaningCoefficients, offset=None):
    """h' = L|w|/(R V) - R' when positive, else 0 (in body radii).

    ``offset``: with the cavity's memory (docs/envelope.md §5), the transom's offset from the
    cavity centreline laid down one delay earlier, in body radii; h' = |offset| - R'. The
    memoryless form is its first-order limit: offset = L w/(R V).
    """
    if offset is not None:
        return ca.fmax(ca.fabs(offset) - c.gap, 0.0)
    return ca.fmax(c.immersion_per_w * ca.fabs(w) - c.gap, 0.0)


def planing_force(w, c: PlaningCoefficients, offset=None):
    """Fp [N], positive down, at the transom (docs/model.md §4; error 4 fixed).

    Fp = -rho pi R^2 V^2 [1 - (R'/(h'+R'))^2] (1+h')/(1+2h') alpha_p, which is 0 for h' = 0.
    ``offset``: as :func:`immersion` (the side of contact is then the offset's sign).
    """
    h = immersion(w, c, offset)
    side = w if offset is None else offset
    alpha_p = ca.if_else(side > 0, w - c.rc_dot, w + c.rc_dot) * c.inv_V
    # [1 - (R'/(h'+R'))^2] (1+h')/(1+2h') = h'(h'+2R')(1+h') / ((h'+R')^2 (1+2h')):
    # the same value with one division, and visibly zero at h' = 0.
    hg = h + c.gap
    shape = h * (h + 2.0 * c.gap) * (1.0 + h) / (hg * hg * (1.0 + 2.0 * h))
    return -c.force_scale * shape * alpha_p
