"""Certified regions of attraction with the servo limits: the LMI certificates of the
generalized sector condition on the loop of :mod:`.saturated_loop` (docs/saturation.md).

The certificate (§2): the generalized sector condition (Gomes da Silva & Tarbouriech 2005;
Tarbouriech, Garcia, Gomes da Silva & Queinnec 2011; nested position-and-rate case): phi^T T (phi - v + G dx) <= 0 wherever |G_i dx| <= u0_i. With
W = P^-1, S1 = T1^-1, S2 = T2^-1 (diagonal), Y1 = G1 W, Y2 = G2 W, s3 = 1/tau the decrease
condition V' <= -2 alpha V on the ellipsoid {dx^T P dx <= 1} is the LMI (:func:`_decay_lmi`)

    [ W A^T + A W + 2 alpha W   B1 S1 + W Kv^T - Y1^T   B2 S2 + W Cr^T - Y2^T   B3 s3 + beta W C^T ]
    [ *                         -2 S1                   -omega S1                0                  ]
    [ *                         *                       -2 S2                    0                  ] < 0
    [ *                         *                       *                        -2 s3              ]

(Cr = omega (Kv - E)), and the ellipsoid inside the regions where the conditions hold:
[W, Y_i^T; Y_i, u0_i^2] >= 0 for each row of Y1 (angle margin), Y2 (rate limit), and
C W C^T <= y_max^2 (planing: the slab below the onset where Fp = 0 exactly, beta = 0, or the
interval on which the sector [0, beta] holds). Everything is re-checked in numpy on P, T, G in
the original coordinates (:func:`check_certificate`), never taken from the solver.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import cvxpy as cp
import numpy as np

from ...base.progress import solver_warnings_rechecked
from ...base.errors import LmiInfeasible, LmiSolverFailure, NotStabilising, ParameterError
from ..lure.circle import sector
from ..lure.lure import transfer_function
from .saturated_loop import SaturatedLoop, saturated_loop

#: Objectives of the LMI: max log det W (volume), max scaling of the axis directions, or of a
#: box (its vertices) spanned by the chosen half-widths.
OBJECTIVES = ("logdet", "axes", "box")
#: Planing handled by the slab below the contact onset (Fp = 0 there) or as a sector.
PLANING_MODES = ("slab", "sector")
#: Default half-widths of the directions/box objective: the issue's targets [m, m/s, rad].
DEFAULT_DIRECTIONS = {"z": 3.0, "w": 1.5, "theta": math.radians(5.0)}
#: Strictness margin of the LMIs in the scaled coordinates.
LMI_MARGIN = 1e-7
#: Relative weight of log det in the directions/box objectives (keeps W well conditioned).
LOGDET_REGULARISATION = 1e-3
SOLVERS = ("CLARABEL", "SCS")
#: Iteration cap of the SCS fallback (first-order: slow to fail on an infeasible problem).
SCS_MAX_ITERS = 5000
#: Relative safety factor on the sampled planing sector bound beta (circle.sector samples
#: psi(y)/y densely and refines by Brent; the factor covers the remaining sampling error).
SECTOR_SAFETY = 1.0 + 1e-6


# --------------------------------------------------------------------------------------------
# Certificates

@dataclass(frozen=True)
class SaturationCertificate:
    """{x : (x - x_eq)^T P (x - x_eq) <= 1}: every trajectory of the full model with both
    limits starting inside converges to x_eq, with V' <= -2 alpha V.

    Attributes
    ----------
    state_names, x_eq, P : the ellipsoid
    G1, G2, T1, T2, tau : the sector-condition multipliers (P form)
    beta, y_max : planing sector [N s/m] and the interval |w - w_eq| <= y_max it holds on
    alpha : certified decay rate of the state [1/s] (V decays at 2 alpha)
    level : the solver's ellipsoid was scaled by 1/level (<= 1) so that every inclusion holds
        exactly in numpy
    residuals : numpy eigenvalue checks (max eigenvalue of the decrease LMI, < 0; min margin of
        each inclusion, >= 0)
    status, solver, solve_time_s, objective : solver outcome
    K : (2, n) the command law's Jacobian (state feedback + LADRC) over state_names
    """

    state_names: tuple
    x_eq: np.ndarray
    P: np.ndarray
    G1: np.ndarray
    G2: np.ndarray
    T1: np.ndarray
    T2: np.ndarray
    tau: float
    beta: float
    y_max: float
    alpha: float
    planing: str
    objective: str
    level: float
    residuals: dict
    status: str
    solver: str
    solve_time_s: float
    Kv: np.ndarray
    objective_value: float = math.nan
    directions: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """The number of the loop's states."""
        return self.P.shape[0]

    def intercepts(self) -> dict:
        """Half-width of the ellipsoid along each state axis through x_eq: 1/sqrt(P_ii)."""
        return {s: float(1.0 / math.sqrt(self.P[i, i])) for i, s in enumerate(self.state_names)}

    def semi_axes(self) -> dict:
        """Half-width of the projection on each axis: sqrt((P^-1)_ii)."""
        d = np.diag(np.linalg.inv(self.P))
        return {s: float(math.sqrt(d[i])) for i, s in enumerate(self.state_names)}

    def V(self, x) -> np.ndarray:
        """V(x) = (x - x_eq)^T P (x - x_eq) for states x of shape (..., n).

        Parameters
        ----------
        x : array_like
            States of shape (..., n) in ``state_names`` order (SI units, radians).

        Returns
        -------
        numpy.ndarray
            Values of shape (...); <= 1 inside the certified ellipsoid.
        """
        d = np.asarray(x, float) - self.x_eq
        return np.einsum("...i,ij,...j->...", d, self.P, d)

    def contains(self, x) -> np.ndarray:
        """Whether each state lies in the certified ellipsoid V(x) <= 1.

        Parameters
        ----------
        x : array_like
            States of shape (..., n) in ``state_names`` order (SI units, radians).

        Returns
        -------
        numpy.ndarray
            Booleans of shape (...).
        """
        return self.V(x) <= 1.0

    def sample(self, n: int, rng, *, boundary: bool = False, scale: float = 1.0) -> np.ndarray:
        """n states uniformly inside (or on ``scale`` x the boundary of) the ellipsoid."""
        d = self.n
        u = rng.standard_normal((n, d))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r = np.ones(n) if boundary else rng.random(n) ** (1.0 / d)
        L = np.linalg.cholesky(self.P)
        dx = np.linalg.solve(L.T, (u * (scale * r)[:, None]).T).T
        return self.x_eq + dx

    def slice(self, axes: tuple, point=None) -> tuple[np.ndarray, float, np.ndarray]:
        """Cut through the plane of two states, the others at ``point`` (default x_eq):
        ``(P2, level, centre)``, the cut = {u : (u - centre)^T P2 (u - centre) <= level}."""
        names = list(self.state_names)
        point = self.x_eq if point is None else np.asarray(point, float)
        i = [names.index(a) for a in axes]
        o = [k for k in range(len(names)) if k not in i]
        P11 = self.P[np.ix_(i, i)]
        P12 = self.P[np.ix_(i, o)]
        v = point[o] - self.x_eq[o]
        u0 = -np.linalg.solve(P11, P12 @ v) if o else np.zeros(2)
        schur = self.P[np.ix_(o, o)] - P12.T @ np.linalg.solve(P11, P12)
        return P11, 1.0 - float(v @ schur @ v), self.x_eq[i] + u0

    def as_dict(self) -> dict:
        """JSON-ready dict: P, intercepts, semi-axes, multipliers, decay rate [1/s], solver."""
        return {
            "state_names": list(self.state_names), "x_eq": self.x_eq.tolist(),
            "P": self.P.tolist(), "intercepts": self.intercepts(),
            "intercepts_display": display_intercepts(self.intercepts()),
            "semi_axes": self.semi_axes(), "alpha": self.alpha, "planing": self.planing,
            "beta_N_s_per_m": self.beta, "y_max_m_s": self.y_max, "objective": self.objective,
            "objective_value": self.objective_value, "directions": self.directions,
            "level": self.level, "solver": self.solver, "status": self.status,
            "solve_time_s": self.solve_time_s, "residuals": self.residuals,
            "G1": self.G1.tolist(), "G2": self.G2.tolist(),
            "T1": np.diag(self.T1).tolist(), "T2": np.diag(self.T2).tolist(), "tau": self.tau,
        }


def star_samples(gauge, x_eq, n: int, rng, *, boundary: bool = False, scale: float = 1.0,
                 basis=None) -> np.ndarray:
    """n states of a region star-shaped about x_eq whose ``gauge`` (rows of states -> values,
    homogeneous of degree one in x - x_eq) is <= 1 on it: along directions ``basis @ u``, u
    uniform on the unit sphere (basis: identity by default), at gauge r^(1/dim) with r
    uniform (inside) or ``scale`` (on the boundary). The hull's and the quartic's sampler."""
    x_eq = np.asarray(x_eq, float)
    dim = x_eq.size
    u = rng.standard_normal((n, dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    r = np.ones(n) if boundary else rng.random(n) ** (1.0 / dim)
    d = u if basis is None else u @ np.asarray(basis, float).T
    g = gauge(x_eq + d) if n else np.zeros(0)
    return x_eq + d * (scale * r / g)[:, None]


def display_intercepts(ic: dict) -> dict:
    """Intercepts with angles in degrees (labelled), for reports."""
    out = {}
    for k, v in ic.items():
        if k in ("theta", "delta_c", "delta_f"):
            out[f"{k}_deg"] = math.degrees(v)
        elif k == "q":
            out["q_deg_s"] = math.degrees(v)
        else:
            out[k] = v
    return out


def state_scales(names) -> np.ndarray:
    """State scales of the scaled LMI (conditioning only; the certificate is unscaled)."""
    s = {"z": 1.0, "w": 1.0, "q": 1.0, "theta": 0.1, "delta_c": 0.1, "delta_f": 0.1,
         "zhat1": 1.0, "zhat2": 1.0, "zhat3": 10.0, "zhat4": 100.0}
    return np.array([s.get(n, 1.0) for n in names])


def scaled_loop(loop: SaturatedLoop) -> SimpleNamespace:
    """The loop's matrices in the scaled coordinates x = D x_s of the LMIs (D =
    :func:`state_scales`; conditioning only): A, B_cmd, E, Kv, B1, B2, B3 (column), C (row),
    omega, and D itself."""
    D = state_scales(loop.state_names)
    Di = 1.0 / D
    return SimpleNamespace(
        D=D, A=Di[:, None] * loop.A * D[None, :], B_cmd=Di[:, None] * loop.B_cmd,
        E=loop.E * D[None, :], Kv=loop.Kv * D[None, :], B1=Di[:, None] * loop.B1,
        B2=Di[:, None] * loop.B2, B3=(Di * loop.B_planing).reshape(-1, 1),
        C=(loop.C * D).reshape(1, -1), omega=loop.omega)


def max_scaled_eig(M: np.ndarray) -> float:
    """The largest eigenvalue of the symmetric M after Jacobi scaling (diag(M)^-1/2 on both
    sides: the same inertia, better conditioned): the numpy re-check of a decrease LMI.
    Raises LmiSolverFailure if the eigenvalues do not converge."""
    d = np.abs(np.diag(M))
    scale = 1.0 / np.sqrt(np.where(d > 0, d, 1.0))
    try:
        return float(np.max(np.linalg.eigvalsh(scale[:, None] * M * scale[None, :])))
    except np.linalg.LinAlgError:
        raise LmiSolverFailure("the eigenvalues of the solver's solution do not converge") \
            from None


def decay_matrix(loop: SaturatedLoop, P, Kv, G1, G2, T1, T2, tau, beta, alpha, A=None):
    """The quadratic form of V' + 2 alpha V minus the S-procedure terms over
    [dx; phi1; phi2; psi] (P form, original coordinates); negative definite certifies."""
    A = loop.A if A is None else A
    n, nu = loop.n, len(loop.omega)
    om = loop.omega
    Cr = om[:, None] * (Kv - loop.E)
    B1, B2, B3 = loop.B1, loop.B2, loop.B_planing.reshape(-1, 1)
    M = np.zeros((n + 2 * nu + 1,) * 2)
    i1, i2, i3 = n, n + nu, n + 2 * nu
    M[:n, :n] = A.T @ P + P @ A + 2 * alpha * P
    M[:n, i1:i2] = P @ B1 + (Kv - G1).T @ T1
    M[:n, i2:i3] = P @ B2 + (Cr - G2).T @ T2
    M[:n, i3:] = P @ B3 + tau * beta * loop.C.reshape(-1, 1)
    M[i1:i2, i1:i2] = -2 * T1
    M[i1:i2, i2:i3] = -np.diag(om) @ T2
    M[i2:i3, i2:i3] = -2 * T2
    M[i3, i3] = -2 * tau
    return np.triu(M) + np.triu(M, 1).T


def check_certificate(loop, P, Kv, G1, G2, T1, T2, tau, beta, y_max, alpha, A=None) -> dict:
    """Numpy check of a certificate in P form: returns the residuals and the largest level
    c <= 1 with every inclusion exact. Raises LmiSolverFailure if the decrease matrix is not
    negative definite or P not positive definite."""
    parts = [P, Kv, G1, G2, T1, T2, np.atleast_1d(tau)]
    if not all(np.all(np.isfinite(a)) for a in parts):
        raise LmiSolverFailure("the solver's solution has non-finite entries")
    M = decay_matrix(loop, P, Kv, G1, G2, T1, T2, tau, beta, alpha, A)
    lam_M = max_scaled_eig(M)
    try:
        lam_P = float(np.min(np.linalg.eigvalsh(P)))
    except np.linalg.LinAlgError:
        raise LmiSolverFailure("the eigenvalues of the solver's P do not converge") from None
    if not (lam_P > 0 and np.all(np.diag(T1) > 0) and np.all(np.diag(T2) > 0) and tau >= 0):
        raise LmiSolverFailure(f"the solver's multipliers are not positive (min eig P "
                               f"{lam_P:.3g}, T1 {np.diag(T1)}, T2 {np.diag(T2)}, tau {tau:.3g})")
    if not lam_M < 0:
        raise LmiSolverFailure(f"the decrease LMI is not negative definite at the solver's "
                               f"solution (max eigenvalue of the scaled matrix {lam_M:.3g})")
    Pi = np.linalg.inv(P)
    ang = np.array([G1[i] @ Pi @ G1[i] for i in range(G1.shape[0])]) / loop.u0**2
    rate = np.array([G2[i] @ Pi @ G2[i] for i in range(G2.shape[0])]) / loop.rate_max**2
    wv = float(loop.C @ Pi @ loop.C) / y_max**2
    worst = max(float(ang.max()), float(rate.max()), wv)
    level = min(1.0, 1.0 / worst)
    res = {"decrease_max_eig_scaled": lam_M, "P_min_eig": lam_P,
           "angle_inclusion_use": ang.tolist(), "rate_inclusion_use": rate.tolist(),
           "w_inclusion_use": wv, "level": level}
    return res


def planing_sector(loop: SaturatedLoop, planing: str, y_max: float | None) -> tuple[float, float]:
    """(beta, y_max) of the planing treatment: the slab (beta = 0 up to the onset) or the
    sector [0, beta] of psi on |w - w_eq| <= y_max (beta from circle.sector, times
    SECTOR_SAFETY)."""
    if planing not in PLANING_MODES:
        raise ParameterError("planing", planing, f"one of {PLANING_MODES}")
    onset = loop.w_onset_margin
    if planing == "slab":
        if y_max is not None and not 0 < float(y_max) <= onset:
            raise ParameterError("y_max", y_max, f"in (0, {onset:.6g}] m/s for the slab "
                                                 "(below the planing onset)")
        return 0.0, float(onset if y_max is None else y_max)
    if y_max is None or not math.isfinite(float(y_max)) or float(y_max) <= 0:
        raise ParameterError("y_max", y_max, "a number > 0 [m/s] for the planing sector")
    s = sector(loop.psi, float(y_max))
    return float(s.beta) * SECTOR_SAFETY, float(y_max)


def direction_vectors(loop, directions, objective: str = "axes"):
    """({state: half-width}, vectors): the checked ``directions`` (default
    :data:`DEFAULT_DIRECTIONS`) and the vectors an objective asks to be inside: one a
    direction ("axes"), or the box's vertices ("box"; one of each +- pair)."""
    names = list(loop.state_names)
    d = dict(DEFAULT_DIRECTIONS if directions is None else directions)
    if not d:
        raise ParameterError("directions", d, "at least one {state: half-width}")
    for k, v in d.items():
        if k not in names:
            raise ParameterError("directions", k, f"state names of the loop {tuple(names)}")
        if isinstance(v, bool) or not (isinstance(v, (int, float)) and math.isfinite(v)
                                       and v > 0):
            raise ParameterError(f"directions[{k}]", v, "a half-width > 0 (SI, rad)")
    vecs = []
    if objective == "axes":
        for k, v in d.items():
            e = np.zeros(len(names))
            e[names.index(k)] = v
            vecs.append(e)
    else:  # box: the vertices, one of each +- pair
        keys = list(d)
        for signs in np.ndindex(*(2,) * (len(keys) - 1)):
            e = np.zeros(len(names))
            e[names.index(keys[0])] = d[keys[0]]
            for s, k in zip(signs, keys[1:]):
                e[names.index(k)] = d[k] * (1 if s == 0 else -1)
            vecs.append(e)
    return d, vecs


def lmi_problem(loop: SaturatedLoop, *, alpha: float, beta: float, y_max: float,
                objective: str, directions=None, synthesis: bool = False,
                pole_radius: float | None = None, alpha_linear: float | None = None,
                margin: float = LMI_MARGIN, anti_windup: bool = False,
                aw_bound: float | None = None):
    """The cvxpy problem (scaled coordinates) and a function returning the solution's
    P-form quantities. For ``synthesis`` the command law Kv is a variable (Y_K = Kv W) and
    ``loop.A`` must be the loop without feedback (the command enters via loop.B_cmd)."""
    n, nu = loop.n, len(loop.omega)
    sl = scaled_loop(loop)
    D, Di = sl.D, 1.0 / sl.D
    A, Bc, E, B1, B2, B3, C = sl.A, sl.B_cmd, sl.E, sl.B1, sl.B2, sl.B3, sl.C
    om = loop.omega
    W = cp.Variable((n, n), symmetric=True)
    s1 = cp.Variable(nu, pos=True)
    s2 = cp.Variable(nu, pos=True)
    s3 = cp.Variable(pos=True)
    Y1 = cp.Variable((nu, n))
    Y2 = cp.Variable((nu, n))
    S1, S2 = cp.diag(s1), cp.diag(s2)
    if synthesis:
        YK = cp.Variable((nu, n))
        AW = A @ W + Bc @ YK
        WKt = YK.T
    else:
        AW = A @ W
        WKt = W @ sl.Kv.T
        YK = None
    WCrt = (WKt - W @ E.T) @ np.diag(om)
    Z = np.zeros
    B1S1, B2S2 = B1 @ S1, B2 @ S2
    Z1 = Z2 = None
    if anti_windup:
        # B1 + R E1 with E1 = Z1 S1^-1: linear in Z1 (Gomes da Silva & Tarbouriech 2005)
        if loop.R_aw is None or not np.any(loop.R_aw):
            raise ParameterError("loop", loop.name, "a loop with a LESO (LADRC) for the "
                                                    "anti-windup synthesis")
        R = Di[:, None] * loop.R_aw
        Z1 = cp.Variable((R.shape[1], nu))
        Z2 = cp.Variable((R.shape[1], nu))
        B1S1 = B1S1 + R @ Z1
        B2S2 = B2S2 + R @ Z2
        aw_cons = []
        if aw_bound is not None:   # |E_ij| <= aw_bound  <=>  |Z_ij| <= aw_bound s_j (linear)
            for Zk, sk in ((Z1, s1), (Z2, s2)):
                aw_cons.append(cp.abs(Zk) <= float(aw_bound) * cp.vstack([sk] * R.shape[1]))
    blocks = [
        [AW + AW.T + 2 * alpha * W, B1S1 + WKt - Y1.T, B2S2 + WCrt - Y2.T,
         B3 * s3 + beta * (W @ C.T)],
        [(B1S1 + WKt - Y1.T).T, -2 * S1, -np.diag(om) @ S1, Z((nu, 1))],
        [(B2S2 + WCrt - Y2.T).T, (-np.diag(om) @ S1).T, -2 * S2, Z((nu, 1))],
        [(B3 * s3 + beta * (W @ C.T)).T, Z((1, nu)), Z((1, nu)), cp.reshape(-2 * s3, (1, 1), order="C")],
    ]
    M = cp.bmat(blocks)
    m = M.shape[0]
    Ms = (M + M.T) / 2
    cons = [Ms << -margin * np.eye(m), W >> margin * np.eye(n)]
    if anti_windup:
        cons += aw_cons
    for i in range(nu):
        cons.append(cp.bmat([[W, Y1[i:i + 1, :].T], [Y1[i:i + 1, :], np.array([[loop.u0[i] ** 2]])]])
                    >> 0)
        cons.append(cp.bmat([[W, Y2[i:i + 1, :].T],
                             [Y2[i:i + 1, :], np.array([[loop.rate_max[i] ** 2]])]]) >> 0)
    cons.append(C @ W @ C.T <= y_max**2)
    if beta == 0.0:
        cons.append(s3 <= 1.0)   # psi = 0 on the slab: its multiplier is irrelevant
    if alpha_linear is not None and alpha_linear > alpha:
        # the linear part (no saturation active) decays at alpha_linear with the same P
        cons.append(AW + AW.T + 2 * float(alpha_linear) * W << -margin * np.eye(n))
    if synthesis and pole_radius is not None:
        r = float(pole_radius)
        cons.append(cp.bmat([[-r * W, AW], [AW.T, -r * W]]) << 0)
    eta = None
    if objective == "logdet":
        obj = cp.Maximize(cp.log_det(W))
        dirs = {}
    else:
        dirs, vecs = direction_vectors(loop, directions, objective)
        eta = cp.Variable(pos=True)
        for e in vecs:
            es = (Di * e).reshape(-1, 1)
            cons.append(cp.bmat([[np.eye(1), eta * es.T], [eta * es, W]]) >> 0)
        obj = cp.Maximize(eta + LOGDET_REGULARISATION * cp.log_det(W) / n)
    prob = cp.Problem(obj, cons)

    def extract():
        vals = [W.value, s1.value, s2.value, s3.value, Y1.value, Y2.value]
        if YK is not None:
            vals.append(YK.value)
        if any(v is None or not np.all(np.isfinite(v)) for v in vals):
            raise LmiSolverFailure("the SDP solver returned no finite solution")
        Wv = W.value
        Ws = (Wv + Wv.T) / 2
        Wo = D[:, None] * Ws * D[None, :]          # original coordinates
        if np.min(np.linalg.eigvalsh(Wo)) <= 0:
            raise LmiSolverFailure("the solver's W is not positive definite")
        P = np.linalg.inv(Wo)
        P = (P + P.T) / 2
        with np.errstate(divide="ignore"):
            T1 = np.diag(1.0 / s1.value)
            T2 = np.diag(1.0 / s2.value)
            tau = 1.0 / float(s3.value)
        # Y = G_s W_s with G_s = G D and W_s^-1 = D P D: G = Y D P
        G1 = (Y1.value * D[None, :]) @ P
        G2 = (Y2.value * D[None, :]) @ P
        Kv = loop.Kv if YK is None else (YK.value * D[None, :]) @ P
        if Z1 is not None:
            extract.aw = np.hstack([Z1.value @ T1, Z2.value @ T2])
        return P, Kv, G1, G2, T1, T2, tau, (None if eta is None else float(eta.value))
    extract.aw = None
    return prob, extract, dirs


def solve_problem(prob, solver=None):
    """Solve with ``solver`` or Clarabel then SCS: (solver, status, seconds)."""
    order = [solver] if solver else list(SOLVERS)
    last = None
    for s in order:
        if s not in SOLVERS:
            raise ParameterError("solver", s, f"one of {SOLVERS}")
        t0 = time.perf_counter()
        opts = {"max_iters": SCS_MAX_ITERS} if s == "SCS" else {}
        try:
            with solver_warnings_rechecked("saturation LMI"):   # the numpy check decides
                prob.solve(solver=s, **opts)
        except cp.error.SolverError as exc:
            last = f"{s}: {exc}"
            continue
        dt = time.perf_counter() - t0
        if prob.status in ("optimal", "optimal_inaccurate"):
            return s, prob.status, dt
        last = f"{s}: {prob.status}"
        if prob.status in ("infeasible", "infeasible_inaccurate"):
            return s, prob.status, dt
    raise LmiSolverFailure(f"the SDP solver failed ({last})")


def certify(loop: SaturatedLoop, *, planing: str = "slab", y_max: float | None = None,
            objective: str = "logdet", directions=None, alpha: float = 0.0,
            solver: str | None = None) -> SaturationCertificate:
    """The largest certified ellipsoid of ``loop`` for the objective (module docstring).

    Parameters
    ----------
    loop : SaturatedLoop
        The loop with both servo limits (:func:`~.saturated_loop.saturated_loop`).
    planing : {"slab", "sector"}, optional
        "slab" (kept below the planing onset, Fp = 0 there) or "sector" (psi in [0, beta]
        on ``|w - w_eq| <= y_max``, ``y_max`` required).
    y_max : float, optional
        The sector's half-width [m/s] (with ``planing="sector"``).
    objective : {"logdet", "axes", "box"}, optional
        "logdet" (volume), "axes" (scale of each half-width in ``directions``), "box"
        (scale of the box they span).
    directions : dict, optional
        {state: half-width} (SI, rad); default :data:`DEFAULT_DIRECTIONS`.
    alpha : float, optional
        Decay-rate floor [1/s] (>= 0).
    solver : {"CLARABEL", "SCS"}, optional
        The SDP solver; default Clarabel, then SCS if it fails.

    Returns
    -------
    SaturationCertificate
        The ellipsoid {(x - x_eq)^T P (x - x_eq) <= 1}, its multipliers, the numpy
        re-check and the solver's outcome.

    Raises
    ------
    ParameterError
        Not a SaturatedLoop, an unknown objective or solver, a negative ``alpha``.
    NotStabilising
        The linear part is not Hurwitz (with margin alpha).
    LmiInfeasible
        No ellipsoid satisfies the conditions.
    LmiSolverFailure
        The solver failed or its solution failed the numpy check.
    """
    if not isinstance(loop, SaturatedLoop):
        raise ParameterError("loop", loop, "a SaturatedLoop (saturated_loop())")
    if objective not in OBJECTIVES:
        raise ParameterError("objective", objective, f"one of {OBJECTIVES}")
    alpha = float(alpha)
    if not (math.isfinite(alpha) and alpha >= 0):
        raise ParameterError("alpha", alpha, "a decay rate >= 0 [1/s]")
    re = float(np.max(loop.poles.real))
    if re >= -alpha:
        raise NotStabilising(f"the linear part of {loop.name or 'the loop'} has a pole with "
                             f"real part {re:.6g} 1/s, not below -alpha = {-alpha:g}: the gain "
                             f"does not stabilise it (with that decay rate)")
    beta, ym = planing_sector(loop, planing, y_max)
    if beta > 0:
        bmax = circle_beta_max(loop)
        if beta >= bmax:
            raise LmiInfeasible(
                f"no certified ellipsoid for {loop.name or 'the loop'} with the planing sector "
                f"beta = {beta:.6g} N s/m on |w - w_eq| <= {ym:.4g} m/s: the circle criterion "
                f"of the linear part fails beyond beta = {bmax:.6g} (necessary for the LMI)")
    margin, err, total = LMI_MARGIN, None, 0.0
    for _ in range(MARGIN_RETRIES):
        prob, extract, dirs = lmi_problem(loop, alpha=alpha, beta=beta, y_max=ym,
                                          objective=objective, directions=directions,
                                          margin=margin)
        try:
            return _finish(loop, prob, extract, dirs, solver, alpha, beta, ym, planing,
                           objective, spent=total)
        except LmiSolverFailure as exc:     # inaccurate: more strictness, solve again
            err = exc
            if "non-finite" in str(exc) or "not positive definite" in str(exc) \
                    and "W" in str(exc):
                raise
            total += getattr(exc, "solve_time_s", 0.0)
            margin *= 100.0
    raise err


#: Solves with a 100x larger strictness margin when the numpy check rejects a solution.
MARGIN_RETRIES = 3


def _finish(loop, prob, extract, dirs, solver, alpha, beta, ym, planing, objective, A=None,
            what="the loop", spent=0.0):
    s, status, dt = solve_problem(prob, solver)
    if status.startswith("infeasible"):
        raise LmiInfeasible(f"no certified ellipsoid for {loop.name or what}: the LMI is "
                            f"infeasible ({s}: {status}; alpha = {alpha:g} 1/s, planing "
                            f"{planing}, |w - w_eq| <= {ym:.4g} m/s)")
    P, Kv, G1, G2, T1, T2, tau, eta = extract()
    try:
        res = check_certificate(loop, P, Kv, G1, G2, T1, T2, tau, beta, ym, alpha, A)
    except LmiSolverFailure as exc:
        exc.solve_time_s = dt
        raise
    level = res["level"]
    return SaturationCertificate(
        state_names=loop.state_names, x_eq=np.array(loop.x_eq), P=P / level, G1=G1, G2=G2,
        T1=T1, T2=T2, tau=tau, beta=beta, y_max=ym, alpha=alpha, planing=planing,
        objective=objective, level=level, residuals=res, status=status, solver=s,
        solve_time_s=dt, Kv=Kv, objective_value=float(prob.value) if eta is None else eta,
        directions=dict(dirs))


def circle_beta_max(loop: SaturatedLoop, n: int = 4000) -> float:
    """sup beta with Re[1 + beta G(j omega)] > 0 for all omega, G = C (sI - A)^-1 (-B3) the
    linear part from psi to w - w_eq: the circle criterion, necessary for the decrease LMI
    with the planing sector (it is the LMI's psi block as the ellipsoid shrinks to x_eq)."""
    G = transfer_function(loop.A, -loop.B_planing, loop.C)
    lam = np.abs(np.linalg.eigvals(loop.A))
    lam = lam[lam > 0]
    om = np.concatenate([[0.0], np.logspace(np.log10(lam.min()) - 3, np.log10(lam.max()) + 3, n)])
    g = G(1j * om).real
    m = float(g.min())
    return math.inf if m >= 0 else -1.0 / m


def best_sector_certificate(loop: SaturatedLoop, *, objective: str = "logdet",
                            directions=None, alpha: float = 0.0, y_values=None,
                            solver: str | None = None) -> SaturationCertificate:
    """The planing sector's certificate with the best objective over a few intervals y_max
    beyond the onset (default 1.02 .. 2.2 x the onset margin; infeasible ones skipped)."""
    ys = (np.asarray(y_values, float) if y_values is not None
          else loop.w_onset_margin * np.array([1.02, 1.1, 1.25, 1.5]))
    best, err = None, None
    for y in ys:
        try:
            c = certify(loop, planing="sector", y_max=float(y), objective=objective,
                        directions=directions, alpha=alpha, solver=solver)
        except LmiInfeasible as exc:     # the sector grows with y_max: wider is no better
            err = exc
            break
        except LmiSolverFailure as exc:
            err = exc
            continue
        if best is None or c.objective_value > best.objective_value:
            best = c
    if best is None:
        raise err
    return best


__all__ = ["SaturatedLoop", "SaturationCertificate", "saturated_loop", "certify",
           "best_sector_certificate", "check_certificate", "decay_matrix", "planing_sector",
           "OBJECTIVES", "PLANING_MODES", "DEFAULT_DIRECTIONS"]
