"""Stability of a loop whose speed varies: a parameter-dependent Lyapunov function with a rate
bound (docs/envelope.md §2).

Frozen-point eigenvalues say nothing about a loop whose parameter moves: each frozen A(V) can
be stable while the time-varying loop is not. The check here looks for

    P(V) = P0 + theta(V) P1 > 0,   theta = (V - V_mid)/V_half in [-1, 1],

with, at every grid speed V_k and both signs of the rate,

    A(V_k)^T P(V_k) + P(V_k) A(V_k) +- theta_dot_max P1 < 0,   theta_dot_max = nu / V_half,

so that x' P(V(t)) x decreases along every trajectory of x' = A(V(t)) x with |V'| <= nu
(d/dt P(V(t)) = theta' P1 is affine in theta', so the two extreme rates cover every rate). A(V)
is the exact Jacobian of the whole closed loop (plant, servos, LESO) about level flight with
the gains the C loop flies at V (the grid interpolation, not a redesign at V). The state is
balanced once (a diagonal similarity, which leaves stability unchanged) for conditioning.
Solved with cvxpy and Clarabel; strict inequalities as P >= I, LMI <= -I (the conditions are
homogeneous in (P0, P1), so this is strict feasibility).

This module imposes the conditions on a grid of V only (:func:`rate_bounded_lyapunov` and its
bisection :func:`max_certified_decay`): the usual gridded LPV test, not a proof between grid
points. :mod:`.lpv_proof` (:func:`~.lpv_proof.prove_rate_bounded`) proves them for every V of the interval: on each cell of the grid the LMI matrix is bounded
between its values at the cell's ends by a second-derivative remainder, from rigorous interval
enclosures of dA/dV and d2A/dV2 on the CasADi graph (analysis/interval.py); cells that fail are
refined (docs/envelope.md §2 gives the argument).
"""

from __future__ import annotations


import cvxpy as cp
import numpy as np
import scipy.linalg

from ...base.progress import solver_warnings_rechecked
from ...base.errors import ParameterError
from ..design.ladrc_design import closed_loop_jacobian


def loop_jacobians(params_at_V, speeds) -> list[np.ndarray]:
    """A_cl(V) for each speed: ``params_at_V(V)`` gives the Params flown at V."""
    return [closed_loop_jacobian(params_at_V(float(V))) for V in speeds]


def rate_bounded_lyapunov(As, speeds, rate: float, solver: str = "CLARABEL",
                          decay: float = 0.0) -> dict:
    """Feasibility of the rate-bounded LMI for |V'| <= ``rate`` [m/s^2] (module docstring),
    with a guaranteed decay rate: x' P x decreases at least as exp(-2 decay t) (the LMIs
    become A^T P + P A +- theta_dot_max P1 + 2 decay P < 0).

    Returns {"feasible", "status", "P0", "P1", "max_frozen_real_part"}.
    """
    speeds = np.asarray(speeds, float)
    if speeds.ndim != 1 or speeds.size < 2 or len(As) != speeds.size:
        raise ParameterError("speeds", speeds, "at least two speeds, one Jacobian each")
    if not (np.isfinite(rate) and rate >= 0.0):
        raise ParameterError("rate", rate, "a finite rate bound >= 0 [m/s^2]")
    lo, hi = float(speeds.min()), float(speeds.max())
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    _, T = scipy.linalg.matrix_balance(As[len(As) // 2], permute=False, separate=False)
    Ti = np.linalg.inv(T)
    Ab = [Ti @ A @ T for A in As]
    n = Ab[0].shape[0]
    P0 = cp.Variable((n, n), symmetric=True)
    P1 = cp.Variable((n, n), symmetric=True)
    eye = np.eye(n)
    cons = []
    td = rate / half if half > 0 else 0.0
    for A, V in zip(Ab, speeds):
        th = (V - mid) / half if half > 0 else 0.0
        P = P0 + th * P1
        cons.append(P >> eye)
        for s in (-1.0, 1.0):
            M = A.T @ P + P @ A + s * td * P1 + 2.0 * decay * P
            cons.append(0.5 * (M + M.T) << -eye)
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        with solver_warnings_rechecked("gridded LPV LMI"):
            prob.solve(solver=solver)
    except cp.SolverError as exc:
        return {"feasible": False, "status": f"solver error: {exc}", "P0": None, "P1": None}
    ok = prob.status == cp.OPTIMAL
    out = {"feasible": bool(ok), "status": prob.status,
           # x = T x_b: x_b' P_b x_b = x' T^-T P_b T^-1 x
           "P0": Ti.T @ P0.value @ Ti if ok else None, "P1": Ti.T @ P1.value @ Ti if ok else None,
           "max_frozen_real_part": float(max(np.linalg.eigvals(A).real.max() for A in As))}
    if ok:  # verify the certificate independently of the solver's tolerance
        Pi0, Pi1 = P0.value, P1.value
        worst = -np.inf
        for A, V in zip(Ab, speeds):
            th = (V - mid) / half if half > 0 else 0.0
            P = Pi0 + th * Pi1
            if np.linalg.eigvalsh(P).min() <= 0:
                worst = np.inf
            for s in (-1.0, 1.0):
                M = A.T @ P + P @ A + s * td * Pi1 + 2.0 * decay * P
                worst = max(worst, np.linalg.eigvalsh(0.5 * (M + M.T)).max())
        out["feasible"] = bool(worst < 0)
        out["worst_lmi_eigenvalue"] = float(worst)
    return out


def max_certified_decay(As, speeds, rate: float, hi: float = 20.0, iters: int = 10,
                        solver: str = "CLARABEL", parameter_dependent: bool = True) -> float:
    """The largest decay rate [1/s] certified for |V'| <= ``rate`` (bisection in [0, hi]);
    ``parameter_dependent=False`` imposes P1 = 0 (one quadratic Lyapunov function for all
    speeds, what a rate-independent test gives). 0.0 when not even decay 0 is certified."""
    def ok(a):
        if parameter_dependent:
            return rate_bounded_lyapunov(As, speeds, rate, solver, decay=a)["feasible"]
        return _common_lyapunov(As, a, solver)

    if not ok(0.0):
        return 0.0
    lo, up = 0.0, hi
    if ok(up):
        return up
    for _ in range(iters):
        m = 0.5 * (lo + up)
        lo, up = (m, up) if ok(m) else (lo, m)
    return lo


def _common_lyapunov(As, decay: float, solver: str) -> bool:
    _, T = scipy.linalg.matrix_balance(As[len(As) // 2], permute=False, separate=False)
    Ti = np.linalg.inv(T)
    n = As[0].shape[0]
    P = cp.Variable((n, n), symmetric=True)
    eye = np.eye(n)
    cons = [P >> eye]
    for A in As:
        Ab = Ti @ A @ T
        M = Ab.T @ P + P @ Ab + 2.0 * decay * P
        cons.append(0.5 * (M + M.T) << -eye)
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        with solver_warnings_rechecked("common-Lyapunov LMI"):
            prob.solve(solver=solver)
    except cp.SolverError:
        return False
    return prob.status == cp.OPTIMAL
