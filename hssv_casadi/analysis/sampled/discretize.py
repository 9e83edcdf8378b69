"""Exact sampling of linear (affine) dynamics, and the observability of the sampled pair.

Pure: matrices in, matrices out (docs/estimation.md §1).

* :func:`zoh`: x' = A x + B u + f with u held over [t_k, t_k + Ts] gives
  x_{k+1} = Ad x_k + Bd u_k + cd **exactly** (the matrix exponential of the block matrix
  [[A, B, f], [0, 0, 0]] Ts, Van Loan 1978); no Taylor series, no RK.
* :func:`van_loan_noise`: the covariance Qd of the sampled process noise of x' = ... + G n,
  E n n^T = Qc delta(t - s): Qd = int_0^Ts e^{A s} G Qc G^T e^{A^T s} ds, from one exponential
  of [[-A, G Qc G^T], [0, A^T]] Ts (Van Loan 1978, Theorem 1).
* :func:`unobservable_subspace`: an orthonormal basis of the unobservable subspace of (Ad, C):
  the null space of the observability matrix [C; C N; ...; C N^{n-1}] with N = Ad - I (the
  same null space as with Ad: the two stacks span the same rows), each row scaled to unit norm
  (which changes no null space). N = Ad - I and the scaling because at small Ts,
  Ad = I + A Ts + ...: the powers of Ad are all about I and their rows nearly parallel, while
  those of N carry the information at the scale (Ts ||A||)^k, which the row scaling brings
  back to 1. Tolerance, from the numerics: every scaled row is computed to a few ulps, and
  the SVD is backward stable, so a singular value below ``TOL_FACTOR * n * eps * ||O||_2`` is
  numerically zero (the rank rule of :mod:`hssv_casadi.analysis.linear.minimal`, MATLAB's
  ``rank``). The gap (smallest kept and largest dropped singular value over the tolerance) is
  returned so a close decision shows; measured on the four suites and pitch, q, accel,
  pitch+q and q+accel at 100 Hz, 1 kHz and 10 kHz, the kept values are >= 2.9e-4 and the
  dropped <= 6.5e-16, a gap of 4e11 around the tolerance of about 6e-14.
* detectability: the unobservable subspace is Ad-invariant; its modes with
  |lambda| >= 1 - :data:`DECAY_MARGIN` (an ordered Schur form of U^T Ad U) are the ones a
  filter cannot see and that do not die out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from ...base.errors import ParameterError
from ..linear.minimal import TOL_FACTOR


def _mat(name: str, M, rows: int | None = None, cols: int | None = None) -> np.ndarray:
    M = np.atleast_2d(np.asarray(M, dtype=float))
    if M.ndim != 2 or (rows is not None and M.shape[0] != rows) or \
            (cols is not None and M.shape[1] != cols) or not np.all(np.isfinite(M)):
        raise ParameterError(name, f"shape {M.shape}", f"a finite {rows} x {cols} matrix")
    return M


def check_period(Ts) -> float:
    """``Ts`` as a float, refused unless a finite number > 0 [s]."""
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float, np.floating)) or \
            not np.isfinite(Ts) or Ts <= 0:
        raise ParameterError("Ts", Ts, "a sample period > 0 [s]")
    return float(Ts)


def zoh(A, B, Ts, f=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ad, Bd, cd) of x' = A x + B u + f with u held over a period ``Ts``, exactly.

    Parameters
    ----------
    A : array_like
        (n, n) dynamics.
    B : array_like
        (n, m) input matrix.
    Ts : float
        Sample period [s], > 0.
    f : array_like, optional
        (n,) constant (affine) term; default 0.

    Returns
    -------
    Ad, Bd, cd : numpy.ndarray
        e^{A Ts}, int_0^Ts e^{A s} ds B, int_0^Ts e^{A s} ds f.
    """
    Ts = check_period(Ts)
    A = _mat("A", A)
    n = A.shape[0]
    A = _mat("A", A, n, n)
    B = _mat("B", B, n)
    f = np.zeros(n) if f is None else np.asarray(f, dtype=float).ravel()
    if f.shape != (n,) or not np.all(np.isfinite(f)):
        raise ParameterError("f", f"shape {f.shape}", f"{n} finite numbers")
    m = B.shape[1]
    M = np.zeros((n + m + 1, n + m + 1))
    M[:n, :n] = A
    M[:n, n:n + m] = B
    M[:n, n + m] = f
    E = sla.expm(M * Ts)
    return E[:n, :n], E[:n, n:n + m], E[:n, n + m].copy()


def van_loan_noise(A, G, Qc, Ts) -> np.ndarray:
    """Qd = int_0^Ts e^{A s} G Qc G^T e^{A^T s} ds (symmetrised), from one matrix exponential.

    Parameters
    ----------
    A : array_like
        (n, n) dynamics.
    G : array_like
        (n, k) noise input matrix.
    Qc : array_like
        (k, k) power spectral density of the white noise (units^2 s).
    Ts : float
        Sample period [s].

    Returns
    -------
    numpy.ndarray
        (n, n) covariance of the sampled process noise.
    """
    Ts = check_period(Ts)
    A = _mat("A", A)
    n = A.shape[0]
    G = _mat("G", G, n)
    Qc = _mat("Qc", Qc, G.shape[1], G.shape[1])
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -A
    M[:n, n:] = G @ Qc @ G.T
    M[n:, n:] = A.T
    E = sla.expm(M * Ts)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return 0.5 * (Qd + Qd.T)


@dataclass(frozen=True)
class Observability:
    """The observability decision of a sampled pair (Ad, C).

    Attributes
    ----------
    unobservable : numpy.ndarray
        (n, k) orthonormal basis of the unobservable subspace (k = 0: observable).
    tolerance : float
        The rank tolerance (module docstring).
    smallest_kept : float
        Smallest kept singular value over the tolerance (inf if none).
    largest_dropped : float
        Largest dropped singular value over the tolerance (0 if none).
    """

    unobservable: np.ndarray
    tolerance: float
    smallest_kept: float
    largest_dropped: float

    @property
    def observable(self) -> bool:
        """True when the unobservable subspace is {0}."""
        return self.unobservable.shape[1] == 0

    undetectable: np.ndarray = None

    @property
    def detectable(self) -> bool:
        """True when every unobservable mode decays (module docstring: the margin)."""
        return self.undetectable is None or self.undetectable.shape[1] == 0

    def weights(self, undetectable: bool = True) -> np.ndarray:
        """||P e_i|| for each state i, P the projector on the undetectable (default) or the
        unobservable subspace: how much of state i's axis lies in it (0: none, 1: the axis
        itself)."""
        U = self.undetectable if undetectable else self.unobservable
        return np.linalg.norm(U, axis=1)


def unobservable_subspace(Ad, C) -> Observability:
    """The unobservable subspace of the sampled pair (Ad, C) (module docstring: the stacked,
    row-normalised observability matrix and its tolerance)."""
    Ad = _mat("Ad", Ad)
    n = Ad.shape[0]
    Ad = _mat("Ad", Ad, n, n)
    C = _mat("C", C, None, n)
    N = Ad - np.eye(n)
    rows, Mk = [], C.copy()
    for _ in range(n):
        norms = np.linalg.norm(Mk, axis=1)
        rows.append(Mk / np.where(norms > 0.0, norms, 1.0)[:, None])
        Mk = Mk @ N
    O = np.vstack(rows)
    _, s, Vt = np.linalg.svd(O)
    tol = TOL_FACTOR * n * np.finfo(float).eps * s[0]
    r = int(np.sum(s > tol))
    kept = s[r - 1] / tol if r else np.inf
    dropped = s[r] / tol if r < s.size else 0.0
    U = Vt[r:].T.copy()
    return Observability(U, float(tol), float(kept), float(dropped), _undetectable(Ad, U))


#: An unobservable mode of |lambda| >= 1 - DECAY_MARGIN does not decay (it is not detectable).
#: The integrators z and theta sit at lambda = 1 in a Jordan block, computed to about
#: sqrt(eps) ||Ad|| = 1.5e-8; 1e-6 is 70 times that, and a mode that slow (a time constant of
#: 1e6 periods) is, for a filter, an integrator.
DECAY_MARGIN = 1e-6


def _undetectable(Ad: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Orthonormal basis of the part of the unobservable subspace span(U) (Ad-invariant) whose
    modes do not decay."""
    n, k = U.shape
    if k == 0:
        return U
    # the invariant subspace of the slow modes (an ordered Schur form: the integrators form a
    # Jordan block, whose eigenvectors alone would miss theta)
    T, Z, sdim = sla.schur(U.T @ Ad @ U, output="complex",
                           sort=lambda lam: abs(lam) >= 1.0 - DECAY_MARGIN)
    if sdim == 0:
        return U[:, :0]
    Zs = U @ Z[:, :sdim]
    Zs = np.hstack([Zs.real, Zs.imag])
    Uz, s, _ = np.linalg.svd(Zs, full_matrices=False)
    r = int(np.sum(s > 1e-8 * s[0]))
    return Uz[:, :r]
