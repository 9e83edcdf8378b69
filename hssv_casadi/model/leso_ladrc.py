"""Linear extended state observer and LADRC law, generic in the order p (docs/model.md §6).

Plant model assumed by the design: y^(p) = b u + f. The LESO has p + 1 states
z_hat = [y, y', ..., y^(p-1), f]:

    z_hat' = A_o z_hat + B_o u + L_o (Y - z_hat_1)
    u      = K_o (r_hat - z_hat),   r_hat = [r, r', ..., r^(p-1), 0]
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .coefficients import ladrc_gains, leso_gains


def leso_matrices(order: int, b: float, omega_c: float, omega_o: float):
    """Numeric (A_o, B_o, C_o, L_o, K_o) for the paper's notation (Eqs. 42-50).

    For p = 2, b = 10, omega_c = 6, omega_o = 8 this is Eqs. 63-64 exactly.

    Examples
    --------
    >>> A_o, B_o, C_o, L_o, K_o = leso_matrices(2, 10.0, 6.0, 8.0)
    >>> L_o.tolist(), B_o.ravel().tolist(), K_o.tolist()
    ([24.0, 192.0, 512.0], [0.0, 10.0, 0.0], [3.6, 1.2, 0.1])
    """
    n = order + 1
    A_o = np.eye(n, k=1)
    B_o = np.zeros((n, 1))
    B_o[order - 1, 0] = b
    C_o = np.zeros((1, n))
    C_o[0, 0] = 1.0
    L_o = np.array([float(v) for v in leso_gains(order, omega_o)])
    K_o = np.array([float(v) for v in ladrc_gains(order, omega_c, b)])
    return A_o, B_o, C_o, L_o, K_o


def leso_rhs(zhat: ca.SX, y: ca.SX, u: ca.SX, b: ca.SX, L_o: ca.SX, order: int) -> ca.SX:
    """z_hat' of the LESO."""
    err = y - zhat[0]
    rows = []
    for i in range(order + 1):
        nxt = zhat[i + 1] if i < order else 0.0
        if i == order - 1:
            nxt = nxt + b * u
        rows.append(nxt + L_o[i] * err)
    return ca.vertcat(*rows)


def ladrc_law(zhat: ca.SX, r_derivs: list, K_o: ca.SX, order: int) -> ca.SX:
    """u = K_o (r_hat - z_hat), with r_derivs = [r, r', ..., r^(p-1)]."""
    r_hat = ca.vertcat(*r_derivs[:order], 0.0)
    return ca.dot(K_o, r_hat - zhat)
