"""Sector of the planing nonlinearity and the circle criterion (paper Eqs. 33-34, Theorem 3.3).

For a Lur'e system x' = A x + B u, y = C x, u = -psi(y) with G(s) = C (sI - A)^-1 B Hurwitz
and psi in the sector [0, beta] (0 <= y psi(y) <= beta y^2), the circle criterion
(Khalil, Nonlinear Systems, 3rd ed., Theorem 7.1, case alpha = 0) asks that
1 + beta G(s) be strictly positive real, i.e. Re G(j omega) > -1/beta for every omega. The
largest such beta is -1 / min_omega Re G(j omega) (infinite if Re G >= 0).

Functions take a :class:`~hssv_casadi.analysis.lure.lure.LureSystem` (or plain matrices and a psi
callable) and return frozen result objects; nothing here simulates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ...base.errors import ParameterError, SectorError
from .lure import LureSystem, transfer_function

#: Default extent of the "global" sector search [m/s]: psi(y)/y tends to k rho pi R^2 V / 2
#: as |y| -> infinity (h' -> infinity), below its maximum near the contact, so the supremum is
#: attained well inside; the search reports whether it was (``SectorResult.attained``).
GLOBAL_Y = 1000.0


@dataclass(frozen=True)
class SectorResult:
    """The smallest beta with 0 <= y psi(y) <= beta y^2 on |y| <= y_max.

    Attributes
    ----------
    beta : sup psi(y)/y [unit of psi per m/s]
    y_worst : the y (signed) where it is attained [m/s]
    y_max : the interval's half-width [m/s] (``math.inf``: global)
    alpha : inf psi(y)/y on the interval (>= 0 up to rounding when psi is in [0, beta])
    attained : whether the supremum is inside the searched interval (not at its end)
    samples : number of samples of the dense search
    """

    beta: float
    y_worst: float
    y_max: float
    alpha: float
    attained: bool
    samples: int


def _ratio_fn(psi):
    def r(y):
        y = np.atleast_1d(np.asarray(y, float))
        return np.asarray(psi(y), float).reshape(y.shape) / y
    return r


def _side_grid(y_hi: float, n_lin: int) -> np.ndarray:
    lin_hi = min(y_hi, 20.0)
    g = np.linspace(lin_hi / n_lin, lin_hi, n_lin)
    if y_hi > lin_hi:
        g = np.concatenate([g, np.geomspace(lin_hi, y_hi, 2000)[1:]])
    return g


def sector(psi_or_system, y_max: float | None = None, *, n_samples: int = 20000) -> SectorResult:
    """Smallest beta of the sector [0, beta] of psi on |y| <= y_max (``None``: global).

    Dense sampling of psi(y)/y on each side (``n_samples`` points on [0, min(y_max, 20)],
    geometric beyond), then bounded Brent refinement between the neighbours of the best sample
    (xatol 1e-12 m/s).

    Parameters
    ----------
    psi_or_system : LureSystem or callable
        The Lur'e system (its ``psi``) or a callable psi(y) (numpy in, numpy out).
    y_max : float, optional
        Half-width of the interval [m/s] (> 0), or None for ``|y| <= GLOBAL_Y``
        (:data:`GLOBAL_Y`).
    n_samples : int, optional
        Dense samples on each side (>= 100).

    Returns
    -------
    SectorResult
        beta [unit of psi per m/s], where it is attained, the infimum of psi(y)/y and
        whether the supremum lies inside the interval.

    Raises
    ------
    ParameterError
        Not a LureSystem or callable, a bad ``y_max`` or ``n_samples``.
    SectorError
        psi(y)/y not finite on the interval, or psi(y) y < 0 somewhere (not in a sector
        [0, beta]).
    """
    psi = psi_or_system.psi if isinstance(psi_or_system, LureSystem) else psi_or_system
    if not callable(psi):
        raise ParameterError("psi_or_system", psi_or_system, "a LureSystem or a callable psi(y)")
    if y_max is not None:
        try:
            ym = float(y_max)
        except (TypeError, ValueError):
            raise ParameterError("y_max", y_max, "a number > 0 or None") from None
        if not (math.isfinite(ym) and ym > 0.0):
            raise ParameterError("y_max", y_max, "a finite number > 0 or None (global)")
    else:
        ym = GLOBAL_Y
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
            or n_samples < 100:
        raise ParameterError("n_samples", n_samples, "an integer >= 100")
    r = _ratio_fn(psi)
    best = (-math.inf, 0.0)
    alpha = math.inf
    attained = True
    total = 0
    for side in (1.0, -1.0):
        g = _side_grid(ym, int(n_samples))
        vals = r(side * g)
        total += g.size
        if not np.all(np.isfinite(vals)):
            raise SectorError("psi(y)/y is not finite on the interval")
        alpha = min(alpha, float(vals.min()))
        i = int(np.argmax(vals))
        lo = g[i - 1] if i > 0 else 0.5 * g[0]
        hi = g[i + 1] if i + 1 < g.size else g[i]
        if i + 1 == g.size and y_max is None:
            attained = False
        res = scipy.optimize.minimize_scalar(lambda t: -float(r(side * t)[0]), bounds=(lo, hi),
                                             method="bounded", options={"xatol": 1e-12})
        cand = [(float(vals[i]), side * g[i])]
        if res.success:
            cand.append((-float(res.fun), side * float(res.x)))
        v, yw = max(cand)
        if v > best[0]:
            best = (v, yw)
    beta = best[0]
    if alpha < -1e-12 * max(abs(beta), 1.0):
        raise SectorError(f"psi(y) y < 0 somewhere on |y| <= {ym:g}: inf psi/y = {alpha:.6g} "
                          "(not in a sector [0, beta])")
    return SectorResult(beta=max(beta, 0.0), y_worst=best[1],
                        y_max=math.inf if y_max is None else ym, alpha=alpha,
                        attained=attained, samples=total)


def largest_interval(psi_or_system, beta_limit: float, *, y_search: float = 50.0,
                     n_samples: int = 20000) -> float:
    """The largest y_max with sector(y_max).beta < beta_limit (the finite-interval version of
    the criterion): ``math.inf`` if the global sector is already below it.

    The running maximum of psi(y)/y over |y| <= t is non-decreasing in t: its first crossing of
    ``beta_limit`` on a dense grid is refined with Brent's method on max(r(t), r(-t)).
    """
    psi = psi_or_system.psi if isinstance(psi_or_system, LureSystem) else psi_or_system
    try:
        bl = float(beta_limit)
    except (TypeError, ValueError):
        raise ParameterError("beta_limit", beta_limit, "a number > 0") from None
    if not bl > 0.0:
        raise ParameterError("beta_limit", beta_limit, "a number > 0")
    if math.isinf(bl):
        return math.inf
    r = _ratio_fn(psi)
    g = _side_grid(y_search, n_samples)
    both = np.maximum(r(g), r(-g))
    run = np.maximum.accumulate(both)
    hit = np.nonzero(run >= bl)[0]
    if hit.size == 0:
        return math.inf if sector(psi, None).beta < bl else float(y_search)
    i = int(hit[0])
    if i == 0:
        return float(g[0])

    def h(t):
        return max(float(r(t)[0]), float(r(-t)[0])) - bl
    return float(scipy.optimize.brentq(h, g[i - 1], g[i], xtol=1e-13))


@dataclass(frozen=True)
class NyquistData:
    """G(j omega) on a dense log grid, with the minimum of its real part refined.

    Attributes
    ----------
    omega : (N,) [rad/s] (ascending, includes the refined point)
    G : (N,) complex
    min_real : min over omega >= 0 of Re G(j omega) (omega = 0 included)
    omega_at_min : where it is attained [rad/s]
    """

    omega: np.ndarray
    G: np.ndarray
    min_real: float
    omega_at_min: float


def nyquist(system, omega=None, *, n_points: int = 20000) -> NyquistData:
    """Nyquist data of G(s) = C (sI - A)^-1 B of a :class:`LureSystem` or an (A, B, C) tuple.

    The default grid spans 1e-3 x the slowest to 1e3 x the fastest pole magnitude
    (``n_points`` log-spaced); the minimum of Re G is refined by bounded Brent in log omega
    between the neighbours of the best grid point (xatol 1e-12 in log10 omega) and compared
    with omega = 0.
    """
    A, B, C = _abc(system)
    if omega is None:
        mags = np.abs(np.linalg.eigvals(A))
        mags = mags[mags > 0]
        lo = (mags.min() if mags.size else 1.0) * 1e-3
        hi = (mags.max() if mags.size else 1.0) * 1e3
        omega = np.geomspace(lo, hi, int(n_points))
    omega = np.asarray(omega, float)
    if omega.ndim != 1 or omega.size < 3 or np.any(omega <= 0) or np.any(np.diff(omega) <= 0):
        raise ParameterError("omega", "the grid", "an ascending 1-D array of >= 3 values > 0")
    tf = transfer_function(A, B, C)
    G = tf(1j * omega)
    i = int(np.argmin(G.real))
    lo = omega[max(i - 1, 0)]
    hi = omega[min(i + 1, omega.size - 1)]

    def re_at(lw):
        return float(tf(np.array([1j * 10.0 ** lw]))[0].real)
    res = scipy.optimize.minimize_scalar(re_at, bounds=(math.log10(lo), math.log10(hi)),
                                         method="bounded", options={"xatol": 1e-12})
    cands = [(float(G.real[i]), float(omega[i]))]
    if res.success:
        cands.append((float(res.fun), 10.0 ** float(res.x)))
    g0 = tf(np.array([0j]))[0].real if np.all(np.linalg.eigvals(A) != 0) else np.inf
    cands.append((float(g0), 0.0))
    mr, wm = min(cands)
    if wm > 0 and wm not in omega:
        j = int(np.searchsorted(omega, wm))
        omega = np.insert(omega, j, wm)
        G = np.insert(G, j, tf(np.array([1j * wm]))[0])
    return NyquistData(omega=omega, G=G, min_real=mr, omega_at_min=wm)


def _abc(system):
    if isinstance(system, LureSystem):
        return system.A, system.B, system.C
    try:
        A, B, C = system
    except (TypeError, ValueError):
        raise ParameterError("system", system, "a LureSystem or a tuple (A, B, C)") from None
    A = np.asarray(A, float)
    B = np.asarray(B, float).ravel()
    C = np.asarray(C, float).ravel()
    n = A.shape[0] if A.ndim == 2 else -1
    if A.shape != (n, n) or B.shape != (n,) or C.shape != (n,) or n < 1:
        raise ParameterError("system", f"A {A.shape}, B {B.shape}, C {C.shape}",
                             "A (n, n), B (n,), C (n,): a single-input single-output system")
    return A, B, C


@dataclass(frozen=True)
class CircleResult:
    """Verdict of the circle criterion for the sector [0, beta_sector].

    Attributes
    ----------
    hurwitz : the linear part is Hurwitz (required)
    min_real : min Re G(j omega); omega_at_min [rad/s]
    beta_max : the largest beta for which Re G(j omega) > -1/beta for all omega
        (``math.inf`` when Re G >= 0); 0 when the linear part is not Hurwitz
    beta_sector : the sector's beta compared against
    holds : hurwitz and beta_sector < beta_max (absolute stability on the sector's interval)
    margin : beta_max / beta_sector
    """

    hurwitz: bool
    min_real: float
    omega_at_min: float
    beta_max: float
    beta_sector: float
    holds: bool
    nyquist: NyquistData

    @property
    def margin(self) -> float:
        """beta_max / beta_sector: > 1 when the criterion holds (inf for an empty sector)."""
        return self.beta_max / self.beta_sector if self.beta_sector > 0 else math.inf


def circle_criterion(system, beta_sector: float, nyq: NyquistData | None = None) -> CircleResult:
    """The circle criterion with alpha = 0: does Re G(j omega) > -1/beta_sector hold?"""
    try:
        bs = float(beta_sector)
    except (TypeError, ValueError):
        raise ParameterError("beta_sector", beta_sector, "a number >= 0") from None
    if not (bs >= 0.0):
        raise ParameterError("beta_sector", beta_sector, "a number >= 0")
    A, B, C = _abc(system)
    hurwitz = bool(np.all(np.linalg.eigvals(A).real < 0.0))
    nyq = nyq or nyquist((A, B, C))
    if not hurwitz:
        bmax = 0.0
    elif nyq.min_real >= 0.0:
        bmax = math.inf
    else:
        bmax = -1.0 / nyq.min_real
    return CircleResult(hurwitz=hurwitz, min_real=nyq.min_real, omega_at_min=nyq.omega_at_min,
                        beta_max=bmax, beta_sector=bs, holds=hurwitz and bs < bmax, nyquist=nyq)
