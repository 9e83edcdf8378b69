"""Region-of-attraction estimate from the circle criterion's Riccati equation (paper Eqs. 35-38),
and its check by simulation.

Riccati (36), docs/model.md §7, for the Lur'e system x' = A x - B psi(y), y = C x:

    P (eps/2 I + A) + (eps/2 I + A^T) P + 1/2 (beta C^T - P B)(beta C - B^T P) = 0.

It is the KYP (positive-real) lemma for Z(s) = 1 + beta G(s - eps/2) (Khalil, Lemma 6.3 with
W = sqrt(2)): with F = A + eps/2 I - beta/2 B C, R = 1/2 B B^T and Q = beta^2/2 C^T C it reads
F^T P + P F + P R P + Q = 0 - the quadratic term has the sign opposite to a control CARE, so
scipy's CARE solvers do not apply. It is solved here from the Hamiltonian
H = [[F, R], [-Q, -F^T]]: the ordered real Schur form puts its stable invariant subspace
[X1; X2] first and P = X2 X1^-1 (the stabilising solution, F + R P Hurwitz). Then
V = x^T P x satisfies V' <= -eps V wherever psi(y) is in [0, beta]: along x' = A x - B psi,
V' = -eps V - |L x - sqrt(2) psi|^2 + 2 psi (psi - beta y) with L^T = (beta C^T - P B)/sqrt 2.

If the sector holds only on |y| <= y_max, the largest level set inside that slab,
{x^T P x <= c3} with c3 = y_max^2 / (C P^-1 C^T), is invariant and in the region of attraction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.optimize

from ...base.errors import NoStabilisingSolution, ParameterError
from ...model.params import check_positive  # one check of "finite and > 0"
from .circle import circle_criterion, largest_interval, sector
from .lure import LureSystem, transfer_function

#: Relative Riccati residual above which a solution is refined by Newton steps (and refused
#: if it stays above it): the issue's target.
RESIDUAL_TARGET = 1e-9


@dataclass(frozen=True)
class RiccatiSolution:
    """P of Riccati (36) and the checks made on it.

    Attributes
    ----------
    P : (n, n) symmetric positive definite
    beta, eps : the equation's parameters
    residual : ||R(P)||_F / (||P A_e||_F + ||A_e^T P||_F + ||1/2 (beta C^T - PB)(...)||_F)
    asymmetry : ||X2 X1^-1 - its transpose||_F / ||P||_F before symmetrisation
    a_shift_poles : eigenvalues of eps/2 I + A (Hurwitz required)
    z_zeros : zeros of 1 + beta G(s - eps/2) = eigenvalues of eps/2 I + A - beta B C
        (Hurwitz: the second condition)
    z_min_real : min over omega of Re[1 + beta G(j omega - eps/2)] (> 0: positive real)
    closed_poles : eigenvalues of F + R P (Hurwitz: the stabilising solution)
    newton_steps : refinement steps taken
    """

    P: np.ndarray
    beta: float
    eps: float
    residual: float
    asymmetry: float
    a_shift_poles: np.ndarray
    z_zeros: np.ndarray
    z_min_real: float
    closed_poles: np.ndarray
    newton_steps: int

    @property
    def hurwitz_shift(self) -> bool:
        """Whether eps/2 I + A is Hurwitz (the first condition on the solution)."""
        return bool(np.all(self.a_shift_poles.real < 0))

    @property
    def hurwitz_z(self) -> bool:
        """Whether the zeros of 1 + beta G(s - eps/2) are in the open left half-plane."""
        return bool(np.all(self.z_zeros.real < 0))


def _check_abc(A, B, C):
    A = np.asarray(A, float)
    B = np.asarray(B, float).ravel()
    C = np.asarray(C, float).ravel()
    n = A.shape[0] if A.ndim == 2 else -1
    if n < 1 or A.shape != (n, n) or B.shape != (n,) or C.shape != (n,):
        raise ParameterError("A, B, C", f"shapes {A.shape}, {B.shape}, {C.shape}",
                             "A (n, n), B (n,), C (n,)")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))):
        raise ParameterError("A, B, C", "non-finite entries", "finite matrices")
    return A, B, C


def riccati_residual(P, A, B, C, beta, eps) -> float:
    """Relative residual of Riccati (36) (see :class:`RiccatiSolution`)."""
    A, B, C = _check_abc(A, B, C)
    n = A.shape[0]
    Ae = A + 0.5 * eps * np.eye(n)
    L = (beta * C - B @ P).reshape(1, n)
    t1, t2, t3 = P @ Ae, Ae.T @ P, 0.5 * L.T @ L
    scale = np.linalg.norm(t1) + np.linalg.norm(t2) + np.linalg.norm(t3)
    return float(np.linalg.norm(t1 + t2 + t3) / scale) if scale > 0 else 0.0


def z_min_real(A, B, C, beta, eps, *, n_points: int = 4000) -> tuple[float, float]:
    """(min over omega of Re[1 + beta G(j omega - eps/2)], omega there), log grid + Brent."""
    A, B, C = _check_abc(A, B, C)
    n = A.shape[0]
    Ae = A + 0.5 * eps * np.eye(n)
    mags = np.abs(np.linalg.eigvals(Ae))
    mags = mags[mags > 0]
    lo = (mags.min() if mags.size else 1.0) * 1e-3
    hi = (mags.max() if mags.size else 1.0) * 1e3
    w = np.geomspace(lo, hi, n_points)
    G = transfer_function(Ae, B, C)
    re = 1.0 + beta * G(1j * w).real
    i = int(np.argmin(re))
    re0 = 1.0 + beta * float(G(np.array([0j]))[0].real)

    def f(lw):
        return 1.0 + beta * float(G(np.array([1j * 10.0 ** lw]))[0].real)
    res = scipy.optimize.minimize_scalar(
        f, bounds=(math.log10(w[max(i - 1, 0)]), math.log10(w[min(i + 1, w.size - 1)])),
        method="bounded", options={"xatol": 1e-12})
    return min((float(re[i]), float(w[i])), (float(res.fun), 10.0 ** float(res.x)), (re0, 0.0))


def solve_riccati(A, B, C, beta: float, eps: float) -> RiccatiSolution:
    """The stabilising solution P of Riccati (36) from the ordered Schur form of its Hamiltonian.

    Raises
    ------
    ParameterError
        Bad shapes or values (beta, eps must be > 0).
    NoStabilisingSolution
        eps/2 I + A not Hurwitz; 1 + beta G(s - eps/2) not positive real (the Hamiltonian has
        eigenvalues on the imaginary axis); X1 singular; P not positive definite; or the
        residual above :data:`RESIDUAL_TARGET` after refinement. The message names which.

    Examples
    --------
    >>> import numpy as np
    >>> from hssv_casadi.analysis.lure.riccati_roa import solve_riccati
    >>> sol = solve_riccati(np.array([[-1.0]]), [1.0], [1.0], beta=2.0, eps=0.1)
    >>> sol.residual < 1e-12, bool(sol.P[0, 0] > 0)
    (True, True)
    """
    A, B, C = _check_abc(A, B, C)
    beta = check_positive("beta", beta)
    eps = check_positive("eps", eps)
    n = A.shape[0]
    I = np.eye(n)
    Ae = A + 0.5 * eps * I
    pa = np.linalg.eigvals(Ae)
    if np.any(pa.real >= 0):
        raise NoStabilisingSolution(
            f"eps/2 I + A is not Hurwitz (eps = {eps:.6g}, its largest real part "
            f"{pa.real.max():.6g}; eps must be below {2 * -np.linalg.eigvals(A).real.max():.6g})",
            eps=eps, poles=pa)
    zz = np.linalg.eigvals(Ae - beta * np.outer(B, C))
    zmin, wmin = z_min_real(A, B, C, beta, eps)
    if np.any(zz.real >= 0):
        raise NoStabilisingSolution(
            f"1 + beta G(s - eps/2) has zeros in the closed right half-plane (beta = {beta:.6g}, "
            f"largest real part {zz.real.max():.6g}): not Hurwitz, the loop with the linear "
            f"gain beta is unstable", beta=beta, zeros=zz)
    if zmin <= 0:
        raise NoStabilisingSolution(
            f"1 + beta G(s - eps/2) is not positive real: Re = {zmin:.6g} at omega = "
            f"{wmin:.6g} rad/s (beta = {beta:.6g} too large for this eps = {eps:.6g}, "
            f"or the circle criterion fails)", beta=beta, eps=eps, omega=wmin)
    F = Ae - 0.5 * beta * np.outer(B, C)
    R = 0.5 * np.outer(B, B)
    Q = 0.5 * beta**2 * np.outer(C, C)
    H = np.block([[F, R], [-Q, -F.T]])
    ev = np.linalg.eigvals(H)
    tol_im = 1e3 * np.finfo(float).eps * np.linalg.norm(H, 1)
    if np.any(np.abs(ev.real) <= tol_im):
        raise NoStabilisingSolution(
            "the Hamiltonian has eigenvalues on the imaginary axis (1 + beta G(s - eps/2) "
            "touches zero real part)", eigenvalues=ev)
    T, Z, sdim = scipy.linalg.schur(H, output="real", sort="lhp")
    if sdim != n:
        raise NoStabilisingSolution(f"the Hamiltonian's stable subspace has dimension {sdim}, "
                                    f"not {n}", eigenvalues=ev)
    X1, X2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(X1) > 1e12:
        raise NoStabilisingSolution(f"X1 of the stable subspace is singular (condition "
                                    f"{np.linalg.cond(X1):.3g}): no stabilising solution")
    P0 = np.linalg.solve(X1.T, X2.T).T
    asym = float(np.linalg.norm(P0 - P0.T) / max(np.linalg.norm(P0), 1e-300))
    P = 0.5 * (P0 + P0.T)
    res = riccati_residual(P, A, B, C, beta, eps)
    steps = 0
    # Newton (Kleinman) refinement: (F + R P)^T dP + dP (F + R P) = -Res(P).
    while res > RESIDUAL_TARGET * 1e-3 and steps < 5:
        Acl = F + R @ P
        Res = F.T @ P + P @ F + P @ R @ P + Q
        dP = scipy.linalg.solve_continuous_lyapunov(Acl.T, -Res)
        Pn = P + 0.5 * (dP + dP.T)
        rn = riccati_residual(Pn, A, B, C, beta, eps)
        steps += 1
        if not rn < res:
            break
        P, res = Pn, rn
    if res > RESIDUAL_TARGET:
        raise NoStabilisingSolution(f"the residual {res:.3g} stays above {RESIDUAL_TARGET:g} "
                                    f"(ill-conditioned: beta or eps at the edge)", residual=res)
    lam = np.linalg.eigvalsh(P)
    if lam.min() <= 1e-12 * lam.max():
        raise NoStabilisingSolution(
            f"P is not positive definite (eigenvalues {lam.min():.3g} .. {lam.max():.3g}): "
            f"(L, eps/2 I + A) unobservable, e.g. beta too small", eigenvalues=lam)
    return RiccatiSolution(P=P, beta=beta, eps=eps, residual=res, asymmetry=asym,
                           a_shift_poles=pa, z_zeros=zz, z_min_real=zmin,
                           closed_poles=np.linalg.eigvals(F + R @ P), newton_steps=steps)


def eps_limit(A, B, C, beta: float, *, rel_tol: float = 1e-9) -> float:
    """The supremum of the eps > 0 for which both conditions hold (eps/2 I + A Hurwitz and
    1 + beta G(s - eps/2) positive real): 0 if none (then the circle criterion fails for beta).

    Bisection: the conditions hold on an interval (0, eps_limit) (if Z(s - e) is positive real
    so is Z(s - e') for e' < e, by the maximum principle on the strip between).
    """
    A, B, C = _check_abc(A, B, C)
    beta = check_positive("beta", beta)
    hi = 2.0 * -np.linalg.eigvals(A).real.max()
    if hi <= 0:
        return 0.0

    def ok(e):
        n = A.shape[0]
        if np.any(np.linalg.eigvals(A + 0.5 * e * np.eye(n) - beta * np.outer(B, C)).real >= 0):
            return False
        return z_min_real(A, B, C, beta, e)[0] > 0
    lo_e = hi * 1e-12
    if not ok(lo_e):
        return 0.0
    if ok(hi * (1 - 1e-12)):
        return hi
    lo, up = lo_e, hi
    while up - lo > rel_tol * up:
        mid = 0.5 * (lo + up)
        lo, up = (mid, up) if ok(mid) else (lo, mid)
    return lo


@dataclass(frozen=True)
class RoaEstimate:
    """The ellipsoid {(x - x_eq)^T P (x - x_eq) <= c3} and how it was obtained.

    Attributes
    ----------
    P, c3 : the ellipsoid (V = dx^T P dx)
    beta, eps, y_max : sector bound, decay rate, interval half-width [m/s] of y
    x_eq : (n,) centre; state_names
    riccati : the :class:`RiccatiSolution`
    log10_volume : log10 of the ellipsoid's volume in SI units of the states
        (unit-ball volume x det(P/c3)^-1/2)
    eps_limit : the largest admissible eps for this beta
    eps_optimised : whether eps was chosen here to maximise the volume
    """

    P: np.ndarray
    c3: float
    beta: float
    eps: float
    y_max: float
    x_eq: np.ndarray
    state_names: tuple
    riccati: RiccatiSolution
    log10_volume: float
    eps_limit: float
    eps_optimised: bool
    C: np.ndarray = field(repr=False, default=None)

    def V(self, x) -> np.ndarray:
        """V(x) = (x - x_eq)^T P (x - x_eq) for x of shape (..., n)."""
        d = np.asarray(x, float) - self.x_eq
        return np.einsum("...i,ij,...j->...", d, self.P, d)

    def contains(self, x) -> np.ndarray:
        """Whether each state lies in the ellipsoid V(x) <= c3.

        Parameters
        ----------
        x : array_like
            States of shape (..., n), in ``state_names`` order (SI units, radians).

        Returns
        -------
        numpy.ndarray
            Booleans of shape (...).
        """
        return self.V(x) <= self.c3

    def slice(self, axes: tuple[str, str], point) -> tuple[np.ndarray, float, np.ndarray]:
        """The estimate's cut through the plane of two states, the others held at ``point``.

        Returns ``(P2, level, centre)`` with the cut = {u : (u - centre)^T P2 (u - centre) <=
        level}, u the two states named by ``axes`` (``level <= 0``: the plane misses it).
        """
        names = list(self.state_names)
        point = np.asarray(point, float)
        if point.shape != self.x_eq.shape:
            raise ParameterError("point", point, f"{self.x_eq.size} states {tuple(names)}")
        i = [names.index(a) for a in axes]
        o = [k for k in range(len(names)) if k not in i]
        P11 = self.P[np.ix_(i, i)]
        P12 = self.P[np.ix_(i, o)]
        v = point[o] - self.x_eq[o]
        u0 = -np.linalg.solve(P11, P12 @ v)
        schur = self.P[np.ix_(o, o)] - P12.T @ np.linalg.solve(P11, P12)
        level = self.c3 - float(v @ schur @ v)
        return P11, level, self.x_eq[i] + u0

    def semi_axes(self) -> np.ndarray:
        """Half-widths of the ellipsoid along each state: sqrt(c3 (P^-1)_ii)."""
        return np.sqrt(self.c3 * np.diag(np.linalg.inv(self.P)))

    def projection(self, i: int, j: int) -> np.ndarray:
        """2x2 matrix M of the projection onto states (i, j): {d : d^T M d <= c3}."""
        S = np.linalg.inv(self.P)[np.ix_([i, j], [i, j])]
        return np.linalg.inv(S)

    def section(self, i: int, j: int) -> np.ndarray:
        """2x2 matrix of the slice through x_eq in the (i, j) plane (others at x_eq)."""
        return self.P[np.ix_([i, j], [i, j])]

    def sample(self, n: int, rng, *, boundary: bool = False) -> np.ndarray:
        """n states uniformly inside (or on the boundary of) the ellipsoid, shape (n, dim)."""
        d = self.P.shape[0]
        u = rng.standard_normal((n, d))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r = np.ones(n) if boundary else rng.random(n) ** (1.0 / d)
        Lc = np.linalg.cholesky(self.P / self.c3)        # P/c3 = Lc Lc^T
        dx = np.linalg.solve(Lc.T, (u * r[:, None]).T).T  # dx^T (P/c3) dx = r^2
        return self.x_eq + dx


def _log10_volume(P, c3):
    d = P.shape[0]
    sign, logdet = np.linalg.slogdet(P / c3)
    unit = d / 2 * math.log(math.pi) - math.lgamma(d / 2 + 1)
    return (unit - 0.5 * logdet) / math.log(10.0)


def _estimate(lure: LureSystem, beta, eps, y_max, eps_lim, optimised) -> RoaEstimate:
    sol = solve_riccati(lure.A, lure.B, lure.C, beta, eps)
    cPc = float(lure.C @ np.linalg.solve(sol.P, lure.C))
    c3 = y_max**2 / cPc
    return RoaEstimate(P=sol.P, c3=c3, beta=beta, eps=eps, y_max=y_max, x_eq=lure.x_eq.copy(),
                       state_names=lure.state_names, riccati=sol,
                       log10_volume=_log10_volume(sol.P, c3), eps_limit=eps_lim,
                       eps_optimised=optimised, C=lure.C.copy())


def roa_estimate(lure: LureSystem, y_max: float, *, beta: float | None = None,
                 eps: float | None = None, n_eps: int = 40) -> RoaEstimate:
    """The circle-criterion ROA estimate of the Lur'e system on |y| <= y_max.

    Parameters
    ----------
    lure : LureSystem
        The Lur'e system (its A Hurwitz).
    y_max : float
        Half-width of the interval of y = w - w_eq where the sector is used [m/s].
    beta : float, optional
        Sector bound [unit of psi per m/s]; default the smallest valid one on
        ``|y| <= y_max`` (:func:`hssv_casadi.analysis.lure.circle.sector`); a given beta must
        be at least that.
    eps : float, optional
        Decay rate of Eq. 36; default the one maximising the ellipsoid's volume over
        (0, eps_limit) (``n_eps`` log-spaced trials, then bounded Brent around the best).
    n_eps : int, optional
        The number of log-spaced trials of eps.

    Returns
    -------
    RoaEstimate
        The ellipsoid V(x) = dx^T P dx <= c3 about x_eq, its Riccati solution and volume.

    Raises
    ------
    ParameterError
        ``lure`` not a LureSystem, or a beta below the sector of psi on the interval.
    NoStabilisingSolution
        No admissible eps (the circle criterion fails for this beta), the sector is zero on
        the interval (P would be singular: pass a beta > 0), or the Riccati checks fail.
    """
    if not isinstance(lure, LureSystem):
        raise ParameterError("lure", lure, "a LureSystem (hssv_casadi.analysis.lure.lure)")
    y_max = check_positive("y_max", y_max)
    if not lure.hurwitz:
        raise NoStabilisingSolution(f"the linear part is not Hurwitz (poles with real part up "
                                    f"to {lure.poles.real.max():.6g}): K does not stabilise")
    sec = sector(lure, y_max)
    if beta is None:
        beta = sec.beta
        if beta <= 0.0:
            raise NoStabilisingSolution(
                f"the sector on |y| <= {y_max:g} is [0, 0] (no planing there): pass a beta > 0")
    else:
        beta = check_positive("beta", beta)
        if beta < sec.beta * (1 - 1e-12):
            raise ParameterError("beta", beta, f">= {sec.beta:.6g}, the sector of psi on "
                                              f"|y| <= {y_max:g}")
    lim = eps_limit(lure.A, lure.B, lure.C, beta)
    if lim <= 0.0:
        raise NoStabilisingSolution(
            f"no eps > 0 makes 1 + beta G(s - eps/2) positive real for beta = {beta:.6g}: the "
            f"circle criterion fails on |y| <= {y_max:g}", beta=beta)
    if eps is not None:
        return _estimate(lure, beta, check_positive("eps", eps), y_max, lim, False)
    return _optimise_eps(lure, beta, y_max, lim, n_eps)


#: When the volume grows as eps -> 0 (no interior maximum), the eps taken is the largest whose
#: volume is within this fraction of the supremum (a usable decay rate at almost no cost).
EPS_VOLUME_TOL = 0.01


def _optimise_eps(lure, beta, y_max, lim, n_eps):
    def negvol(le):
        try:
            return -_estimate(lure, beta, 10.0 ** le, y_max, lim, True).log10_volume
        except NoStabilisingSolution:
            return math.inf
    grid = np.linspace(math.log10(lim) - 6.0, math.log10(lim * (1 - 1e-6)), n_eps)
    vals = np.array([negvol(g) for g in grid])
    if not np.any(np.isfinite(vals)):
        raise NoStabilisingSolution(f"no eps in (0, {lim:.6g}) gives a positive definite P "
                                    f"with residual below {RESIDUAL_TARGET:g}", beta=beta)
    i = int(np.argmin(vals))
    if i == 0:
        # sup approached as eps -> 0: the largest eps within EPS_VOLUME_TOL of it
        target = vals[0] + math.log10(1.0 / (1.0 - EPS_VOLUME_TOL))
        ok = np.nonzero(vals <= target)[0]
        j = int(ok.max())
        if j + 1 < grid.size and np.isfinite(vals[j + 1]):
            le = scipy.optimize.brentq(lambda t: negvol(t) - target, grid[j], grid[j + 1],
                                       xtol=1e-6)
        else:
            le = float(grid[j])
        return _estimate(lure, beta, 10.0 ** le, y_max, lim, True)
    res = scipy.optimize.minimize_scalar(negvol, bounds=(grid[max(i - 1, 0)],
                                                         grid[min(i + 1, grid.size - 1)]),
                                         method="bounded", options={"xatol": 1e-6})
    le = float(res.x) if res.fun < vals[i] else float(grid[i])
    return _estimate(lure, beta, 10.0 ** le, y_max, lim, True)


def best_estimate(lure: LureSystem, *, n_y: int = 24, y_search: float = 50.0) -> RoaEstimate:
    """The largest-volume estimate over the interval too: y_max in (planing onset, y_crit),
    y_crit the largest interval on which the sector is below the criterion's beta_max
    (eps optimised for each y_max; ``n_y`` trials then bounded Brent)."""

    cc = circle_criterion(lure, 1.0)
    if not cc.hurwitz:
        raise NoStabilisingSolution("the linear part is not Hurwitz")
    y_crit = largest_interval(lure, cc.beta_max, y_search=y_search)
    if math.isinf(y_crit):
        y_crit = y_search
    # smallest y with a non-zero sector: the planing contact nearer to w_eq
    ys = np.linspace(1e-3, y_crit, 4000)
    nz = ys[np.maximum(lure.psi(ys) / ys, lure.psi(-ys) / ys) > 0]
    y_lo = float(nz[0]) if nz.size else y_crit / 2

    def negvol(y):
        try:
            return -roa_estimate(lure, y).log10_volume
        except NoStabilisingSolution:
            return math.inf
    grid = np.linspace(y_lo, y_crit * (1 - 1e-6), n_y)
    vals = np.array([negvol(g) for g in grid])
    if not np.any(np.isfinite(vals)):
        raise NoStabilisingSolution(f"no interval |y| <= y_max, y_max in ({y_lo:.4g}, "
                                    f"{y_crit:.4g}), gives an estimate")
    i = int(np.argmin(vals))
    res = scipy.optimize.minimize_scalar(negvol, bounds=(grid[max(i - 1, 0)],
                                                         grid[min(i + 1, grid.size - 1)]),
                                         method="bounded", options={"xatol": 1e-6})
    y = float(res.x) if res.fun < vals[i] else float(grid[i])
    return roa_estimate(lure, y)


def lyapunov_derivative(est: RoaEstimate, lure: LureSystem, x, psi_values=None) -> np.ndarray:
    """V'(x) = 2 dx^T P (A dx - B psi) along the Lur'e system, for x of shape (m, n); psi is
    the system's own psi(y) unless ``psi_values`` (m,) are given (e.g. any value in the sector)."""
    x = np.atleast_2d(np.asarray(x, float))
    y = lure.output(x)
    psi = lure.psi(y) if psi_values is None else np.asarray(psi_values, float)
    xdot = lure.linear_rhs(x, -psi)
    d = x - est.x_eq
    return 2.0 * np.einsum("mi,ij,mj->m", d, est.P, xdot)


def grid_starts(est: RoaEstimate, i: int, j: int, *, span: float = 3.0, n: int = 21) -> tuple:
    """A grid of initial states in the (i, j) plane through x_eq (others at x_eq), ``span``
    times the estimate's slice half-widths either side. Returns (grid_i, grid_j, x0s)."""
    S = est.section(i, j)
    half = np.sqrt(est.c3 * np.diag(np.linalg.inv(S)))
    gi = est.x_eq[i] + np.linspace(-span, span, n) * half[0]
    gj = est.x_eq[j] + np.linspace(-span, span, n) * half[1]
    GI, GJ = np.meshgrid(gi, gj, indexing="ij")
    x0s = np.repeat(est.x_eq[None, :], GI.size, axis=0)
    x0s[:, i] = GI.ravel()
    x0s[:, j] = GJ.ravel()
    return gi, gj, x0s
