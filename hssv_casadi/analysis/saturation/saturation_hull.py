"""Certified regions with both servo limits that are the convex hull of several ellipsoids
(docs/saturation.md §7): a composite quadratic Lyapunov function (T. Hu & Z. Lin, "Composite
quadratic Lyapunov functions for constrained control systems", IEEE TAC 48(3), 2003) with the
generalized sector conditions of :mod:`hssv_casadi.analysis.saturation.saturation_lmi`.

For ellipsoids E_j = {x : x^T W_j^-1 x <= 1}, j = 1..J, the function
``V_c(x) = min over gamma in the simplex of x^T (sum_j gamma_j W_j)^-1 x`` is C^1, convex, and
its unit level set is the convex hull of the E_j. Its gradient at x is 2 xi with
xi = W(gamma*)^-1 x, and every j with gamma*_j > 0 has xi^T W_j xi = V_c(x) (the minimiser's
optimality conditions), the largest of all j. Writing x = sum_j gamma_j W_j xi, the sector
conditions with w = sum_j gamma_j Y_j xi (|w_i| <= u0_i on the hull when every E_j satisfies
the inclusion of its own Y_j), and common multipliers S1, S2, the derivative splits as
``V_c' + 2 alpha V_c <= sum_j gamma_j zeta^T H_j zeta + lam sum_j gamma_j sum_k xi^T (W_k - W_j) xi``
with H_j the W-form block of analysis.saturation for (W_j, Y1_j, Y2_j) and the coupling
``- lam sum_k (W_k - W_j)`` in its state block. The last sum is <= 0 (the active j are the
largest), so ``H_j < 0`` for every j certifies that the hull is invariant and V_c decays at
rate 2 alpha on it. The LMI is linear for fixed lam (a scalar searched over a short list).
With lam = 0 it is the union of J ellipsoids certified with common multipliers.

Planing is taken as the slab (the hull below the planing onset: max_j C W_j C^T <= y_max^2).
Each ellipsoid is stretched along one direction (z, w, theta by default): the objective is the
largest eta with eta * d_j in E_j for every direction d_j.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.linalg import solve_continuous_lyapunov

from ...base.progress import solver_warnings_rechecked
from ...base.errors import LmiInfeasible, LmiSolverFailure, NotStabilising, ParameterError
from ...model.params import Params
from . import saturation_lmi as sat
from . import saturation_synthesis as syn

#: Coupling multipliers tried (the best certified eta is kept; 0 = union of ellipsoids).
DEFAULT_LAMBDAS = (0.0, 1.0, 10.0)


@dataclass(frozen=True)
class HullCertificate:
    """The convex hull of ellipsoids {dx^T P_j dx <= 1} about x_eq, certified invariant with
    V_c' <= -2 alpha V_c for the loop with both limits (module docstring).

    Attributes
    ----------
    state_names, x_eq : the loop's states and equilibrium
    P : (J, n, n) the ellipsoids' matrices (original coordinates, after the level scaling)
    directions : {state: half-width} the ellipsoid j was stretched along (SI, rad)
    eta : scale of the directions certified (eta >= 1: every direction's target inside)
    lam, alpha, level : coupling multiplier, decay rate [1/s], level scaling applied (<= 1)
    residuals : numpy re-check (largest Jacobi-scaled eigenvalue of each H_j, inclusion uses)
    """

    state_names: tuple
    x_eq: np.ndarray
    P: np.ndarray
    directions: dict
    eta: float
    lam: float
    alpha: float
    level: float
    y_max: float
    residuals: dict
    status: str
    solver: str
    solve_time_s: float
    Kv: np.ndarray
    tried: list = field(default_factory=list)
    planing: str = "slab"
    objective: str = "hull"
    axis_intercepts: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """The number of the loop's states."""
        return self.P.shape[1]

    def gauge(self, x) -> np.ndarray:
        """sqrt(V_c) at rows x (states, not deviations): the hull's gauge, by the second-order
        cone programme min sum_j |L_j^T y_j| s.t. sum_j y_j = x - x_eq (P_j = L_j L_j^T)."""
        d = np.atleast_2d(np.asarray(x, float)) - self.x_eq
        Ls = [np.linalg.cholesky(P) for P in self.P]
        y = [cp.Variable(self.n) for _ in Ls]
        target = cp.Parameter(self.n)
        prob = cp.Problem(cp.Minimize(sum(cp.norm(L.T @ yj) for L, yj in zip(Ls, y))),
                          [sum(y) == target])
        out = np.empty(d.shape[0])
        for k, row in enumerate(d):
            nr = float(np.linalg.norm(row))
            if nr == 0.0:
                out[k] = 0.0
                continue
            target.value = row / nr               # homogeneous: solve at unit length
            with solver_warnings_rechecked("hull gauge"):   # only "optimal" is kept
                prob.solve(solver="CLARABEL")
            if prob.status != "optimal" or prob.value is None:
                raise LmiSolverFailure(f"the hull's gauge did not solve ({prob.status})")
            out[k] = nr * float(prob.value)
        return out

    def V(self, x) -> np.ndarray:
        """V_c(x), the square of the hull's gauge, at rows x (states, not deviations).

        Parameters
        ----------
        x : array_like
            (n,) or (k, n) states in ``state_names`` order (SI units, radians).

        Returns
        -------
        numpy.ndarray
            (k,) values; <= 1 inside the certified region.

        Raises
        ------
        LmiSolverFailure
            The gauge's cone programme did not solve.
        """
        return self.gauge(x) ** 2

    def contains(self, x) -> np.ndarray:
        """Whether each row of x lies in the hull (gauge <= 1).

        Parameters
        ----------
        x : array_like
            (n,) or (k, n) states in ``state_names`` order (SI units, radians).

        Returns
        -------
        numpy.ndarray
            (k,) booleans.

        Raises
        ------
        LmiSolverFailure
            The gauge's cone programme did not solve.
        """
        return self.gauge(x) <= 1.0

    def intercepts(self) -> dict:
        """Half-width of the hull along each state axis through x_eq (the smaller sign),
        computed once by :meth:`axis_intercepts` when the certificate is made."""
        return dict(self.axis_intercepts) if self.axis_intercepts else self.axis_intercepts_now()

    def axis_intercepts_now(self) -> dict:
        """Half-width of the hull along each state axis through x_eq (the smaller sign) [SI, rad].

        Computed now, by the gauge (:meth:`intercepts` returns the ones stored at creation).
        """
        out = {}
        for i, s in enumerate(self.state_names):
            e = np.zeros(self.n)
            e[i] = 1.0
            g = self.gauge(np.vstack([self.x_eq + e, self.x_eq - e]))
            out[s] = float(1.0 / g.max())
        return out

    def ellipsoid_intercepts(self) -> list:
        """Each ellipsoid's own intercepts (1/sqrt(P_j,ii))."""
        return [{s: float(1.0 / math.sqrt(P[i, i])) for i, s in enumerate(self.state_names)}
                for P in self.P]

    def sample(self, n: int, rng, *, boundary: bool = False, scale: float = 1.0) -> np.ndarray:
        """n states inside (radius r^(1/dim) of the gauge, r uniform) or on ``scale`` x the
        boundary of the hull, along directions uniform on the unit sphere."""
        return sat.star_samples(self.gauge, self.x_eq, n, rng, boundary=boundary, scale=scale)

    def as_dict(self) -> dict:
        """JSON-ready dict: the ellipsoids, intercepts, decay rate [1/s], solver outcome."""
        return {"certificate": "convex hull of ellipsoids (composite quadratic)",
                "state_names": list(self.state_names), "x_eq": self.x_eq.tolist(),
                "P": self.P.tolist(), "directions": self.directions, "eta": self.eta,
                "intercepts": self.intercepts(),
                "intercepts_display": sat.display_intercepts(self.intercepts()),
                "ellipsoid_intercepts": self.ellipsoid_intercepts(), "lam": self.lam,
                "alpha": self.alpha, "level": self.level, "planing": self.planing,
                "y_max_m_s": self.y_max, "residuals": self.residuals, "status": self.status,
                "solver": self.solver, "solve_time_s": self.solve_time_s, "tried": self.tried}


def hull_blocks(loop, W, Y1, Y2, s1, s2, alpha, lam, j):
    """H_j of the module docstring over [dx; eta1; eta2] (W-form; numpy or cvxpy
    operands, original or scaled coordinates as given). Planing is the slab: no psi block."""
    nu = len(loop.omega)
    om = np.diag(loop.omega)
    A, E, Kv, B1, B2 = loop.A, loop.E, loop.Kv, loop.B1, loop.B2
    Wj = W[j]
    S1, S2 = (cp.diag(s1), cp.diag(s2)) if isinstance(s1, cp.Expression) else \
        (np.diag(s1), np.diag(s2))
    coup = sum(lam * (W[k] - Wj) for k in range(len(W)) if k != j) if len(W) > 1 else 0.0
    AW = A @ Wj
    WKt = Wj @ Kv.T
    WCrt = (WKt - Wj @ E.T) @ om
    x1 = B1 @ S1 + WKt - Y1[j].T
    x2 = B2 @ S2 + WCrt - Y2[j].T
    if isinstance(Wj, cp.Expression):
        H = cp.bmat([[AW + AW.T + 2 * alpha * Wj - coup, x1, x2],
                     [x1.T, -2 * S1, -om @ S1],
                     [x2.T, (-om @ S1).T, -2 * S2]])
        return (H + H.T) / 2
    n = Wj.shape[0]
    H = np.zeros((n + 2 * nu,) * 2)
    H[:n, :n] = AW + AW.T + 2 * alpha * Wj - coup
    H[:n, n:n + nu] = x1
    H[:n, n + nu:] = x2
    H[n:n + nu, n:n + nu] = -2 * S1
    H[n:n + nu, n + nu:] = -om @ S1
    H[n + nu:, n + nu:] = -2 * S2
    H = np.triu(H) + np.triu(H, 1).T
    return H


def _solve(loop, alpha, lam, vecs, y_max, margin, solver):
    n, nu, J = loop.n, len(loop.omega), len(vecs)
    ls = sat.scaled_loop(loop)
    D, Di, C = ls.D, 1.0 / ls.D, ls.C
    W = [cp.Variable((n, n), symmetric=True) for _ in range(J)]
    Y1 = [cp.Variable((nu, n)) for _ in range(J)]
    Y2 = [cp.Variable((nu, n)) for _ in range(J)]
    s1, s2 = cp.Variable(nu, pos=True), cp.Variable(nu, pos=True)
    eta = cp.Variable(pos=True)
    cons = []
    for j in range(J):
        H = hull_blocks(ls, W, Y1, Y2, s1, s2, alpha, lam, j)
        cons += [H << -margin * np.eye(H.shape[0]), W[j] >> margin * np.eye(n)]
        for i in range(nu):
            cons.append(cp.bmat([[W[j], Y1[j][i:i + 1, :].T],
                                 [Y1[j][i:i + 1, :], np.array([[loop.u0[i] ** 2]])]]) >> 0)
            cons.append(cp.bmat([[W[j], Y2[j][i:i + 1, :].T],
                                 [Y2[j][i:i + 1, :], np.array([[loop.rate_max[i] ** 2]])]]) >> 0)
        cons.append(C @ W[j] @ C.T <= y_max ** 2)
        es = (Di * vecs[j]).reshape(-1, 1)
        cons.append(cp.bmat([[np.eye(1), eta * es.T], [eta * es, W[j]]]) >> 0)
    obj = cp.Maximize(eta + sat.LOGDET_REGULARISATION * sum(cp.log_det(w) for w in W) / n)
    prob = cp.Problem(obj, cons)
    s, status, dt = sat.solve_problem(prob, solver)
    if status.startswith("infeasible"):
        return None, s, status, dt
    vals = [w.value for w in W] + [y.value for y in Y1 + Y2] + [s1.value, s2.value]
    if any(v is None or not np.all(np.isfinite(v)) for v in vals):
        raise LmiSolverFailure("the SDP solver returned no finite solution")
    Wo = [D[:, None] * ((w.value + w.value.T) / 2) * D[None, :] for w in W]
    Y1o = [y.value * D[None, :] for y in Y1]     # Y = G W in original coordinates
    Y2o = [y.value * D[None, :] for y in Y2]
    return (Wo, Y1o, Y2o, np.asarray(s1.value, float), np.asarray(s2.value, float)), s, \
        status, dt


def check_hull(loop, W, Y1, Y2, s1, s2, alpha, lam, y_max) -> dict:
    """Numpy re-check in original coordinates: every H_j negative definite (Jacobi-scaled),
    W_j > 0, S > 0, and the largest level c <= 1 with every inclusion exact. Raises
    LmiSolverFailure otherwise."""
    if not (np.all(s1 > 0) and np.all(s2 > 0)):
        raise LmiSolverFailure(f"the hull's multipliers are not positive ({s1}, {s2})")
    eigs, uses = [], []
    for j in range(len(W)):
        lam_W = float(np.min(np.linalg.eigvalsh(W[j])))
        if not lam_W > 0:
            raise LmiSolverFailure(f"the hull's W_{j} is not positive definite ({lam_W:.3g})")
        e = sat.max_scaled_eig(hull_blocks(loop, W, Y1, Y2, s1, s2, alpha, lam, j))
        if not e < 0:
            raise LmiSolverFailure(f"the hull's decrease LMI {j} is not negative definite at "
                                   f"the solver's solution (max eigenvalue {e:.3g})")
        eigs.append(e)
        Wi = np.linalg.inv(W[j])
        ang = [float(Y1[j][i] @ Wi @ Y1[j][i]) / loop.u0[i] ** 2 for i in range(len(s1))]
        rate = [float(Y2[j][i] @ Wi @ Y2[j][i]) / loop.rate_max[i] ** 2 for i in range(len(s2))]
        wv = float(loop.C @ W[j] @ loop.C) / y_max ** 2
        uses.append({"angle": ang, "rate": rate, "w": wv})
    worst = max(max(u["angle"] + u["rate"] + [u["w"]]) for u in uses)
    return {"decrease_max_eig_scaled": eigs, "inclusion_use": uses,
            "level": min(1.0, 1.0 / worst)}


def certify_hull(loop: sat.SaturatedLoop, *, directions=None, alpha: float = 0.0,
                 lams=DEFAULT_LAMBDAS, solver: str | None = None) -> HullCertificate:
    """The largest certified hull of ellipsoids, one stretched along each of ``directions``
    (default z 3 m, w 1.5 m/s, theta 5 deg), for the loop with both limits and decay rate
    ``alpha`` on it; the best over the coupling multipliers ``lams``.

    Raises NotStabilising, LmiInfeasible (for every lam), LmiSolverFailure.
    """
    if not isinstance(loop, sat.SaturatedLoop):
        raise ParameterError("loop", loop, "a SaturatedLoop (saturated_loop())")
    alpha = float(alpha)
    if not (math.isfinite(alpha) and alpha >= 0):
        raise ParameterError("alpha", alpha, "a decay rate >= 0 [1/s]")
    lams = tuple(lams)
    if not lams or any(isinstance(v, bool) or not isinstance(v, (int, float))
                       or not math.isfinite(v) or v < 0 for v in lams):
        raise ParameterError("lams", lams, "a non-empty list of multipliers >= 0")
    re = float(np.max(loop.poles.real))
    if re >= -alpha:
        raise NotStabilising(f"the linear part of {loop.name or 'the loop'} has a pole with "
                             f"real part {re:.6g} 1/s, not below -alpha = {-alpha:g}")
    dirs, vecs = sat.direction_vectors(loop, directions)
    y_max = loop.w_onset_margin
    best, tried, total, errors = None, [], 0.0, []
    for lam in lams:
        margin = sat.LMI_MARGIN
        for _ in range(sat.MARGIN_RETRIES):
            sol, s, status, dt = _solve(loop, alpha, float(lam), vecs, y_max, margin, solver)
            total += dt
            if sol is None:
                tried.append({"lam": float(lam), "status": status})
                break
            try:
                res = check_hull(loop, *sol, alpha, float(lam), y_max)
            except LmiSolverFailure as exc:
                errors.append(str(exc))
                margin *= 100.0
                continue
            Wo = sol[0]
            c = res["level"]
            P = np.array([np.linalg.inv(c * w) for w in Wo])
            P = (P + np.transpose(P, (0, 2, 1))) / 2
            eta = min(math.sqrt(c) / math.sqrt(float(v @ np.linalg.inv(w) @ v))
                      for v, w in zip(vecs, Wo))
            tried.append({"lam": float(lam), "status": status, "eta": eta})
            if best is None or eta > best[0]:
                best = (eta, float(lam), P, c, res, status, s)
            break
        else:
            tried.append({"lam": float(lam), "status": "failed the numpy check"})
    if best is None:
        if errors:
            raise LmiSolverFailure(f"the hull LMI's solutions failed the numpy check: "
                                   f"{errors[-1]}")
        raise LmiInfeasible(f"no certified hull for {loop.name or 'the loop'} with decay rate "
                            f"{alpha:g} 1/s (every coupling {lams} infeasible)")
    eta, lam, P, c, res, status, s = best
    cert = HullCertificate(state_names=tuple(loop.state_names), x_eq=np.array(loop.x_eq),
                           P=P, directions=dict(dirs), eta=float(eta), lam=lam,
                           alpha=alpha, level=float(c), y_max=float(y_max), residuals=res,
                           status=status, solver=s, solve_time_s=total,
                           Kv=np.array(loop.Kv), tried=tried)
    return dataclasses.replace(cert, axis_intercepts=cert.axis_intercepts_now())


def linear_decay_certificate(loop: sat.SaturatedLoop, alpha: float) -> dict:
    """The unsaturated loop's decay rate: its largest pole real part and a Lyapunov matrix P
    with (A + alpha I)^T P + P (A + alpha I) = -I, checked positive definite (numpy)."""
    A = loop.A + float(alpha) * np.eye(loop.n)
    P = solve_continuous_lyapunov(A.T, -np.eye(loop.n))
    P = (P + P.T) / 2
    lam_min = float(np.min(np.linalg.eigvalsh(P)))
    res = float(np.max(np.abs(A.T @ P + P @ A + np.eye(loop.n))))
    return {"alpha": float(alpha), "max_real_pole": float(np.max(loop.poles.real)),
            "P_min_eig": lam_min, "lyapunov_residual": res,
            "certified": bool(lam_min > 0 and res < 1e-6)}


#: The law's candidates (docs/saturation.md §7): quadratic box syntheses whose first direction's
#: half-width is scaled by these factors (the depth is the easy axis; a smaller weight on it
#: leaves the law room for w and theta); the candidate whose hull is largest is kept.
LAW_FIRST_AXIS_FACTORS = (1.0, 2.0 / 3.0, 1.0 / 3.0)


@dataclass(frozen=True)
class HullSynthesis:
    """A law synthesised for the hull certificate: ``result`` (K, delta_ff, x_ref, loop: the
    quadratic box synthesis it came from), its hull ``certificate`` at the region's decay
    rate, and ``linear``: the unsaturated loop's decay certificate at ``alpha``."""

    result: syn.SynthesisResult
    certificate: HullCertificate
    linear: dict
    alpha: float
    alpha_region: float
    tried: list

    @property
    def K(self) -> np.ndarray:
        """The synthesised (2, 6) gain over [z, w, q, theta, delta_c, delta_f]."""
        return self.result.K

    def law(self) -> dict:
        """The law as a JSON-ready dict (K, delta_ff, x_ref, the sign convention)."""
        return self.result.law()


def synthesize_hull(base: Params | None = None, *, alpha: float = 2.0,
                    alpha_region: float | None = None, directions=None,
                    factors=LAW_FIRST_AXIS_FACTORS, lams=DEFAULT_LAMBDAS,
                    solver: str | None = None) -> HullSynthesis:
    """For each factor, the quadratic box synthesis (:func:`saturation_synthesis.synthesize`,
    decay ``alpha`` on the linear loop, ``alpha_region`` on the region, the first direction's
    half-width times the factor), then its hull certificate at ``alpha_region`` along
    ``directions``; the largest hull (eta) is kept. Raises as the syntheses and certify_hull
    do when every candidate fails."""
    dirs = dict(sat.DEFAULT_DIRECTIONS if directions is None else directions)
    factors = tuple(factors)
    if not factors or any(isinstance(f, bool) or not isinstance(f, (int, float))
                          or not math.isfinite(f) or f <= 0 for f in factors):
        raise ParameterError("factors", factors, "a non-empty list of numbers > 0")
    a_reg = float(alpha) if alpha_region is None else float(alpha_region)
    best, tried, last = None, [], None
    first = next(iter(dirs)) if dirs else None
    for f in factors:
        law_dirs = dict(dirs)
        if first is not None:
            law_dirs[first] = dirs[first] * float(f)
        try:
            r = syn.synthesize(base, alpha=alpha, objective="box", directions=law_dirs,
                               alpha_region=alpha_region, solver=solver)
            c = certify_hull(r.loop, directions=dirs, alpha=a_reg, lams=lams, solver=solver)
        except (LmiInfeasible, LmiSolverFailure, NotStabilising) as exc:
            tried.append({"factor": float(f), "error": str(exc)})
            last = exc
            continue
        tried.append({"factor": float(f), "eta": c.eta, "lam": c.lam})
        if best is None or c.eta > best[1].eta:
            best = (r, c)
    if best is None:
        raise last
    r, c = best
    return HullSynthesis(result=r, certificate=c, linear=linear_decay_certificate(r.loop, alpha),
                         alpha=float(alpha), alpha_region=a_reg, tried=tried)


__all__ = ["HullCertificate", "HullSynthesis", "certify_hull", "check_hull", "hull_blocks",
           "linear_decay_certificate", "synthesize_hull", "DEFAULT_LAMBDAS",
           "LAW_FIRST_AXIS_FACTORS"]
