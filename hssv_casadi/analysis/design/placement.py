"""State-feedback gains by pole placement, in the paper's sign convention delta = +K x.

The robust design of the paper (Bai & Song 2022, section 3.1, steps 1-4; after Kautsky,
Nichols & Van Dooren 1985) is :func:`robust_place`:

1. QR of B = [U0 U1] [Z; 0]; for every requested pole lambda_i, QR of
   [U1^T (A - lambda_i I)]^H = [S^_i S_i] [R_i; 0]: the columns of S_i are an orthonormal basis
   of the eigenvectors x_i that some K can give to lambda_i (``(A + B K) x_i = lambda_i x_i``).
2. X(zeta) = [S_1 zeta_1, ..., S_n zeta_n]; the objective is
   kappa_F(X) = ||X||_F ||X^-1||_F.
3. zeta is moved along quasi-Newton (BFGS) directions with an inexact line search (the
   Armijo-Goldstein rule), with the analytic gradient of log kappa_F^2.
4. Stop when the gradient is small; K = Z^-1 U0^T (X Lambda X^-1 - A)
   (the paper's Eq. 30 prints "- Lambda"; ``- A`` is what makes A + B K = X Lambda X^-1).

Complex-conjugate pairs use the real and imaginary parts of the eigenvector (u, v), so X and
K are real: A_cl [u v] = [u v] [[a, b], [-b, a]] for the pole a + i b.

kappa_F depends on how the columns of X are scaled; the eigenvectors of a given K are only
defined up to scale. Every design here is therefore measured two ways:

* ``kappa_F``: the smallest kappa_F over column scalings of the eigenvector matrix of
  A + B K, which is the sum of the eigenvalue condition numbers sum_j ||x_j|| ||y_j||
  (y_j the left eigenvectors, y_j^H x_j = 1): a property of K alone. The robust optimum
  reaches it (the scaling is part of zeta); it is the number designs are compared on.
* ``kappa_F_unit``: kappa_F of the eigenvector matrix with unit-length columns (what
  ``numpy.linalg.eig`` or ``scipy.signal.place_poles`` give; about 71.2 for YT on the
  paper's problem).

The baselines (scipy ``place_poles`` YT and KNV0, python-control ``place``) are computed on the
same problem in the same call.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ...base.errors import DesignNotAccepted, PlacementError
from ..linear.conditioning import (condition_number_2, condition_number_fro, conditioning,
                                   match_poles, readonly)
from .optimise import bfgs_minimise


#: Closed-loop poles must match the request to this relative error (docs/model.md §10).
POLE_RTOL = 1e-8

_EPS = np.finfo(float).eps


# --------------------------------------------------------------------------------------
# Validation and the problem's structure (step 1)
# --------------------------------------------------------------------------------------
def _matrix(name: str, value, shape_text: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise PlacementError(name, value, f"a real matrix of shape {shape_text}") from None
    if a.ndim != 2:
        raise PlacementError(name, f"array of shape {a.shape}", f"a 2-D matrix {shape_text}")
    if not np.all(np.isfinite(a)):
        raise PlacementError(name, value, "finite entries")
    return a


def validate_problem(A, B, poles) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Check shapes, finiteness and the pole set; returns (A, B, poles as complex).

    The poles must be closed under conjugation (a complex pole needs its conjugate, as often)
    and no pole may be repeated more than rank(B) times (exact equality, as scipy counts).
    """
    A = _matrix("A", A, "(n, n)")
    n = A.shape[0]
    if A.shape != (n, n) or n < 1:
        raise PlacementError("A", f"array of shape {A.shape}", "a square matrix (n, n), n >= 1")
    B = _matrix("B", B, f"({n}, m)")
    if B.shape[0] != n or B.shape[1] < 1:
        raise PlacementError("B", f"array of shape {B.shape}",
                             f"shape ({n}, m) with m >= 1 (as many rows as A)")
    try:
        p = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError):
        raise PlacementError("poles", poles, f"{n} real or complex numbers") from None
    if p.ndim != 1 or p.size != n:
        raise PlacementError("poles", poles, f"a 1-D sequence of n = {n} poles (one per state)")
    if not np.all(np.isfinite(p)):
        raise PlacementError("poles", poles, "finite poles")
    upper = np.sort_complex(p[p.imag > 0])
    lower = np.sort_complex(np.conj(p[p.imag < 0]))
    if upper.size != lower.size or np.any(upper != lower):
        raise PlacementError("poles", poles.tolist() if hasattr(poles, "tolist") else poles,
                             "a set closed under complex conjugation (each complex pole with "
                             "its conjugate, equally often)")
    sv = np.linalg.svd(B, compute_uv=False)
    rank_b = int(np.sum(sv > max(B.shape) * _EPS * sv[0])) if sv[0] > 0 else 0
    if rank_b == 0:
        raise PlacementError("B", "a zero matrix", "an input matrix of rank >= 1")
    for q in p:
        k = int(np.sum(p == q))
        if k > rank_b:
            raise PlacementError("poles", poles if not hasattr(poles, "tolist") else
                                 poles.tolist(),
                                 f"no pole repeated more than rank(B) = {rank_b} times "
                                 f"({q} is repeated {k} times)")
    return A, B, p


@dataclass(frozen=True)
class _Group:
    """One real pole (one column of X) or one complex pair (two columns u, v)."""

    pole: complex        # the pole (for a pair: the one with positive imaginary part)
    S: np.ndarray        # orthonormal basis of its admissible eigenvectors (n x r)
    pair: bool
    sl: slice            # its parameters in theta (r real, or 2 r for a pair)
    cols: slice          # its columns in X


@dataclass(frozen=True)
class _Problem:
    A: np.ndarray
    U0: np.ndarray
    Z: np.ndarray
    Vr: np.ndarray       # K = Vr K_eff (B of reduced column rank)
    groups: tuple
    Lam: np.ndarray      # real block-diagonal Lambda matching the columns of X
    n_theta: int
    poles: np.ndarray    # requested poles in X's column order (pairs: a+ib, a-ib)


def _problem(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> _Problem:
    n = A.shape[0]
    # reduce B to full column rank r: B V_r (the design lives in that input subspace)
    _, sv, Vt = np.linalg.svd(B)
    r = int(np.sum(sv > max(B.shape) * _EPS * sv[0]))
    Vr = Vt[:r].T
    Q, Rb = np.linalg.qr(B @ Vr, mode="complete")
    U0, U1, Z = Q[:, :r], Q[:, r:], Rb[:r, :]
    scale = max(np.linalg.norm(A, 2), float(np.max(np.abs(poles))), 1e-300)
    # PBH: (A, B) is controllable iff U1^T (A - lambda I) has full row rank n - r at every
    # eigenvalue of A. Eigenvalues of a defective A are computed only to ~sqrt(eps)
    # relative, so the rank test uses sqrt(eps) (a controllable mode is far above it). A mode
    # below the tolerance cannot be moved by any K: it is refused as "numerically
    # uncontrollable at tolerance t", unless the requested poles contain it (then it stays
    # where it is, as scipy's place_poles leaves it, and the others are placed).
    fixed: list[complex] = []
    if r < n:
        free = list(poles)
        for lam in np.linalg.eigvals(A):
            tol = math.sqrt(_EPS) * max(np.linalg.norm(A, 2), abs(lam), 1e-300)
            smin = np.linalg.svd(U1.T @ (A - lam * np.eye(n)), compute_uv=False)[-1]
            if smin > tol:
                continue
            match = [i for i, q in enumerate(free) if abs(q - lam) <= tol]
            if not match:
                raise PlacementError(
                    "(A, B)", f"numerically uncontrollable at tolerance {tol:.3g}: the "
                    f"eigenvalue {complex(lam):.6g} of A has PBH smallest singular value "
                    f"{smin:.3g} <= {tol:.3g} (no gain moves it)",
                    "a controllable pair, or poles that include that eigenvalue (it then "
                    "stays fixed)")
            fixed.append(free.pop(match[0]))
    groups, order, lam_blocks = [], [], []
    k = col = 0
    for q in poles:                       # keep the user's order; pairs at the upper pole
        if q.imag < 0:
            continue
        pair = q.imag > 0
        if r < n:
            N = U1.T @ (A - q * np.eye(n))
            tol = math.sqrt(_EPS) * scale
            if any(q == f for f in fixed):
                # a fixed mode: its eigenvector lies in the whole null space of N (dimension
                # r + the rank lost at q)
                _, svn, Vh = np.linalg.svd(N)
                rank = int(np.sum(svn > tol))
                S = Vh[rank:].conj().T
            else:
                Qs, Rs = np.linalg.qr(N.conj().T, mode="complete")
                S = Qs[:, n - r:]
                d = np.abs(np.diag(Rs))
                if d.size and d.min() <= tol:
                    raise PlacementError(
                        "(A, B)", f"numerically uncontrollable at tolerance {tol:.3g} at the "
                                  f"pole {q:.6g} (PBH: |R| diagonal {d.min():.3g})",
                        "a controllable pair")
        else:
            S = np.eye(n, dtype=complex if pair else float)
        m = S.shape[1]
        if not pair:
            S = S.real
            groups.append(_Group(complex(q), S, False, slice(k, k + m), slice(col, col + 1)))
            lam_blocks.append(np.array([[q.real]]))
            order.append(q.real)
            k, col = k + m, col + 1
        else:
            groups.append(_Group(complex(q), S, True, slice(k, k + 2 * m),
                                 slice(col, col + 2)))
            lam_blocks.append(np.array([[q.real, q.imag], [-q.imag, q.real]]))
            order += [q, np.conj(q)]
            k, col = k + 2 * m, col + 2
    Lam = np.zeros((n, n))
    c = 0
    for blk in lam_blocks:
        s = blk.shape[0]
        Lam[c:c + s, c:c + s] = blk
        c += s
    return _Problem(A, U0, Z, Vr, tuple(groups), Lam, k, np.array(order, dtype=complex))


# --------------------------------------------------------------------------------------
# Objective and gradient (steps 2 and 4)
# --------------------------------------------------------------------------------------
def _x_of(prob: _Problem, theta: np.ndarray) -> np.ndarray:
    n = prob.A.shape[0]
    X = np.empty((n, n))
    for g in prob.groups:
        t = theta[g.sl]
        if g.pair:
            r = t.size // 2
            x = g.S @ (t[:r] + 1j * t[r:])
            X[:, g.cols.start] = x.real
            X[:, g.cols.start + 1] = x.imag
        else:
            X[:, g.cols.start] = g.S @ t
    return X


def _grad_theta(prob: _Problem, G: np.ndarray) -> np.ndarray:
    """Chain rule from d(phi)/dX to d(phi)/d(theta)."""
    out = np.empty(prob.n_theta)
    for g in prob.groups:
        if g.pair:
            gu, gv = G[:, g.cols.start], G[:, g.cols.start + 1]
            Sr, Si = g.S.real, g.S.imag
            # u = Sr a - Si b, v = Si a + Sr b
            r = g.S.shape[1]
            out[g.sl.start:g.sl.start + r] = Sr.T @ gu + Si.T @ gv
            out[g.sl.start + r:g.sl.stop] = -Si.T @ gu + Sr.T @ gv
        else:
            out[g.sl] = g.S.T @ G[:, g.cols.start]
    return out


def log_kappa2_and_gradient(prob: _Problem, theta: np.ndarray) -> tuple[float, np.ndarray]:
    """phi(theta) = log kappa_F(X)^2 = log ||X||_F^2 + log ||X^-1||_F^2 and d(phi)/d(theta).

    d||X||_F^2 = 2 tr(X^T dX) and d||Y||_F^2 = -2 tr(Y Y^T Y dX) for Y = X^-1, so
    d(phi)/dX = 2 X / ||X||_F^2 - 2 Y^T Y Y^T / ||Y||_F^2. Singular X: (inf, nan).
    """
    X = _x_of(prob, theta)
    try:
        Y = np.linalg.inv(X)
    except np.linalg.LinAlgError:
        return math.inf, np.full(prob.n_theta, np.nan)
    a = float(np.sum(X * X))
    b = float(np.sum(Y * Y))
    if not (np.isfinite(b) and a > 0 and b > 0):
        return math.inf, np.full(prob.n_theta, np.nan)
    G = 2.0 * X / a - 2.0 * (Y.T @ Y @ Y.T) / b
    return math.log(a) + math.log(b), _grad_theta(prob, G)


def _rescaled(prob: _Problem, theta: np.ndarray) -> np.ndarray:
    """theta with each group's columns scaled optimally (closed form): minimising
    (sum_g d_g^2 C_g)(sum_g R_g / d_g^2) over d gives d_g^4 = R_g / C_g, where C_g is the
    group's squared column norms of X and R_g the squared row norms of X^-1."""
    X = _x_of(prob, theta)
    Y = np.linalg.inv(X)
    out = theta.copy()
    for g in prob.groups:
        C = float(np.sum(X[:, g.cols] ** 2))
        R = float(np.sum(Y[g.cols, :] ** 2))
        out[g.sl] *= (R / C) ** 0.25
    return out / np.linalg.norm(out)


def _theta_from_gain(prob: _Problem, A: np.ndarray, B: np.ndarray, K: np.ndarray):
    """Coordinates zeta of the eigenvectors of A + B K in the bases S_i (None if they are
    not those of the requested poles)."""
    lam, V = np.linalg.eig(A + B @ K)
    used = np.zeros(lam.size, bool)
    theta = np.empty(prob.n_theta)
    for g in prob.groups:
        d = np.where(used, np.inf, np.abs(lam - g.pole))
        j = int(np.argmin(d))
        if d[j] > 1e-6 * max(abs(g.pole), 1.0):
            return None
        used[j] = True
        if g.pair:
            for jj in np.flatnonzero(~used):          # its conjugate is used too
                if abs(lam[jj] - np.conj(g.pole)) <= 1e-6 * max(abs(g.pole), 1.0):
                    used[jj] = True
                    break
            z = g.S.conj().T @ V[:, j]
            theta[g.sl] = np.concatenate([z.real, z.imag])
        else:
            theta[g.sl] = g.S.T @ V[:, j].real
    return theta


# --------------------------------------------------------------------------------------
# Baselines
# --------------------------------------------------------------------------------------
def place_scipy(A, B, poles, method: str = "YT") -> tuple[np.ndarray, np.ndarray]:
    """(K, X) from ``scipy.signal.place_poles`` with A + B K having the requested poles and
    eigenvector matrix X (columns normalised to unit length)."""
    import scipy.signal   # deferred: scipy.signal is 0.6 s of a start (docs/architecture.md)

    res = scipy.signal.place_poles(np.asarray(A, float), np.asarray(B, float), poles,
                                   method=method)
    K = -np.asarray(res.gain_matrix)
    _, X = np.linalg.eig(np.asarray(A, float) + np.asarray(B, float) @ K)
    return K, X


@dataclass(frozen=True)
class Baseline:
    """A baseline design on the same problem (``K`` None when the method refused it)."""

    method: str
    K: np.ndarray | None
    poles: np.ndarray | None          # achieved, ordered as requested
    pole_error_rel: float
    kappa_F: float                    # min over column scalings
    kappa_F_unit: float
    kappa_2_unit: float
    note: str = ""

    @property
    def places_poles(self) -> bool:
        """Whether the method gave a gain whose poles are within ``POLE_RTOL`` relative."""
        return self.K is not None and self.pole_error_rel <= POLE_RTOL


def _baseline(method: str, A, B, poles) -> Baseline:
    nan = math.nan
    poles = np.asarray(poles)
    if np.iscomplexobj(poles) and np.all(poles.imag == 0):
        poles = poles.real              # the same dtype as a user passing real poles
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if method == "control.place":
                import control   # deferred: python-control is 1 s of a start

                K = -np.asarray(control.place(A, B, poles))
            else:
                K, _ = place_scipy(A, B, poles, method=method.split()[-1])
        note = "; ".join(str(w.message) for w in caught)
    except (ValueError, np.linalg.LinAlgError) as exc:
        return Baseline(method, None, None, nan, nan, nan, nan, f"refused: {exc}")
    c = conditioning(A + B @ K)
    achieved, err = match_poles(c.eigenvalues, poles)
    return Baseline(method, readonly(K), readonly(achieved), err, c.kappa_F, c.kappa_F_unit,
                    c.kappa_2_unit, note)


BASELINE_METHODS = ("scipy YT", "scipy KNV0", "control.place")

#: Methods a caller can ask for by name (controllers.pole_placement_gain, ``hssv design``).
PLACEMENT_METHODS = ("robust", "YT", "KNV0")


# --------------------------------------------------------------------------------------
# The robust design
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PlacementResult:
    """A robust pole assignment and its baselines (+K convention: A + B K has the poles).

    Attributes
    ----------
    K : numpy.ndarray
        (m, n) gain.
    X : numpy.ndarray
        (n, n) real eigenvector matrix of A + B K found by the optimiser (a complex pair as
        its real and imaginary parts), columns ordered as ``requested_poles``.
    kappa_F : float
        kappa_F(X) of the optimum (= the smallest over column scalings).
    kappa_F_unit : float
        kappa_F of the unit-column (complex) eigenvector matrix of A + B K.
    kappa_2, kappa_2_unit : float
        kappa_2(X) of the returned X, and that of the unit-column one.
    requested_poles, achieved_poles : numpy.ndarray
        Complex poles [1/s], achieved ordered as requested.
    pole_error_rel : float
        ``max |achieved - requested| / |requested|``.
    iterations, total_iterations : int
        BFGS iterations of the winning start, and over all starts.
    start : str
        Which start won ("scipy YT", "scipy KNV0", "random 3", ...).
    n_starts, seed : int
        How many starts were run, and the seed of the random starts.
    converged : bool
        The winning run met its stopping rule.
    gradient_norm : float
        Its final gradient norm.
    baselines : tuple of Baseline
        The scipy YT, KNV0 and python-control place designs.
    best_baseline : str or None
        The method with the smallest kappa_F among baselines placing the poles.
    accepted : bool
        kappa_F <= the best baseline's (to rounding) and the poles within 1e-8 relative.
    reason : str
        Why (not) accepted.
    """

    K: np.ndarray
    X: np.ndarray
    kappa_F: float
    kappa_F_unit: float
    kappa_2: float
    kappa_2_unit: float
    requested_poles: np.ndarray
    achieved_poles: np.ndarray
    pole_error_rel: float
    iterations: int
    total_iterations: int
    start: str
    n_starts: int
    seed: int
    converged: bool
    gradient_norm: float
    baselines: tuple = field(default_factory=tuple)
    best_baseline: str | None = None
    accepted: bool = False
    reason: str = ""

    def baseline(self, method: str) -> Baseline:
        """The baseline called ``method`` (one of :data:`BASELINE_METHODS`)."""
        for b in self.baselines:
            if b.method == method:
                return b
        raise KeyError(method)

    def as_dict(self) -> dict:
        """JSON-ready summary (``K`` as a nested list; complex poles as [re, im])."""
        def cplx(a):
            return None if a is None else [[float(z.real), float(z.imag)] for z in a]

        return {
            "K": np.asarray(self.K).tolist(),
            "kappa_F": self.kappa_F, "kappa_F_unit": self.kappa_F_unit,
            "kappa_2": self.kappa_2, "kappa_2_unit": self.kappa_2_unit,
            "requested_poles": cplx(self.requested_poles),
            "achieved_poles": cplx(self.achieved_poles),
            "pole_error_rel": self.pole_error_rel,
            "iterations": self.iterations, "total_iterations": self.total_iterations,
            "start": self.start, "n_starts": self.n_starts, "seed": self.seed,
            "converged": self.converged, "gradient_norm": self.gradient_norm,
            "accepted": self.accepted, "reason": self.reason,
            "best_baseline": self.best_baseline,
            "baselines": {b.method: {
                "K": None if b.K is None else np.asarray(b.K).tolist(),
                "kappa_F": b.kappa_F, "kappa_F_unit": b.kappa_F_unit,
                "kappa_2_unit": b.kappa_2_unit, "pole_error_rel": b.pole_error_rel,
                "achieved_poles": cplx(b.poles), "note": b.note} for b in self.baselines},
        }


def _gain(prob: _Problem, X: np.ndarray) -> np.ndarray:
    """K = V_r Z^-1 U0^T (X Lambda X^-1 - A) (paper Eq. 30 with -A)."""
    M = np.linalg.solve(X.T, (X @ prob.Lam).T).T
    return prob.Vr @ np.linalg.solve(prob.Z, prob.U0.T @ (M - prob.A))


def robust_place(A, B, poles, *, n_random_starts: int = 8, seed: int = 0,
                 gtol: float = 1e-10, max_iter: int = 500, strict: bool = True
                 ) -> PlacementResult:
    """Robust pole assignment: K with A + B K having ``poles`` and the smallest kappa_F.

    kappa_F is the condition number of the closed loop's eigenvector matrix, the smallest
    that the search finds (steps 1-4 of the module docstring). Multi-start: from the scipy
    YT and KNV0 solutions (optimally rescaled) and from ``n_random_starts`` random zeta
    (``numpy.random.default_rng(seed)``); the best wins.

    Parameters
    ----------
    A : array_like
        (n, n) state matrix (continuous time, [1/s] for SI states).
    B : array_like
        (n, m) input matrix.
    poles : sequence of complex
        n real or complex closed-loop poles [1/s], closed under conjugation, none repeated
        more than rank(B) times.
    n_random_starts : int, optional
        Random starts besides the scipy ones (>= 0).
    seed : int, optional
        The seed of the random starts (reproducible).
    gtol : float, optional
        BFGS gradient tolerance (see
        :func:`~hssv_casadi.analysis.design.optimise.bfgs_minimise`).
    max_iter : int, optional
        BFGS iteration limit of each start.
    strict : bool, optional
        Raise :class:`~hssv_casadi.base.errors.DesignNotAccepted` if the design fails its
        acceptance test (else return it with ``accepted=False`` and the reason).

    Returns
    -------
    PlacementResult
        The gain ``K`` ((m, n), +K convention: A + B K has the poles), its eigenvector
        matrix and conditioning, the baselines and the acceptance verdict.

    Raises
    ------
    PlacementError
        (a ParameterError, so a ValueError) for malformed shapes, a pole set not closed
        under conjugation, a pole repeated more than rank(B) times, an uncontrollable pair.
    DesignNotAccepted
        if ``strict`` and kappa_F exceeds the best baseline's or the poles miss by more
        than 1e-8 relative.

    Examples
    --------
    >>> import numpy as np
    >>> from hssv_casadi.analysis.design.placement import robust_place
    >>> A = np.array([[0.0, 1.0], [2.0, -1.0]]); B = np.array([[0.0], [1.0]])
    >>> res = robust_place(A, B, [-1.0, -2.0])
    >>> np.allclose(np.sort(np.linalg.eigvals(A + B @ res.K).real), [-2.0, -1.0])
    True
    """
    A, B, p = validate_problem(A, B, poles)
    if isinstance(n_random_starts, bool) or not isinstance(n_random_starts, (int, np.integer)) \
            or n_random_starts < 0:
        raise PlacementError("n_random_starts", n_random_starts, "an integer >= 0")
    prob = _problem(A, B, p)
    baselines = tuple(_baseline(m, A, B, p) for m in BASELINE_METHODS)

    def fun(theta):
        return log_kappa2_and_gradient(prob, theta)

    def noise(theta):
        # phi and its gradient go through X^-1: relative rounding about n eps kappa_2(X)
        return 10.0 * A.shape[0] * _EPS * condition_number_2(_x_of(prob, theta))

    starts: list[tuple[str, np.ndarray]] = []
    for b in baselines:
        if b.K is not None and b.method != "control.place":      # control.place is YT
            th = _theta_from_gain(prob, A, B, b.K)
            if th is not None and np.isfinite(fun(th)[0]):
                starts.append((b.method, _rescaled(prob, th)))
    rng = np.random.default_rng(seed)
    for i in range(n_random_starts):
        starts.append((f"random {i}", rng.standard_normal(prob.n_theta)))
    if not starts:
        raise PlacementError("poles", p.tolist(), "a pole set for which some start gives a "
                             "non-singular eigenvector matrix")
    runs = [(label, bfgs_minimise(fun, th, gtol=gtol, max_iter=max_iter,
                                         noise=noise))
            for label, th in starts]
    total = sum(r.iterations for _, r in runs)
    finite = [(lab, r) for lab, r in runs if np.isfinite(r.phi)]
    if not finite:
        raise PlacementError("poles", p.tolist(), "a pole set the search can assign "
                             "(every start stayed singular)")
    label, best = min(finite, key=lambda lr: lr[1].phi)
    theta = _rescaled(prob, np.asarray(best.theta))     # exact optimal column scaling
    X = _x_of(prob, theta)
    K = _gain(prob, X)
    c = conditioning(A + B @ K)
    achieved, err = match_poles(c.eigenvalues, prob.poles)
    kappa_X = condition_number_fro(X)
    kappa_2 = condition_number_2(X)

    valid = [b for b in baselines if b.places_poles]
    best_b = min(valid, key=lambda b: b.kappa_F) if valid else None
    # kappa_F is computed through an inverse: its relative rounding error is about
    # n eps kappa_2; allow 100 times that when comparing with a baseline.
    slack = 100.0 * A.shape[0] * _EPS * max(kappa_2, c.kappa_2_unit)
    reasons = []
    if err > POLE_RTOL:
        reasons.append(f"closed-loop poles miss the request by {err:.3g} relative "
                       f"(> {POLE_RTOL:g})")
    # the design's own X (a valid eigenvector matrix of its K; for distinct poles it equals
    # the eigenvalue-condition sum of K, for a repeated pole eig's basis is arbitrary)
    if best_b is not None and kappa_X > best_b.kappa_F * (1.0 + slack):
        reasons.append(f"kappa_F = {kappa_X:.8g} > {best_b.kappa_F:.8g} of {best_b.method}")
    accepted = not reasons
    reason = "; ".join(reasons) if reasons else (
        f"poles within {err:.2g} relative; kappa_F {kappa_X:.6g} <= "
        + (f"{best_b.kappa_F:.6g} ({best_b.method})" if best_b else "(no baseline placed "
           "the poles)"))
    res = PlacementResult(
        K=readonly(K), X=readonly(X), kappa_F=kappa_X, kappa_F_unit=c.kappa_F_unit, kappa_2=kappa_2,
        kappa_2_unit=c.kappa_2_unit, requested_poles=readonly(prob.poles),
        achieved_poles=readonly(achieved), pole_error_rel=err, iterations=best.iterations,
        total_iterations=total, start=label, n_starts=len(starts), seed=int(seed),
        converged=best.converged, gradient_norm=best.gradient_norm, baselines=baselines,
        best_baseline=best_b.method if best_b else None, accepted=accepted, reason=reason)
    if strict and not accepted:
        raise DesignNotAccepted(res)
    return res


def gain_eigenvalues(A, B, K) -> np.ndarray:
    """Eigenvalues of A + B K (sorted by real part)."""
    lam = np.linalg.eigvals(np.asarray(A, float) + np.asarray(B, float) @ np.asarray(K, float))
    return lam[np.argsort(lam.real)]
