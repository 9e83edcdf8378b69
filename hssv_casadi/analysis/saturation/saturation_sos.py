"""Certified regions with both servo limits bounded by a quartic form: a homogeneous
polynomial Lyapunov function found by sum of squares (docs/saturation.md §8), with the
generalized sector conditions of :mod:`hssv_casadi.analysis.saturation.saturation_lmi`.

In coordinates ``dx = T xs`` (T from a quadratic certificate of the same loop, P = L L^T,
T = L^-T: its ellipsoid is the unit ball; conditioning only) the certificate is a positive
definite quartic form p(xs) with

* decrease: ``p' <= -4 alpha p`` wherever the sector conditions hold, i.e. with
  ``z = (xs, phi1 / u0, phi2 / rate_max)`` the quartic form
  ``-(grad p . f(z) + 4 alpha p) + sum_i sigma_i(z) h_i(z)`` is a sum of squares, where
  ``h_i(z) = phi_i (phi_i - v_i + w_i) <= 0`` are the four sector conditions (angle and rate of
  each servo, w = G dx) and sigma_i = z^T S_i z, S_i >= 0 (the S-procedure; -sigma_i h_i >= 0);
* inclusion: ``p(xs) - (g_k^T xs)^4`` a sum of squares for each row g_k of the sector
  auxiliaries G (scaled by the limit) and of the planing slab (w - w_eq over the onset
  margin), so that on {p <= 1} every |w_k| <= its limit and Fp = 0 exactly.

Then {p <= 1} is invariant and the gauge ``p^(1/4)`` (homogeneous of degree 1, as sqrt(V) of
an ellipsoid) decays at least like e^(-alpha t): the strict reading of the decay-rate floor.
V = p^(1/2) has V' <= -2 alpha V. p = (dx^T P dx)^2 of the quadratic certificate is one
feasible point, so the quartic is never smaller than that ellipsoid (same G).

For fixed auxiliaries G the conditions are linear in (p, S_i) (a semidefinite programme);
G is improved by alternation: with p and the S_i fixed, the decrease is linear in G, and a
new G maximises its margin with the inclusion imposed on 3,000 seeded points of {p = 1}
(a heuristic: every G is then certified again by the SOS programme above, which alone
decides). Every certificate is re-checked in numpy (:func:`check_sos`): each Gram matrix is
corrected to make its polynomial identity exact and its smallest eigenvalue must be > 0.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from ...base.errors import LmiInfeasible, LmiSolverFailure, ParameterError
from ...model.params import Params
from . import saturation_lmi as sat
from .sos import QuarticForms, certified_min_eig

#: Alternations of the auxiliaries G after the first certificate (each: one heuristic
#: update of G and one SOS certificate; the largest certified eta is kept).
DEFAULT_ITERATIONS = 3
#: Strictness margin of the Gram matrices (scaled coordinates, the unit ball ~ the ellipsoid),
#: multiplied by 100 (and kept for the later alternations) when a solution fails the numpy
#: check: on the 6-state loops 1e-7 fails it by the solver's residuals on 715 coefficients.
SOS_MARGIN = 1e-7
#: The largest number of alternations accepted (each round is one SOS solve, ~15 s).
MAX_ITERATIONS = 20
#: Points of {p = 1} on which the heuristic G update imposes the inclusion.
G_SAMPLES = 3000
#: Levels tried when an inclusion fails its numpy check at level 1 ({p <= level}).
LEVELS = (1.0, 0.999, 0.99, 0.95, 0.9)


@dataclass(frozen=True)
class SosCertificate:
    """{x : p(T^-1 (x - x_eq)) <= 1}, p a quartic form: every trajectory of the full model
    with both limits starting inside stays inside and converges, the gauge p^(1/4) decaying
    at least like e^(-alpha t) (module docstring).

    Attributes
    ----------
    state_names, x_eq : the loop's states and equilibrium
    T : (n, n) the coordinates dx = T xs of the form
    exponents, coeffs : p(xs) = sum_k coeffs[k] prod_i xs_i^exponents[k][i] (degree 4)
    G1, G2 : (2, n) the sector auxiliaries (w = G dx, original coordinates)
    eta : scale of the directions certified (eta >= 1: every direction's target inside)
    alpha, level : decay rate [1/s]; the level the form was divided by (<= 1)
    residuals : numpy re-check (smallest corrected Gram eigenvalue of each condition)
    iterations : the certified eta after each alternation of G (the first: G of the ellipsoid)
    """

    state_names: tuple
    x_eq: np.ndarray
    T: np.ndarray
    exponents: tuple
    coeffs: np.ndarray
    G1: np.ndarray
    G2: np.ndarray
    directions: dict
    eta: float
    alpha: float
    level: float
    y_max: float
    residuals: dict
    status: str
    solver: str
    solve_time_s: float
    Kv: np.ndarray
    iterations: list = field(default_factory=list)
    ellipsoid_eta: float = math.nan
    planing: str = "slab"
    objective: str = "sos quartic"

    @property
    def n(self) -> int:
        """The number of the loop's states."""
        return self.T.shape[0]

    def form(self, x) -> np.ndarray:
        """p at rows x (states, not deviations)."""
        xs = np.linalg.solve(self.T, (np.atleast_2d(np.asarray(x, float)) - self.x_eq).T).T
        E = np.array(self.exponents)
        return np.prod(xs[:, None, :] ** E[None, :, :], axis=2) @ self.coeffs

    def gauge(self, x) -> np.ndarray:
        """p^(1/4): homogeneous of degree 1 in x - x_eq, <= 1 on the certified region."""
        return np.maximum(self.form(x), 0.0) ** 0.25

    def V(self, x) -> np.ndarray:
        """p^(1/2), with V' <= -2 alpha V on the region."""
        return self.gauge(x) ** 2

    def contains(self, x) -> np.ndarray:
        """Whether each row of x lies in the certified region (gauge p^(1/4) <= 1).

        Parameters
        ----------
        x : array_like
            (n,) or (k, n) states in ``state_names`` order (SI units, radians).

        Returns
        -------
        numpy.ndarray
            (k,) booleans.
        """
        return self.gauge(x) <= 1.0

    def intercepts(self) -> dict:
        """Half-width along each state axis through x_eq (p is even: both signs alike)."""
        out = {}
        for i, s in enumerate(self.state_names):
            e = np.zeros(self.n)
            e[i] = 1.0
            out[s] = float(1.0 / self.gauge(self.x_eq + e)[0])
        return out

    def sample(self, n: int, rng, *, boundary: bool = False, scale: float = 1.0) -> np.ndarray:
        """n states inside (gauge r^(1/dim), r uniform) or on ``scale`` x the boundary, along
        directions uniform on the sphere of the form's coordinates."""
        return sat.star_samples(self.gauge, self.x_eq, n, rng, boundary=boundary, scale=scale,
                                basis=self.T)

    def as_dict(self) -> dict:
        """JSON-ready dict: the quartic form, multipliers, intercepts, decay rate [1/s], solver."""
        return {"certificate": "quartic form (sum of squares), gauge p^(1/4)",
                "state_names": list(self.state_names), "x_eq": self.x_eq.tolist(),
                "T": self.T.tolist(), "exponents": [list(e) for e in self.exponents],
                "coeffs": self.coeffs.tolist(), "G1": self.G1.tolist(), "G2": self.G2.tolist(),
                "directions": self.directions, "eta": self.eta,
                "ellipsoid_eta": self.ellipsoid_eta, "intercepts": self.intercepts(),
                "intercepts_display": sat.display_intercepts(self.intercepts()),
                "alpha": self.alpha, "level": self.level, "planing": self.planing,
                "y_max_m_s": self.y_max, "residuals": self.residuals, "status": self.status,
                "solver": self.solver, "solve_time_s": self.solve_time_s,
                "iterations": self.iterations}


# --------------------------------------------------------------------------------------------
# The conditions

@dataclass(frozen=True)
class _Setup:
    """The loop in the form's coordinates: z = (xs, phi1 / u0, phi2 / rate_max)."""

    n: int
    nu: int
    T: np.ndarray
    F: np.ndarray            # xs' = F z (inside the planing slab)
    a: list                  # h_i = sym(a_i, b_i), b_i = b0_i + [g_i; 0]
    b0: list
    slab: np.ndarray         # (w - w_eq) / onset margin as a row on xs
    x4: QuarticForms         # forms of xs
    z4: QuarticForms         # forms of z
    grad: object             # c_p -> grad p . F z
    embed: object


def _setup(loop: sat.SaturatedLoop, T: np.ndarray) -> _Setup:
    n, nu = loop.n, len(loop.omega)
    N = n + 2 * nu
    U, R = np.diag(loop.u0), np.diag(loop.rate_max)
    Ti = np.linalg.inv(T)
    F = Ti @ np.hstack([loop.A @ T, loop.B1 @ U, loop.B2 @ R])
    Cr = loop.Cr
    a, b0 = [], []
    for i in range(nu):           # phi1_i (phi1_i - v_i + w1_i) / u0_i^2
        ai = np.zeros(N)
        ai[n + i] = 1.0
        bi = ai.copy()
        bi[:n] = -(loop.Kv[i] @ T) / loop.u0[i]
        a.append(ai)
        b0.append(bi)
    for i in range(nu):           # phi2_i (phi2_i - rho_i + w2_i) / r_i^2, rho = Cr dx - om phi1
        ai = np.zeros(N)
        ai[n + nu + i] = 1.0
        bi = ai.copy()
        bi[:n] = -(Cr[i] @ T) / loop.rate_max[i]
        bi[n + i] = loop.omega[i] * loop.u0[i] / loop.rate_max[i]
        a.append(ai)
        b0.append(bi)
    x4, z4 = QuarticForms(n), QuarticForms(N)
    return _Setup(n=n, nu=nu, T=T, F=F, a=a, b0=b0, slab=(loop.C @ T) / loop.w_onset_margin,
                  x4=x4, z4=z4, grad=z4.gradient_field_map(x4, F), embed=z4.embed_map(x4))


def _sym(a, b) -> np.ndarray:
    return 0.5 * (np.outer(a, b) + np.outer(b, a))


def _sector_forms(st: _Setup, g: np.ndarray) -> list:
    out = []
    for k in range(len(st.a)):
        b = st.b0[k].copy()
        b[:st.n] += g[k]
        out.append(_sym(st.a[k], b))
    return out


def _inclusion_rows(st: _Setup, g: np.ndarray) -> list:
    return [np.asarray(r, float) for r in g] + [st.slab]


def _decrease_form(st: _Setup, c_p, S, g, alpha) -> np.ndarray:
    """-(grad p . f + 4 alpha p) + sum_i (z^T S_i z) h_i(z), numpy."""
    H = _sector_forms(st, g)
    c = -(st.grad @ c_p + 4.0 * alpha * (st.embed @ c_p))
    for Si, Hi in zip(S, H):
        c = c + st.z4.product(Si, Hi)
    return c


def _solve_sos(st: _Setup, g, alpha, targets, margin, solver):
    """The SOS programme for fixed auxiliaries g: min t with p(targets) <= t."""
    x4, z4 = st.x4, st.z4
    nx2, nz2, N = len(x4.m2), len(z4.m2), z4.N
    Qp = cp.Variable((nx2, nx2), symmetric=True)
    c_p = x4.gram_map() @ cp.vec(Qp, order="F")
    Qd = cp.Variable((nz2, nz2), symmetric=True)
    S = [cp.Variable((N, N), symmetric=True) for _ in st.a]
    H = _sector_forms(st, g)
    dec = -(st.grad @ c_p + 4.0 * alpha * (st.embed @ c_p))
    dec = dec + sum(z4.product_map(Hi) @ cp.vec(Si, order="F") for Si, Hi in zip(S, H))
    cons = [dec == z4.gram_map() @ cp.vec(Qd, order="F"), Qd >> margin * np.eye(nz2),
            Qp >> margin * np.eye(nx2)] + [Si >> 0 for Si in S]
    Cs = []
    for row in _inclusion_rows(st, g):
        Ci = cp.Variable((nx2, nx2), symmetric=True)
        Cs.append(Ci)
        cons += [c_p - x4.fourth_power(row) == x4.gram_map() @ cp.vec(Ci, order="F"),
                 Ci >> margin * np.eye(nx2)]
    t = cp.Variable()
    E = np.array(x4.m4)
    for xs in targets:
        cons.append((np.prod(xs[None, :] ** E, axis=1)) @ c_p <= t)
    prob = cp.Problem(cp.Minimize(t), cons)
    s, status, dt = sat.solve_problem(prob, solver)
    if status.startswith("infeasible"):
        return None, s, status, dt
    vals = [Qp.value, Qd.value] + [v.value for v in S + Cs]
    if any(v is None or not np.all(np.isfinite(v)) for v in vals):
        raise LmiSolverFailure("the SDP solver returned no finite solution")
    c = x4.gram_map() @ Qp.value.flatten(order="F")
    grams = {"p": Qp.value, "decrease": Qd.value, "inclusion": [C.value for C in Cs]}
    return (c, [(v.value + v.value.T) / 2 for v in S], grams), s, status, dt


def check_sos(st: _Setup, c_p, S, g, alpha, grams) -> dict:
    """Numpy re-check of a solution: each multiplier S_i made positive semidefinite (shifted
    by its most negative eigenvalue if any), the decrease form recomputed from (p, S_i, g)
    and its Gram matrix corrected to the exact identity: smallest eigenvalue > 0; p's Gram
    > 0; each inclusion at the largest of LEVELS whose Gram (the solver's, plus the PSD Gram of
    the fourth power's share) is > 0. Returns the residuals and the level (p is then divided
    by it); raises LmiSolverFailure."""
    c_p = np.asarray(c_p, float)
    if not np.all(np.isfinite(c_p)):
        raise LmiSolverFailure("the SOS solution has non-finite coefficients")
    S = [np.array(Si, float) for Si in S]
    shifts = []
    for k, Si in enumerate(S):
        lo = float(np.linalg.eigvalsh(Si).min())
        shift = max(0.0, -lo) * (1.0 + 1e-9)
        S[k] = Si + shift * np.eye(Si.shape[0])
        shifts.append(shift)
    e_p = certified_min_eig(st.x4, c_p, grams["p"])
    if not e_p > 0:
        raise LmiSolverFailure(f"the quartic form is not certified positive definite (smallest "
                               f"corrected Gram eigenvalue {e_p:.3g})")
    e_d = certified_min_eig(st.z4, _decrease_form(st, c_p, S, g, alpha), grams["decrease"])
    if not e_d > 0:
        raise LmiSolverFailure(f"the decrease condition is not a sum of squares at the solver's "
                               f"solution (smallest corrected Gram eigenvalue {e_d:.3g})")
    rows = _inclusion_rows(st, g)
    fourth = [st.x4.fourth_power(row) for row in rows]
    fourth_grams = [st.x4.quadratic_square_gram(np.outer(row, row)) for row in rows]
    for level in LEVELS:
        eigs = []
        for f4, Gg, Ci in zip(fourth, fourth_grams, grams["inclusion"]):
            # p / level - (g xs)^4 = (p - (g xs)^4) / level + (1 / level - 1) (g xs)^4
            eigs.append(certified_min_eig(st.x4, c_p / level - f4, np.asarray(Ci) / level
                                          + (1.0 / level - 1.0) * Gg))
        if min(eigs) > 0:
            return {"p_min_eig": e_p, "decrease_min_eig": e_d, "inclusion_min_eig": eigs,
                    "multiplier_shifts": shifts, "level": level}
    raise LmiSolverFailure(f"an inclusion of the quartic region is not certified at any level "
                           f"of {LEVELS} (smallest corrected Gram eigenvalue {min(eigs):.3g})")


def _improve_aux(st: _Setup, c_p, S, g0, alpha, rng, solver):
    """Heuristic: with p and S_i fixed, the auxiliaries maximising the decrease margin, each
    |g_k xs| <= 1 imposed on G_SAMPLES points of {p = 1}. None if the solver fails."""
    n, N, z4 = st.n, st.z4.N, st.z4
    G = cp.Variable(g0.shape)
    Ea = np.zeros((N, n))
    Ea[:n, :] = np.eye(n)
    c = -(st.grad @ c_p + 4.0 * alpha * (st.embed @ c_p))
    for k in range(len(st.a)):
        b = st.b0[k] + Ea @ G[k]
        a = st.a[k]
        Hk = 0.5 * (cp.reshape(a, (N, 1), order="C") @ cp.reshape(b, (1, N), order="C")
                    + cp.reshape(b, (N, 1), order="C") @ cp.reshape(a, (1, N), order="C"))
        c = c + z4.product_map(S[k]) @ cp.vec(Hk, order="F")   # (z^T S z)(z^T H z) sym. in S, H
    Qd = cp.Variable((len(z4.m2),) * 2, symmetric=True)
    m = cp.Variable()
    X = rng.standard_normal((G_SAMPLES, n))
    X = X / np.maximum(st.x4.evaluate(c_p, X), 1e-300)[:, None] ** 0.25
    prob = cp.Problem(cp.Maximize(m), [c == z4.gram_map() @ cp.vec(Qd, order="F"),
                                       Qd >> m * np.eye(len(z4.m2)),
                                       cp.abs(X @ G.T) <= 0.999])
    try:
        _, status, _ = sat.solve_problem(prob, solver)
    except LmiSolverFailure:
        return None
    if status.startswith("infeasible") or G.value is None or not np.all(np.isfinite(G.value)):
        return None
    return np.array(G.value)


def certify_sos(loop: sat.SaturatedLoop, *, alpha: float = 2.0, directions=None,
                iterations: int = DEFAULT_ITERATIONS, seed: int = 20221115,
                solver: str | None = None) -> SosCertificate:
    """The largest certified quartic region along ``directions`` (default z 3 m, w 1.5 m/s,
    theta 5 deg; the objective: the largest eta with eta x each direction inside) for the loop
    with both limits and decay rate ``alpha`` on the whole region; ``iterations``
    alternations of the sector auxiliaries after the first (module docstring). Planing: the
    slab.

    Raises NotStabilising, LmiInfeasible (no quadratic start, or the SOS programme),
    LmiSolverFailure (a solution failing the numpy check).
    """
    key = _cache_key(loop, alpha, directions, iterations, seed, solver)
    if key is not None and key in _CERTIFIED:
        return _CERTIFIED[key]
    cert = _certify_sos(loop, alpha=alpha, directions=directions, iterations=iterations,
                        seed=seed, solver=solver)
    if key is not None:
        _CERTIFIED[key] = cert
    return cert


#: certify_sos's certificates in this process, by the exact inputs (a pure function of them:
#: the loop's matrices, limits and parameters, alpha, directions, iterations, seed, solver).
#: One SOS solve is ~26 s on 2 cores; the report and the tests ask for the same one.
_CERTIFIED: dict = {}


def _cache_key(loop, alpha, directions, iterations, seed, solver):
    """The key of :data:`_CERTIFIED`, None when an input is not of the checked kinds (the
    uncached call then refuses it by name)."""
    if not isinstance(loop, sat.SaturatedLoop):
        return None
    h = hashlib.sha256()
    for f in dataclasses.fields(loop):              # every field of the loop, exactly
        v = getattr(loop, f.name)
        if isinstance(v, Params):
            v = v.to_vector()
        if isinstance(v, np.ndarray):
            h.update(f"{f.name}:{v.dtype}{v.shape}".encode())
            h.update(np.ascontiguousarray(v).tobytes())
        else:
            h.update(f"{f.name}:{v!r}".encode())
    dirs = sorted(directions.items()) if isinstance(directions, dict) else directions
    h.update(repr((alpha, dirs, iterations, seed, solver)).encode())
    return h.hexdigest()


def _certify_sos(loop: sat.SaturatedLoop, *, alpha: float = 2.0, directions=None,
                 iterations: int = DEFAULT_ITERATIONS, seed: int = 20221115,
                 solver: str | None = None) -> SosCertificate:
    if not isinstance(loop, sat.SaturatedLoop):
        raise ParameterError("loop", loop, "a SaturatedLoop (saturated_loop())")
    alpha = float(alpha)
    if not (math.isfinite(alpha) and alpha >= 0):
        raise ParameterError("alpha", alpha, "a decay rate >= 0 [1/s]")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) \
            or not 0 <= iterations <= MAX_ITERATIONS:
        raise ParameterError("iterations", iterations, f"an integer in [0, {MAX_ITERATIONS}]")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")
    dirs, vecs = sat.direction_vectors(loop, directions)
    # the start: the quadratic certificate along the same directions (its P scales, its G)
    base = sat.certify(loop, planing="slab", objective="axes", directions=dirs, alpha=alpha,
                       solver=solver)
    L = np.linalg.cholesky(base.P)
    T = np.linalg.inv(L.T)
    st = _setup(loop, T)
    g = np.vstack([base.G1[i] @ T / loop.u0[i] for i in range(st.nu)]
                  + [base.G2[i] @ T / loop.rate_max[i] for i in range(st.nu)])
    targets = [np.linalg.solve(T, v) for v in vecs]
    base_eta = min(1.0 / math.sqrt(float(v @ base.P @ v)) for v in vecs)
    rng = np.random.default_rng(seed)
    best, history, total, last_err = None, [], 0.0, None
    margin = SOS_MARGIN
    for it in range(iterations + 1):
        res = None
        for _ in range(sat.MARGIN_RETRIES):     # a failed numpy check: a 100x margin, kept
            sol, s, status, dt = _solve_sos(st, g, alpha, targets, margin, solver)
            total += dt
            if sol is None:
                break
            try:
                res = check_sos(st, sol[0], sol[1], g, alpha, sol[2])
                break
            except LmiSolverFailure as exc:
                last_err = exc
                margin *= 100.0
        if sol is None:
            history.append({"iteration": it, "status": status})
            if best is None:
                raise LmiInfeasible(f"no certified quartic region for {loop.name or 'the loop'}"
                                    f" with decay rate {alpha:g} 1/s ({s}: {status})")
            break
        c_p = sol[0]
        if res is None:
            history.append({"iteration": it, "status": status, "check": str(last_err)})
        else:
            c_p = c_p / res["level"]
            eta = min(float(st.x4.evaluate(c_p, xs[None, :])[0]) ** -0.25 for xs in targets)
            history.append({"iteration": it, "status": status, "eta": eta})
            if best is None or eta > best[0]:
                best = (eta, c_p, g.copy(), res, status, s)
        if it == iterations:
            break
        g_new = _improve_aux(st, sol[0], sol[1], g, alpha, rng, solver)
        if g_new is None:
            break
        g = g_new
    if best is None:
        raise LmiSolverFailure(f"every quartic certificate failed the numpy check: {last_err}")
    eta, c_p, g, res, status, s = best
    nu = st.nu
    Ti = np.linalg.inv(T)
    G1 = np.vstack([loop.u0[i] * g[i] @ Ti for i in range(nu)])
    G2 = np.vstack([loop.rate_max[i] * g[nu + i] @ Ti for i in range(nu)])
    return SosCertificate(state_names=tuple(loop.state_names), x_eq=np.array(loop.x_eq), T=T,
                          exponents=tuple(st.x4.m4), coeffs=np.asarray(c_p, float), G1=G1,
                          G2=G2, directions=dict(dirs), eta=float(eta), alpha=alpha,
                          level=float(res["level"]), y_max=float(loop.w_onset_margin),
                          residuals=res, status=status, solver=s, solve_time_s=total,
                          Kv=np.array(loop.Kv), iterations=history,
                          ellipsoid_eta=float(base_eta))


__all__ = ["SosCertificate", "certify_sos", "check_sos", "DEFAULT_ITERATIONS", "MAX_ITERATIONS",
           "SOS_MARGIN"]
