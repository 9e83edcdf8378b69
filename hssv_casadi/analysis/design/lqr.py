"""LQR on the plant augmented with the servo states, with a penalty on the actuator rate.

Design model (docs/model.md §5 without limits): ``x_aug = [z, w, q, theta, delta_c,
delta_f]``, input ``delta_cmd``, ``delta' = omega (delta_cmd - delta)``. The cost is

    J = int x^T Q x + rate^T R_rate rate + delta_cmd^T R_cmd delta_cmd dt,
    rate = omega (delta_cmd - delta),

so the rate penalty becomes a state weight, an input weight and a cross term. The gain is
returned in the project's sign convention ``delta_cmd = +K x_aug`` (2x6, which
:class:`~hssv_casadi.model.params.Params` accepts).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ...base.errors import ParameterError


def augmented_model(A, B, omega: float = 300.0) -> tuple[np.ndarray, np.ndarray]:
    """(A_aug 6x6, B_aug 6x2) of plant + first-order servos omega/(s + omega)."""
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    nx, nu = B.shape
    Aa = np.zeros((nx + nu, nx + nu))
    Aa[:nx, :nx] = A
    Aa[:nx, nx:] = B
    Aa[nx:, nx:] = -omega * np.eye(nu)
    Ba = np.zeros((nx + nu, nu))
    Ba[nx:, :] = omega * np.eye(nu)
    return Aa, Ba


def lqr_rate_penalty(A, B, Q, R_rate, R_cmd=1.0e-6, omega: float = 300.0) -> np.ndarray:
    """K (2x6, delta_cmd = +K [x; delta]) minimising the rate-penalised cost above.

    Parameters
    ----------
    A, B : array_like
        Plant Jacobians (4x4, 4x2) over [z, w, q, theta] / [delta_c, delta_f].
    Q : array_like
        (4, 4) or (4,) state weight [SI], symmetric positive semidefinite.
    R_rate : array_like
        (2, 2) or (2,) weight on the actuator rates [per (rad/s)^2], positive semidefinite.
    R_cmd : float or array_like, optional
        Scalar or (2,) small weight on the command itself (keeps R > 0), > 0.
    omega : float, optional
        Servo bandwidth [rad/s].

    Returns
    -------
    numpy.ndarray
        (2, 6) gain over [z, w, q, theta, delta_c, delta_f], delta_cmd = +K [x; delta].

    Raises
    ------
    ParameterError
        Weights of the wrong shape or sign, or weights for which the LQR problem has no
        stabilising solution (the message lists the closed-loop eigenvalues).
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    nx, nu = B.shape
    Q = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q, float)
    R_rate = np.diag(R_rate) if np.ndim(R_rate) == 1 else np.asarray(R_rate, float)
    R_cmd = np.diag(np.broadcast_to(np.asarray(R_cmd, float), (nu,)))
    if Q.shape != (nx, nx) or np.any(np.linalg.eigvalsh((Q + Q.T) / 2) < 0):
        raise ParameterError("Q", Q, f"a symmetric positive semidefinite {nx}x{nx} matrix")
    if R_rate.shape != (nu, nu) or np.any(np.linalg.eigvalsh((R_rate + R_rate.T) / 2) < 0):
        raise ParameterError("R_rate", R_rate, f"a symmetric positive semidefinite {nu}x{nu} "
                                               "matrix")
    if np.any(np.diag(R_cmd) <= 0):
        raise ParameterError("R_cmd", np.diag(R_cmd), "positive numbers")
    Aa, Ba = augmented_model(A, B, omega)
    Cr = np.hstack([np.zeros((nu, nx)), -omega * np.eye(nu)])   # rate = Cr x + Dr u
    Dr = omega * np.eye(nu)
    Qa = np.zeros((nx + nu, nx + nu))
    Qa[:nx, :nx] = Q
    Qa += Cr.T @ R_rate @ Cr
    Ra = Dr.T @ R_rate @ Dr + R_cmd
    N = Cr.T @ R_rate @ Dr
    P = _care(Aa, Ba, Qa, Ra, N)
    K = -np.linalg.solve(Ra, Ba.T @ P + N.T)
    eig = np.linalg.eigvals(Aa + Ba @ K)
    if not np.all(np.isfinite(K)) or not np.all(eig.real < 0):
        raise ParameterError("R_rate", np.diag(R_rate) if np.allclose(R_rate, np.diag(
            np.diag(R_rate))) else R_rate, "weights for which the LQR problem has a "
            f"stabilising solution (closed-loop eigenvalues {np.round(eig, 6).tolist()})")
    return K


def _care(A, B, Q, R, N) -> np.ndarray:
    """The stabilising solution of the continuous algebraic Riccati equation with cross term.

    scipy's generalised-Schur solver first; where it gives up ("Reordering of (A, B) failed":
    a zero rate weight leaves R = R_cmd tiny and the pencil badly scaled) the ordered real
    Schur form of the Hamiltonian of the equivalent problem without cross term (A - B R^-1 N^T,
    Q - N R^-1 N^T), whose stable invariant subspace [U11; U21] gives P = U21 U11^-1.
    """
    try:
        return scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (ValueError, np.linalg.LinAlgError):
        pass
    n = A.shape[0]
    Rinv_NT = np.linalg.solve(R, N.T)
    Ab = A - B @ Rinv_NT
    Qb = Q - N @ Rinv_NT
    G = B @ np.linalg.solve(R, B.T)
    H = np.block([[Ab, -G], [-(Qb + Qb.T) / 2, -Ab.T]])
    T, U, sdim = scipy.linalg.schur(H, output="real", sort="lhp")
    if sdim != n:
        raise ParameterError("R_rate", "these weights", f"an LQR problem whose Hamiltonian has "
                                                       f"{n} stable eigenvalues (it has {sdim})")
    U11, U21 = U[:n, :n], U[n:, :n]
    P = np.linalg.solve(U11.T, U21.T).T
    P = (P + P.T) / 2
    Qs = (Qb + Qb.T) / 2

    def residual(X):
        return np.abs(Ab.T @ X + X @ Ab - X @ G @ X + Qs).max()

    # Newton (Kleinman) refinement from the Schur solution: each step solves one Lyapunov
    # equation with the closed loop of the current P; kept while the residual falls.
    r = residual(P)
    for _ in range(4):
        Ak = Ab - G @ P
        X = scipy.linalg.solve_continuous_lyapunov(Ak.T, -(Qs + P @ G @ P))
        X = (X + X.T) / 2
        rx = residual(X)
        if not np.all(np.isfinite(X)) or not rx < r:
            break
        P, r = X, rx
    return P
