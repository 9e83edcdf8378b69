"""From the raw parameter vector to the coefficients the dynamics use (once per simulation).

The raw vector ``p`` (order: :func:`hssv_casadi.base.vectors.param_names`) holds physical values;
:func:`derive` turns it into ``pd``, the vector the closed-loop step reads. Doing this once per
run keeps the cavity's powers and square roots and the 2x2 mass-matrix inverse out of the
integration loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb

import casadi as ca

from ..base import vectors as layout
from . import cavity


def _split(p: ca.SX) -> dict[str, ca.SX]:
    names = layout.param_names()
    if p.numel() != len(names):
        raise ValueError(f"p has {p.numel()} entries, expected {len(names)}")
    return {name: p[i] for i, name in enumerate(names)}


def rigid_body(q: dict[str, ca.SX]):
    """Mn^-1 applied to An, Bn, Gn g and Pn/(rho pi R^2) of docs/model.md §3.

    Returns (A_wq (2x2 over [w, q]), B_wq (2x2 over [delta_c, delta_f]), gravity (2),
    planing (2) per newton of Fp).
    """
    g, m, L, n, R, V, rho, s = (q[k] for k in ("g", "m", "L", "n", "R", "V", "rho", "s"))
    C = 0.5 * q["Cx0"] * (1.0 + q["sigma"]) * (q["Rn"] / R) ** 2
    Mn = ca.vertcat(ca.horzcat(7.0 / 9.0, s * 17.0 / 36.0 * L),
                    ca.horzcat(s * 17.0 / 36.0 * L, 11.0 / 60.0 * R**2 + 133.0 / 405.0 * L**2))
    An = C * V * ca.vertcat(ca.horzcat(-n / (m * L), -n / m), ca.horzcat(-n / m, -n * L / m)) \
        + ca.vertcat(ca.horzcat(0.0, 7.0 / 9.0 * V), ca.horzcat(0.0, s * 17.0 / 36.0 * L * V))
    # Bn of docs/model.md has columns [delta_f, delta_c]; reorder to layout.INPUTS = [delta_c, delta_f].
    Bn_fc = C * V**2 * ca.vertcat(ca.horzcat(-n / (m * L), -1.0 / (m * L)),
                                  ca.horzcat(-n / m, 0.0))
    Bn = ca.horzcat(Bn_fc[:, 1], Bn_fc[:, 0])
    Gn = ca.vertcat(7.0 / 9.0, s * 17.0 / 36.0 * L) * g
    Pn = ca.vertcat(1.0 / (m * L), 1.0 / m) / (rho * ca.pi * R**2)
    Minv = ca.inv(Mn)
    return Minv @ An, Minv @ Bn, Minv @ Gn, Minv @ Pn


def leso_gains(order: int, omega_o):
    """Observer gains beta_i = C(p+1, i) omega_o^i, i = 1..p+1 (all poles at -omega_o)."""
    return [comb(order + 1, i) * omega_o**i for i in range(1, order + 2)]


def ladrc_gains(order: int, omega_c, b):
    """K_o = [k_1 .. k_p, 1]/b with k_i = C(p, i-1) omega_c^(p-i+1) (docs/model.md §8, error 8)."""
    k = [comb(order, i - 1) * omega_c ** (order - i + 1) for i in range(1, order + 1)]
    return [ki / b for ki in k] + [1.0 / b]


@dataclass(frozen=True)
class Coefficients:
    """Named views into the derived vector ``pd`` (all SX)."""

    V: ca.SX
    A_wq: ca.SX
    B_wq: ca.SX
    gravity: ca.SX
    planing_per_newton: ca.SX
    planing: cavity.PlaningCoefficients
    omega_a: ca.SX
    delta_max: ca.SX
    rate_max: ca.SX
    limits_on: ca.SX
    lag_on: ca.SX
    K: ca.SX
    ladrc_on: ca.SX
    b: ca.SX
    L_o: ca.SX
    K_o: ca.SX
    c_y: ca.SX
    g_u: ca.SX
    delta_ff: ca.SX
    x_ref: ca.SX
    aw: ca.SX
    exo: dict[str, ca.SX]
    L: ca.SX = None
    inv_R: ca.SX = None


def derived_size(order: int) -> int:
    """Length of ``pd`` for a LADRC of order ``order``."""
    return (1 + 4 + 4 + 2 + 2 + 5 + 5 + 12 + 2 + 2 * (order + 1) + 6 + 2 + 2 + 6 + 8
            + len(layout.EXOGENOUS_FIELDS) + 2)


#: Positions in ``pd`` of the planing coefficients (the order :func:`derive` packs them in):
#: V, A_wq (4), B_wq (4), gravity (2), planing per newton (2), then these.
PD_INDEX = {"V": 0, "force_scale": 13, "gap": 14, "immersion_per_w": 15}


def derive(p: ca.SX, order: int) -> ca.SX:
    """``pd`` from the raw parameter vector ``p``."""
    q = _split(p)
    A, B, G, P = rigid_body(q)
    pc = cavity.planing_coefficients(q["L"], q["Rn"], q["R"], q["V"], q["sigma"], q["rho"])
    parts = [q["V"], ca.reshape(A.T, 4, 1), ca.reshape(B.T, 4, 1), G, P,
             pc.force_scale, pc.gap, pc.immersion_per_w, pc.rc_dot, 1.0 / q["V"]]
    parts += [q[n] for n, _ in layout.ACTUATOR_FIELDS]
    names = layout.param_names()
    k0 = names.index("K[0,0]")
    parts.append(p[k0:k0 + 12])
    parts += [q["ladrc_on"], q["b"]]
    parts += leso_gains(order, q["omega_o"])
    parts += ladrc_gains(order, q["omega_c"], q["b"])
    c0 = names.index(f"c_y[{layout.FEEDBACK_STATES[0]}]")
    parts.append(p[c0:c0 + 8])  # c_y (6) then g_u (2)
    f0 = names.index(f"delta_ff[{layout.INPUTS[0]}]")
    parts.append(p[f0:f0 + 16])  # delta_ff (2), x_ref (6), then the anti-windup aw (2x4)
    parts += [q[n] for n, _ in layout.EXOGENOUS_FIELDS]
    parts += [q["L"], 1.0 / q["R"]]  # the cavity memory's transom offset (docs/envelope.md §5)
    pd = ca.vertcat(*parts)
    if pd.numel() != derived_size(order):
        raise RuntimeError(f"internal: pd has {pd.numel()} entries, expected {derived_size(order)}")
    return pd


def unpack(pd: ca.SX, order: int) -> Coefficients:
    """Named views of ``pd`` (the inverse of :func:`derive`'s packing)."""
    if pd.numel() != derived_size(order):
        raise ValueError(f"pd has {pd.numel()} entries, expected {derived_size(order)}")
    i = 0

    def take(k: int) -> ca.SX:
        nonlocal i
        out = pd[i:i + k]
        i += k
        return out

    V = take(1)
    A = ca.reshape(take(4), 2, 2).T
    B = ca.reshape(take(4), 2, 2).T
    G = take(2)
    P = take(2)
    scale, gap, ipw, rcd, inv_v = (take(1) for _ in range(5))
    planing = cavity.PlaningCoefficients(force_scale=scale, gap=gap, immersion_per_w=ipw,
                                         rc_dot=rcd, V=V, inv_V=inv_v)
    omega_a, dmax, rmax, lim, lag = (take(1) for _ in range(5))
    K = ca.reshape(take(12), 6, 2).T
    ladrc_on, b = take(1), take(1)
    L_o = take(order + 1)
    K_o = take(order + 1)
    c_y = take(6)
    g_u = take(2)
    delta_ff = take(2)
    x_ref = take(6)
    aw = ca.reshape(take(8), 4, 2).T
    exo = {n: take(1) for n, _ in layout.EXOGENOUS_FIELDS}
    L_body, inv_R = take(1), take(1)
    return Coefficients(V=V, A_wq=A, B_wq=B, gravity=G, planing_per_newton=P, planing=planing,
                        omega_a=omega_a, delta_max=dmax, rate_max=rmax, limits_on=lim,
                        lag_on=lag, K=K, ladrc_on=ladrc_on, b=b, L_o=L_o, K_o=K_o, c_y=c_y,
                        g_u=g_u, delta_ff=delta_ff, x_ref=x_ref, aw=aw, exo=exo, L=L_body,
                        inv_R=inv_R)
