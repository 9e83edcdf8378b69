"""Minimal realisations without slycot: an orthogonal Kalman decomposition in numpy.

The plant linearised at level flight has a double eigenvalue at 0 (z and theta integrate);
from the fin to the depth both are cancelled by zeros at 0, exactly in the physics and to
about 1e-11 in floating point. ``control.tf`` then carries the leftovers (``... - 1.15e-11 s
+ 1.09e-11`` over ``s^4 + 3.09 s^3 + 243 s^2``) and ``control.dcgain`` says inf, while
``control.minreal`` needs slycot. :func:`minimal_realization` removes the uncontrollable,
then the unobservable part with orthonormal Krylov staircases (docs/linearize.md):

* reachable subspace: ``V = orth(B)``, then repeatedly the part of ``A V_new`` orthogonal to
  ``V`` (re-orthogonalised twice), keeping the directions whose singular value exceeds the
  tolerance; observable: the same on ``(A^T, C^T)`` of the reachable part;
* tolerance, from the numerics: a direction is numerically zero below
  ``TOL_FACTOR * n * eps * ||M||_1`` with M = A for the Krylov steps and M = B (C) for the
  first one (the rank test of MATLAB's ``ctrbf``: entries computed to a few ulps give
  residuals of that order). The gap is reported: the smallest kept and the largest dropped
  singular value, relative to the tolerance, so a decision that is close is visible.

The result is similar to the part of the system that maps inputs to outputs: its frequency
response equals the original's (to rounding) and its eigenvalues are the poles that remain.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.params import Params
from .linearize import linearize

if TYPE_CHECKING:   # python-control: imported where a StateSpace is made or read
    import control

#: Rank tolerance factor (see the module docstring).
TOL_FACTOR = 10.0


@dataclass(frozen=True)
class Reduction:
    """A minimal realisation and how it was decided.

    Attributes
    ----------
    system : control.StateSpace
        The minimal realisation (same inputs and outputs, states ``m0``, ``m1``, ...).
    removed_eigenvalues : numpy.ndarray
        Eigenvalues [1/s] of the removed (uncontrollable or unobservable) parts.
    tolerances : dict
        The rank tolerances: {"controllable": (tol B, tol A), "observable": ...}.
    smallest_kept : float
        Min over the rank decisions of a kept singular value / its tolerance.
    largest_dropped : float
        Max over the decisions of a dropped singular value / its tolerance (0 if nothing
        was dropped by a rank decision).
    """

    system: control.StateSpace
    removed_eigenvalues: np.ndarray     # eigenvalues of the removed (uncontrollable or
    #                                     unobservable) parts
    tolerances: dict                    # {"controllable": (tol B, tol A), "observable": ...}
    smallest_kept: float                # min over the decisions of kept singular value / tol
    largest_dropped: float              # max over the decisions of dropped value / tol (0 if
    #                                     nothing was dropped by a rank decision)

    @property
    def gap(self) -> float:
        """smallest kept / largest dropped (inf when nothing was dropped by a rank test)."""
        return np.inf if self.largest_dropped == 0.0 else self.smallest_kept / \
            self.largest_dropped


def _tol(M: np.ndarray, n: int) -> float:
    return TOL_FACTOR * max(n, 1) * np.finfo(float).eps * max(np.linalg.norm(M, 1), 1e-300)


def _reachable(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, tuple, float, float]:
    """Orthonormal basis of the reachable subspace of (A, B), the tolerances, and the
    smallest kept / largest dropped singular value relative to its tolerance."""
    n = A.shape[0]
    tol_b, tol_a = _tol(B, n), _tol(A, n)
    kept, dropped = np.inf, 0.0

    def split(W, tol):
        nonlocal kept, dropped
        if W.size == 0:
            return W[:, :0]
        U, s, _ = np.linalg.svd(W, full_matrices=False)
        r = int(np.sum(s > tol))
        if r:
            kept = min(kept, s[r - 1] / tol)
        if r < s.size:
            dropped = max(dropped, s[r] / tol)
        return U[:, :r]

    V = split(B, tol_b)
    new = V
    while new.shape[1] and V.shape[1] < n:
        W = A @ new
        for _ in range(2):                          # twice is enough (Kahan)
            W = W - V @ (V.T @ W)
        new = split(W, tol_a)
        V = np.hstack([V, new])
    return V, (tol_b, tol_a), kept, dropped


def _complement(V: np.ndarray) -> np.ndarray:
    n, k = V.shape
    if k == n:
        return V[:, :0]
    Q, _ = np.linalg.qr(np.hstack([V, np.eye(n)]))
    return Q[:, k:n]


def kalman_reduce(A, B, C, D=None) -> tuple[tuple[np.ndarray, ...], dict]:
    """(Am, Bm, Cm, Dm) of the controllable and observable part of (A, B, C, D), and the
    decisions (``removed_eigenvalues``, ``tolerances``, ``smallest_kept``,
    ``largest_dropped``)."""
    A, B, C = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C))
    n = A.shape[0]
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n:
        raise ParameterError("(A, B, C)", f"shapes {A.shape}, {B.shape}, {C.shape}",
                             "A n x n, B n x m, C p x n")
    D = np.zeros((C.shape[0], B.shape[1])) if D is None else np.asarray(D, dtype=float)
    if not all(np.all(np.isfinite(M)) for M in (A, B, C, D)):
        raise ParameterError("(A, B, C, D)", "non-finite entries", "finite matrices")
    Vc, tol_c, kept_c, drop_c = _reachable(A, B)
    Nc = _complement(Vc)
    removed = [np.linalg.eigvals(Nc.T @ A @ Nc)] if Nc.shape[1] else []
    Ac, Bc, Cc = Vc.T @ A @ Vc, Vc.T @ B, C @ Vc
    Vo, tol_o, kept_o, drop_o = _reachable(Ac.T, Cc.T)
    No = _complement(Vo)
    if No.shape[1]:
        removed.append(np.linalg.eigvals(No.T @ Ac @ No))
    Am, Bm, Cm = Vo.T @ Ac @ Vo, Vo.T @ Bc, Cc @ Vo
    info = {"removed_eigenvalues": np.concatenate(removed) if removed else np.zeros(0),
            "tolerances": {"controllable": tol_c, "observable": tol_o},
            "smallest_kept": float(min(kept_c, kept_o)),
            "largest_dropped": float(max(drop_c, drop_o))}
    return (Am, Bm, Cm, D), info


def minimal_realization(sys: control.StateSpace) -> Reduction:
    """The minimal realisation of a ``control.StateSpace`` (continuous time), keeping its
    input and output names; see the module docstring for the tolerances."""
    import control   # deferred: python-control is 1 s of a start (docs/architecture.md)

    if not isinstance(sys, control.StateSpace):
        raise ParameterError("sys", type(sys).__name__, "a control.StateSpace")
    (Am, Bm, Cm, Dm), info = kalman_reduce(sys.A, sys.B, sys.C, sys.D)
    nm = Am.shape[0]
    red = control.ss(Am, Bm, Cm, Dm, inputs=list(sys.input_labels),
                     outputs=list(sys.output_labels), states=[f"m{i}" for i in range(nm)],
                     name=f"{sys.name}_minimal" if sys.name else None, dt=sys.dt)
    return Reduction(red, info["removed_eigenvalues"], info["tolerances"],
                     info["smallest_kept"], info["largest_dropped"])


def plant_transfer(params: Params, inputs="delta_f", outputs="z", x=None, u=None) -> Reduction:
    """The minimal realisation of the plant linearised at (x, u), from inputs to outputs.

    Ready for python-control (``control.tf``, ``control.dcgain``): the uncontrollable and
    unobservable parts (e.g. the cancelled integrators from the fin to the depth) are removed
    by :func:`minimal_realization`.

    Parameters
    ----------
    params : Params
        The parameters to linearise with.
    inputs : str or list of str, optional
        Input name(s) of :data:`~hssv_casadi.base.vectors.INPUTS` (``"delta_c"``,
        ``"delta_f"``, [rad]); default the fin.
    outputs : str or list of str, optional
        Plant state name(s) of :data:`~hssv_casadi.base.vectors.PLANT_STATES` (z [m],
        w [m/s], q [rad/s], theta [rad]); default the depth.
    x, u : sequence of float, optional
        Operating point (plant state and inputs, SI units and radians); default level
        flight with zero deflections (0).

    Returns
    -------
    Reduction
        The minimal ``control.StateSpace`` (``.system``) and how the rank decisions were
        made.

    Raises
    ------
    ParameterError
        An unknown input or output name, or a malformed operating point.

    Examples
    --------
    >>> import control, hssv_casadi as hc
    >>> from hssv_casadi.analysis.linear.minimal import plant_transfer
    >>> g = plant_transfer(hc.Params(), "delta_f", "z").system
    >>> g.nstates, round(float(control.dcgain(g)), 4)
    (2, 0.8464)
    """
    ins = [inputs] if isinstance(inputs, str) else list(inputs)
    outs = [outputs] if isinstance(outputs, str) else list(outputs)
    for name, allowed, where in ((n, layout.INPUTS, "inputs") for n in ins):
        if name not in allowed:
            raise ParameterError(where, name, f"one of {allowed}")
    for name in outs:
        if name not in layout.PLANT_STATES:
            raise ParameterError("outputs", name, f"one of {layout.PLANT_STATES}")
    full = linearize(params, x, u)
    sub = full[[layout.PLANT_STATES.index(o) for o in outs],
               [layout.INPUTS.index(i) for i in ins]]
    import control   # deferred: python-control is 1 s of a start (docs/architecture.md)

    sub = control.ss(sub.A, sub.B, sub.C, sub.D, inputs=ins, outputs=outs,
                     states=list(layout.PLANT_STATES), name="hssv_plant")
    return minimal_realization(sub)


def dc_gain(sys: control.StateSpace) -> np.ndarray:
    """(outputs, inputs) static gains: each entry from its own minimal realisation, ``inf``
    where that realisation keeps a pole at 0 (its A numerically singular: the smallest
    singular value below the rank tolerance), e.g. the cavitator to the depth, which
    integrates; ``control.dcgain`` of the unreduced system gives inf or a huge finite number
    for both kinds of entry."""
    out = np.empty((sys.noutputs, sys.ninputs))
    for i in range(sys.noutputs):
        for j in range(sys.ninputs):
            (Am, Bm, Cm, Dm), _ = kalman_reduce(sys.A, sys.B[:, [j]], sys.C[[i], :],
                                                sys.D[[i]][:, [j]])
            if Am.shape[0] == 0:
                out[i, j] = Dm[0, 0]
            elif np.linalg.svd(Am, compute_uv=False)[-1] <= _tol(Am, Am.shape[0]):
                out[i, j] = np.inf
            else:
                out[i, j] = (Dm - Cm @ np.linalg.solve(Am, Bm))[0, 0]
    return out


__all__ = ["Reduction", "TOL_FACTOR", "dc_gain", "kalman_reduce", "minimal_realization",
           "plant_transfer"]
