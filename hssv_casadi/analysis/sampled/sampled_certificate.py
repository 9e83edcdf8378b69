"""A region certified with the servo limits for the sampled output-feedback loop
(docs/estimation.md §6). Pure: matrices in, a checked certificate out.

The loop of :mod:`~hssv_casadi.analysis.sampled.loop_analysis` without noise, about its
equilibrium X_eq, in deviations dX = [dx6; dxc] (plant, servo angles, controller state: the
estimate, so the estimation error is part of the state), with the servos' limits:

    dX_{k+1} = Acl dX_k - [Bd; 0] phi_k,     v_k = Gv dX_k     (the command's deviation)
    phi_k    = v_k - (sat(u_eq + v_k) - u_eq)                    (angle dead-zone about the trim)

The controller's own prediction uses the command it computed (it does not know the clip), the
plant flies the clipped target; both are exact in this form. The rate limit: over a period
the servo's rate is omega e^{-omega s} (sat(u_k) - delta_k), largest at s = 0; if
|omega (v_i - d delta_i)| <= rate_max and |delta_i| <= delta_max then
|omega (sat(u_i) - delta_i)| <= rate_max as well (if u_i > delta_max >= delta_i, then
0 < sat(u_i) - delta_i < u_i - delta_i; the same below). So the rate limit is never active in
a region where those two linear bounds hold: it is certified by inclusion, not by a sector.
Planing: the slab, |w - w_eq| below the distance to the planing onset, at the samples (the
intersample excursion is checked by the simulation, never trusted).

Discrete-time generalized sector condition (Gomes da Silva & Tarbouriech 2005, the discrete
case): with V = dX^T P dX, ``V+ - rho^2 V - 2 phi^T T (phi - (Gv - G) dX) < 0`` for
``|G_i dX| <= u0_i``; with W = P^-1, S = T^-1, Y = G W (congruence and a Schur complement):

    [ -rho^2 W      W Gv^T - Y^T    W Acl^T   ]
    [ *             -2 S            -S Bd0^T  ]  < 0,     Bd0 = [Bd; 0]
    [ *             *               -W        ]

with the inclusions ``[W, Y_i^T; Y_i, u0_i^2] >= 0``, ``r_i W r_i^T <= rate_max^2``
(r_i = omega (Gv_i - e_delta_i)), ``W_delta_i <= u0_i^2``, ``W_w <= y_max^2``; rho = e^{-alpha
Ts}. Every trajectory of the noise-free sampled loop starting in {dX^T P dX <= 1} stays in
it and converges with V_k <= rho^{2k} V_0. The solver is given the same LMI in the delta
operator (A = I + Ts A_delta, the form divided by Ts, a Schur complement on Ts P): identical in
exact arithmetic (with the sector multiplier T / Ts in place of T), but its entries do not cancel to O(Ts) as rho^2 W - A W A^T does (at 1 kHz
Clarabel fails on the plain form). Solved in scaled coordinates (conditioning only),
by the solvers of :mod:`hssv_casadi.analysis.saturation.saturation_lmi`, and re-checked in
numpy in the P form (a different algebraic form): the level c <= 1 at which every inclusion
holds exactly is reported, P / c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from ...base import vectors as layout
from ...base.errors import LmiInfeasible, LmiSolverFailure, NotStabilising
from ..saturation.saturation_lmi import max_scaled_eig, solve_problem, state_scales
from .loop_analysis import LinearLaw, closed_loop
from .sampled_plant import SampledPlant

#: Half-widths of the objective's directions (the issue's targets of docs/saturation.md):
#: z 3 m, w 1.5 m/s, theta 5 deg, each with a perfect estimate.
DIRECTIONS = {"z": 3.0, "w": 1.5, "theta": math.radians(5.0)}
#: Strictness margin of the decrease LMI (negative definite, not semidefinite), as
#: saturation_lmi's.
MARGIN = 1e-7
#: Solves before giving up (margin MARGIN, 100 MARGIN, 1e4 MARGIN).
RETRIES = 3
#: Upper bound on W in the scaled coordinates (conditioning only; see certify_sampled).
W_CAP = 100.0


@dataclass(frozen=True)
class SampledCertificate:
    """A certified ellipsoid {dX^T P dX <= 1} of the sampled loop about X_eq.

    Attributes
    ----------
    P : numpy.ndarray
        The form, unscaled, in [x6; xc] deviations.
    X_eq : numpy.ndarray
        The equilibrium [x6; xc].
    u_eq : numpy.ndarray
        The command there [rad].
    alpha : float
        Decay rate floor [1/s] (V_k <= e^{-2 alpha k Ts} V_0).
    residuals : dict
        The numpy check (scaled max eigenvalue of the decrease form, inclusion use, level).
    status : str
        The solver's status.
    state_names : tuple of str
        Names of X's entries.
    """

    P: np.ndarray
    X_eq: np.ndarray
    u_eq: np.ndarray
    alpha: float
    residuals: dict
    status: str
    state_names: tuple = field(default=())

    def intercept(self, d) -> float:
        """The largest t with X_eq + t d inside."""
        d = np.asarray(d, dtype=float)
        return float(1.0 / math.sqrt(d @ self.P @ d))

    def perfect_estimate(self, name: str) -> np.ndarray:
        """The direction of state ``name`` (x6 names) with the estimate equal to the state
        (the controller's copy of x6 moves with it; any further controller state stays)."""
        i = layout.index(layout.FEEDBACK_STATES, name, "state")
        d = np.zeros(self.P.shape[0])
        d[i] = 1.0
        d[6 + i] = 1.0
        return d

    def error_only(self, name: str) -> np.ndarray:
        """The direction of an error in the estimate of ``name`` alone (the plant at X_eq)."""
        i = layout.index(layout.FEEDBACK_STATES, name, "state")
        d = np.zeros(self.P.shape[0])
        d[6 + i] = 1.0
        return d

    def intercepts(self) -> dict:
        """Intercepts along z, w, theta with a perfect estimate, and of the estimate's error
        alone ("e_z", ...) [SI units]."""
        out = {n: self.intercept(self.perfect_estimate(n)) for n in ("z", "w", "theta")}
        out.update({f"e_{n}": self.intercept(self.error_only(n)) for n in ("z", "w", "theta")})
        return out

    def sample(self, n: int, rng, boundary: bool = True, scale: float = 0.99) -> np.ndarray:
        """``n`` deviations dX uniformly on ``scale`` x the boundary (or inside)."""
        L = np.linalg.cholesky(np.linalg.inv(self.P))
        g = rng.standard_normal((n, self.P.shape[0]))
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        if not boundary:
            g *= rng.random((n, 1)) ** (1.0 / self.P.shape[0])
        return scale * g @ L.T


def equilibrium(plant: SampledPlant, law: LinearLaw) -> tuple[np.ndarray, np.ndarray]:
    """(X_eq, u_eq) of the noise-free loop at r = 0 (NotStabilising if it has none stable)."""
    Acl, _, _ = closed_loop(plant, law)
    if not np.max(np.abs(np.linalg.eigvals(Acl))) < 1.0:
        raise NotStabilising("the sampled output-feedback loop is unstable (spectral radius "
                             f"{np.max(np.abs(np.linalg.eigvals(Acl))):.6g} >= 1)")
    const = np.concatenate([plant.Bd @ (law.Dy @ plant.y0 + law.u0) + plant.cd,
                            law.By @ plant.y0 + law.c])
    X_eq = np.linalg.solve(np.eye(Acl.shape[0]) - Acl, const)
    Gv = np.hstack([law.Dy @ plant.C, law.Cu])
    return X_eq, Gv @ X_eq + law.Dy @ plant.y0 + law.u0


def certify_sampled(plant: SampledPlant, law: LinearLaw, *, omega: float, delta_max: float,
                    rate_max: float, w_onset: float, alpha: float = 0.5, directions=None,
                    solver: str | None = None) -> SampledCertificate:
    """The certified region of the sampled loop with both servo limits (module docstring).

    Parameters
    ----------
    plant : SampledPlant
        The sampled plant.
    law : LinearLaw
        The controller (an affine law: kf, or leso without anti-windup).
    omega, delta_max, rate_max : float
        The servos: bandwidth [rad/s], angle limit [rad], rate limit [rad/s].
    w_onset : float
        |w| at the planing onset [m/s] (the slab).
    alpha : float
        Decay-rate floor [1/s].
    directions : dict, optional
        Objective half-widths (default :data:`DIRECTIONS`).
    solver : str, optional
        The SDP solver (default Clarabel, then SCS).

    Returns
    -------
    SampledCertificate

    Raises
    ------
    NotStabilising, LmiInfeasible, LmiSolverFailure
    """
    X_eq, u_eq = equilibrium(plant, law)
    Acl, _, _ = closed_loop(plant, law)
    n = Acl.shape[0]
    rho2 = math.exp(-2.0 * alpha * plant.Ts)
    if not np.max(np.abs(np.linalg.eigvals(Acl))) ** 2 < rho2:
        raise NotStabilising(f"a pole of the sampled loop decays slower than alpha = {alpha:g} "
                             f"1/s")
    Gv = np.hstack([law.Dy @ plant.C, law.Cu])
    Bd0 = np.vstack([plant.Bd, np.zeros((law.nxc, 2))])
    u0 = delta_max - np.abs(u_eq)
    if np.any(u0 <= 0):
        raise LmiInfeasible(f"the equilibrium's command {u_eq} is at the angle limit")
    y_max = w_onset - abs(X_eq[1])
    names = tuple(layout.FEEDBACK_STATES) + tuple(f"xc{i}" for i in range(law.nxc))
    # Solved in the coordinates Z = Tm X = [x6; x6 - xc[:6]; xc[6:]] (the estimation error
    # instead of the estimate: the estimate follows the state, so [x6; xc] is nearly
    # collinear and its Lyapunov forms have condition numbers near 1e6), then scaled by D
    # (conditioning only: the certificate is checked and reported in X).
    Tm = np.eye(n)
    Tm[6:12, :6] = np.eye(6)
    Tm[6:12, 6:12] = -np.eye(6)
    Ti = np.linalg.inv(Tm)
    sc = list(state_scales(layout.FEEDBACK_STATES)) * 2 + [1.0] * (law.nxc - 6)
    D = np.array(sc[:n])
    Di = 1.0 / D
    As = Di[:, None] * (Tm @ Acl @ Ti) * D[None, :]
    Bs = Di[:, None] * (Tm @ Bd0)
    Gs = (Gv @ Ti) * D[None, :]
    E = np.zeros((2, n))
    E[0, 4], E[1, 5] = 1.0, 1.0
    Rs = omega * ((Gv - E) @ Ti) * D[None, :]
    dirs = directions or DIRECTIONS
    W = cp.Variable((n, n), symmetric=True)
    s = cp.Variable(2, pos=True)
    S = cp.diag(s)
    Y = cp.Variable((2, n))
    mu = cp.Variable()
    # the same LMI in the delta operator (Middleton & Goodwin): A = I + Ts Ad_, divided by
    # Ts; exact, and as Ts -> 0 it tends to the continuous LMI instead of differences of
    # order-1 numbers of relative size Ts (which Clarabel cannot resolve at 1 kHz)
    Adl = (As - np.eye(n)) / plant.Ts
    Bdl = Bs / plant.Ts
    c_rate = -math.expm1(-2.0 * alpha * plant.Ts) / plant.Ts      # (1 - rho^2) / Ts
    M = cp.bmat([[W @ Adl.T + Adl @ W + c_rate * W, -Bdl @ S + W @ Gs.T - Y.T, W @ Adl.T],
                 [(-Bdl @ S + W @ Gs.T - Y.T).T, -2 * S, -S @ Bdl.T],
                 [Adl @ W, -Bdl @ S, -W / plant.Ts]])
    m = M.shape[0]
    margin = cp.Parameter(nonneg=True)
    cons = [0.5 * (M + M.T) << -margin * np.eye(m)]
    for i in range(2):
        cons.append(cp.bmat([[W, Y[i:i + 1, :].T], [Y[i:i + 1, :], np.array([[u0[i] ** 2]])]])
                    >> 0)
        cons.append(Rs[i:i + 1] @ W @ Rs[i:i + 1].T <= rate_max ** 2)
        cons.append(W[4 + i, 4 + i] <= (u0[i] / D[4 + i]) ** 2)
    cons.append(W[1, 1] <= (y_max / D[1]) ** 2)
    for name, half in dirs.items():
        i = layout.FEEDBACK_STATES.index(name)
        d = np.zeros(n)
        d[i] = d[6 + i] = half
        ds = (Di * (Tm @ d)).reshape(-1, 1)
        cons.append(cp.bmat([[cp.reshape(mu, (1, 1), order="F"), ds.T], [ds, W]]) >> 0)
    # W bounded in the scaled coordinates (conditioning: 100 is (10 m)^2 in z, far beyond the
    # objective's 3 m; without it W grows without bound along directions no inclusion sees)
    cons.append(W << W_CAP * np.eye(n))
    prob = cp.Problem(cp.Minimize(mu), cons)
    failure = None
    for k in range(RETRIES):        # the numpy check decides; a failed one re-solves with a
        margin.value = MARGIN * 100.0 ** k       # 100x margin (as saturation_lmi does)
        used, status, _ = solve_problem(prob, solver)
        if status.startswith("infeasible") or W.value is None:
            raise LmiInfeasible(f"the sampled loop's LMI is infeasible ({used}: {status})")
        try:
            Ws = 0.5 * (W.value + W.value.T)
            Ps = np.linalg.inv(Ws)
            P = Tm.T @ (Di[:, None] * Ps * Di[None, :]) @ Tm
            G = ((Y.value @ Ps) * Di[None, :]) @ Tm
            T = np.diag(plant.Ts / s.value)      # the delta form's multiplier is T / Ts
            res = check(P, G, T, Acl, Bd0, Gv, rho2, omega, u0, rate_max, y_max, D)
        except (LmiSolverFailure, np.linalg.LinAlgError, FloatingPointError) as exc:
            failure = exc
            continue
        res["margin"] = float(margin.value)
        return SampledCertificate(P / res["level"], X_eq, u_eq, alpha, res, status, names)
    raise LmiSolverFailure(f"no checked certificate after {RETRIES} solves: {failure}")


def check(P, G, T, Acl, Bd0, Gv, rho2, omega, u0, rate_max, y_max, D) -> dict:
    """The numpy re-check in P form: the decrease form's largest (Jacobi-scaled) eigenvalue
    < 0, P > 0, and the level c <= 1 at which every inclusion holds. LmiSolverFailure else."""
    n = P.shape[0]
    M = np.block([[Acl.T @ P @ Acl - rho2 * P, -Acl.T @ P @ Bd0 + (Gv - G).T @ T],
                  [(-Acl.T @ P @ Bd0 + (Gv - G).T @ T).T, Bd0.T @ P @ Bd0 - 2 * T]])
    Ds = np.concatenate([D, np.ones(2)])
    lam = max_scaled_eig(Ds[:, None] * M * Ds[None, :])
    if not lam < 0:
        raise LmiSolverFailure(f"the sampled decrease form is not negative definite at the "
                               f"solver's solution (scaled max eigenvalue {lam:.3g})")
    if not np.min(np.linalg.eigvalsh(P)) > 0:
        raise LmiSolverFailure("the solver's P is not positive definite")
    Pi = np.linalg.inv(P)
    E = np.zeros((2, n))
    E[0, 4], E[1, 5] = 1.0, 1.0
    Rr = omega * (Gv - E)
    uses = [G[i] @ Pi @ G[i] / u0[i] ** 2 for i in range(2)]
    uses += [Rr[i] @ Pi @ Rr[i] / rate_max ** 2 for i in range(2)]
    uses += [Pi[4 + i, 4 + i] / u0[i] ** 2 for i in range(2)]
    uses.append(Pi[1, 1] / y_max ** 2)
    level = min(1.0, 1.0 / max(uses))
    return {"decrease_max_eig_scaled": float(lam), "inclusion_use": [float(u) for u in uses],
            "level": float(level)}
