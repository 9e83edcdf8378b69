"""The rate-bounded LMI of :mod:`.lpv_stability` proved for every speed of the interval, not
only at grid points (docs/envelope.md §2): on each cell of the grid the LMI matrix is bounded
between its values at the cell's ends by a second-derivative remainder, from rigorous interval
enclosures of dA/dV and d2A/dV2 on the CasADi graph (:mod:`.interval`); cells that fail are
refined.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import cvxpy as cp
import numpy as np
import scipy.linalg

from ...base.progress import solver_warnings_rechecked
from ...base import vectors as layout
from ...base.errors import NoEnclosure, ParameterError
from ...model.functions import build
from ...model.params import Actuators
from .interval import Program


# --- the proof over the whole interval (docs/envelope.md §2) --------------------------------
#: Sub-boxes a cell's derivative enclosure is computed on (the maximum over them is taken).
N_SUB = 8
#: The cap of the adaptive refinement: at most this many cells over the interval.
MAX_CELLS = 1024
#: Refinement rounds at most (each halves every cell not proved).
MAX_ROUNDS = 12
_U = np.finfo(float).eps / 2.0


@dataclass(frozen=True)
class LpvFamily:
    """x' = A(V) x for V in [breaks[0], breaks[-1]]: on each piece [breaks[k], breaks[k+1]],
    A(V) is the SX Function ``pieces[k]`` (V -> [A, dA/dV, d2A/dV2], each n x n flattened
    column-major), smooth there (the interval evaluator proves it on each cell). The
    enclosures computed are kept (they depend on the family only), so a bisection on the
    decay rate reuses them."""

    breaks: np.ndarray
    pieces: tuple
    n: int
    _programs: dict = field(default_factory=dict, compare=False, repr=False)
    _cells: dict = field(default_factory=dict, compare=False, repr=False)
    _points: dict = field(default_factory=dict, compare=False, repr=False)

    def piece_of(self, a: float, b: float) -> int:
        """The index k of the piece [breaks[k], breaks[k+1]] that holds the cell [a, b] of V [m/s].

        Parameters
        ----------
        a, b : float
            The cell's ends [m/s], a < b.

        Returns
        -------
        int
            The piece's index in ``pieces``.

        Raises
        ------
        ParameterError
            The cell is not inside one piece (it straddles a break or lies outside).
        """
        k = int(np.searchsorted(self.breaks, a, side="right") - 1)
        k = min(max(k, 0), len(self.pieces) - 1)
        if not (self.breaks[k] <= a < b <= self.breaks[k + 1]):
            raise ParameterError("cell", (a, b), f"inside one piece of {self.breaks.tolist()}")
        return k

    def enclosures(self, k: int, lo, hi) -> list:
        """[A, dA/dV, d2A/dV2] enclosed over the boxes [lo, hi] of piece k (interval.enclose)."""
        if k not in self._programs:
            self._programs[k] = Program(self.pieces[k])
        return self._programs[k].enclose(np.asarray(lo, float).reshape(-1, 1),
                                         np.asarray(hi, float).reshape(-1, 1))

    def at_points(self, k: int, vs) -> dict:
        """{v: (lower, upper) of A(v)} (n x n) for the speeds vs of piece k (kept)."""
        new = sorted({float(v) for v in vs} - {v for (kk, v) in self._points if kk == k})
        if new:
            (lo, hi), = self.enclosures(k, new, new)[:1]
            for j, v in enumerate(new):
                self._points[(k, v)] = (lo[j].reshape(self.n, self.n, order="F"),
                                        hi[j].reshape(self.n, self.n, order="F"))
        return {float(v): self._points[(k, float(v))] for v in vs}

    def cell_derivatives(self, cells, n_sub: int) -> dict:
        """{(a, b, k): ((lo, hi) of A', (lo, hi) of A'') over [a, b] (n x n, the hull over
        n_sub sub-boxes), or the NoEnclosure message} (kept). All new cells of a piece are
        enclosed in one pass; if that pass fails, cell by cell."""
        out = {}
        todo: dict = {}
        for c in cells:
            key = (*c, n_sub)
            if key not in self._cells:
                todo.setdefault(c[2], []).append(c)
        for k, cs in todo.items():
            edges = [np.linspace(a, b, n_sub + 1) for a, b, _ in cs]
            lo = np.concatenate([e[:-1] for e in edges])
            hi = np.concatenate([e[1:] for e in edges])
            try:
                _, d1, d2 = self.enclosures(k, lo, hi)
            except NoEnclosure:
                for c in cs:
                    e = np.linspace(c[0], c[1], n_sub + 1)
                    try:
                        _, e1, e2 = self.enclosures(k, e[:-1], e[1:])
                    except NoEnclosure as exc:
                        self._cells[(*c, n_sub)] = str(exc)
                        continue
                    self._cells[(*c, n_sub)] = self._hull(e1, e2, 0, n_sub)
                continue
            for j, c in enumerate(cs):
                self._cells[(*c, n_sub)] = self._hull(d1, d2, j * n_sub, (j + 1) * n_sub)
        for c in cells:
            out[c] = self._cells[(*c, n_sub)]
        return out

    def _hull(self, d1, d2, i, j):
        n = self.n
        return tuple((lo[i:j].min(axis=0).reshape(n, n, order="F"),
                      hi[i:j].max(axis=0).reshape(n, n, order="F")) for lo, hi in (d1, d2))


def family_from_expression(V: ca.SX, A: ca.SX, breaks) -> LpvFamily:
    """The family of one SX expression ``A`` (n x n) of the scalar symbol ``V`` on every piece
    between ``breaks`` (at least two increasing speeds)."""
    breaks = _check_breaks(breaks)
    if A.shape[0] != A.shape[1]:
        raise ParameterError("A", A.shape, "a square SX expression")
    return LpvFamily(breaks, tuple(_piece_function(V, A) for _ in breaks[1:]), A.shape[0])


def loop_family(params_at, breaks) -> LpvFamily:
    """The closed loop (plant, servos, LESO; exact Jacobian about level flight) whose raw
    parameter vector is the linear interpolation in V between ``breaks`` of
    ``params_at(V).to_vector()``: what the C loop flies along a knot table (it interpolates
    the parameter vector linearly in time, and V is linear in time between knots). The breaks
    must include every node of the schedule (where the gains have a kink): checked at three
    interior points of every piece, a mismatch is refused."""
    breaks = _check_breaks(breaks)
    jac = build()["hssv_cl_jac"]
    n = len(layout.cl_states(2))
    V = ca.SX.sym("V")

    def vec(Vk):
        p = params_at(float(Vk))
        if p.ladrc.order != 2:
            raise ParameterError("Ladrc.order", p.ladrc.order, "2 (the in-memory functions)")
        p = dataclasses.replace(p, actuators=Actuators(mode="ideal", omega=p.actuators.omega))
        return np.array(p.to_vector(), float)

    pieces = []
    for a, b in zip(breaks[:-1], breaks[1:]):
        pa, pb = vec(a), vec(b)
        for f in (0.25, 0.5, 0.75):
            pm = vec(a + f * (b - a))
            lin = pa + f * (pb - pa)
            if not np.allclose(pm, lin, rtol=1e-12, atol=1e-12 * np.abs(pa).max()):
                j = int(np.argmax(np.abs(pm - lin)))
                raise ParameterError("breaks", breaks.tolist(),
                                     f"every kink of the schedule: {layout.param_names()[j]} is "
                                     f"not affine in V on [{a:g}, {b:g}]")
        s = (V - a) / (b - a)
        A_cl, _ = jac(ca.DM.zeros(n), ca.DM.zeros(len(layout.CL_INPUTS)), 0.0,
                      ca.DM(pa) + s * ca.DM(pb - pa))
        pieces.append(_piece_function(V, ca.SX(A_cl)))
    return LpvFamily(breaks, tuple(pieces), n)


def _check_breaks(breaks) -> np.ndarray:
    b = np.asarray(breaks, float)
    if b.ndim != 1 or b.size < 2 or not np.all(np.isfinite(b)) or np.any(np.diff(b) <= 0):
        raise ParameterError("breaks", breaks, "at least two finite increasing speeds")
    return b


def _piece_function(V: ca.SX, A: ca.SX) -> ca.Function:
    a = ca.vec(A)
    d1 = ca.jacobian(a, V)
    return ca.Function("lpv_piece", [V], [a, d1, ca.jacobian(d1, V)])


def _balance(family: LpvFamily) -> np.ndarray:
    """The diagonal of the balancing similarity (powers of two, so that balancing and the
    enclosures' scaling are exact), from A at the middle of the interval; ones if not."""
    Vm = 0.5 * (family.breaks[0] + family.breaks[-1])
    k = family.piece_of(*_cell_around(family, Vm))
    A = np.array(family.pieces[k](Vm)[0]).reshape(family.n, family.n, order="F")
    _, T = scipy.linalg.matrix_balance(A, permute=False, separate=False)
    t = np.diag(T).copy()
    if np.any(t <= 0) or np.any(np.log2(t) != np.round(np.log2(t))):
        return np.ones(family.n)
    return t


def _cell_around(family: LpvFamily, V: float) -> tuple[float, float]:
    k = int(min(max(np.searchsorted(family.breaks, V, side="right") - 1, 0),
                len(family.pieces) - 1))
    return float(family.breaks[k]), float(family.breaks[k + 1])


def _scaled(M: np.ndarray, t: np.ndarray) -> np.ndarray:
    """T^-1 M T entrywise, T = diag(t) (exact for powers of two)."""
    return M * t[None, :] / t[:, None]


def prove_rate_bounded(family: LpvFamily, rate: float, decay: float = 0.0, speeds=None, *,
                       max_cells: int = MAX_CELLS, n_sub: int = N_SUB,
                       solver: str = "CLARABEL") -> dict:
    """A proof that x' P(V(t)) x decays at least as exp(-2 decay t) along every trajectory of
    x' = A(V(t)) x with V(t) in [V_min, V_max] = [breaks[0], breaks[-1]] and |V'| <= ``rate``
    [m/s^2], for *every* V of the interval, not only at grid points (docs/envelope.md §2).

    The LMI (P(+-1) >= I, M <= -I) is solved at the speeds ``speeds`` and the breaks, with
    M(V, s) = A^T P + P A + s (rate/V_half) P1 + 2 decay P (s = +-1), for the decay plus the
    first feasible of :data:`DECAY_MARGINS` (a margin in proportion to P). Then on each cell [a, b]
    of the grid, for the solver's P0, P1 (recomputed with numpy, never trusted):
    lambda_max M(V) <= max over the cell's ends of lambda_max M + (b - a)^2/8 ||B2||_F, B2 an
    entrywise bound of |M''(V)| on the cell from interval enclosures of A' and A''
    (analysis/interval.py), after a congruence R^T M R (none, the Jacobi scaling of the ends'
    diagonals, or R = L^-T with L L^T = -(mean of the ends' M): any of them is a proof). A
    cell that fails is halved (its midpoint is checked with the same P); a grid speed where M
    itself is not negative with a margin of :data:`LMI_ADD` joins the LMI's speeds and the
    LMI is solved again. Up to ``max_cells``.

    Returns {"proved", "interval", "rate", "decay", "not_proved" (list of [V_a, V_b], merged),
    "reason", "n_cells", "n_lmi_speeds", "n_solves", "lmi_decay_margin", "margin" (the
    smallest -lambda_max bound at the cells' ends), "remainder_max" (the largest remainder
    bound), "tightest" (the largest remainder / margin of a cell, < 1 when proved),
    "gridded_feasible" (the old test: the LMI at its speeds only, checked by numpy there),
    "P0", "P1" (original coordinates),
    "status"}. All in the coordinates of the congruence that proved each cell.
    """
    if not (np.isfinite(rate) and rate >= 0.0):
        raise ParameterError("rate", rate, "a finite rate bound >= 0 [m/s^2]")
    if not (np.isfinite(decay) and decay >= 0.0):
        raise ParameterError("decay", decay, "a finite decay rate >= 0 [1/s]")
    if int(max_cells) != max_cells or max_cells < len(family.pieces):
        raise ParameterError("max_cells", max_cells, f"an integer >= {len(family.pieces)}")
    if int(n_sub) != n_sub or n_sub < 1:
        raise ParameterError("n_sub", n_sub, "an integer >= 1")
    lo, hi = float(family.breaks[0]), float(family.breaks[-1])
    pts = set(float(v) for v in family.breaks)
    if speeds is not None:
        sp = np.asarray(speeds, float)
        if sp.ndim != 1 or not np.all(np.isfinite(sp)) or np.any((sp < lo) | (sp > hi)):
            raise ParameterError("speeds", speeds, f"finite speeds in [{lo:g}, {hi:g}]")
        pts |= set(float(v) for v in sp)
    grid = sorted(pts)
    cells = [(a, b, family.piece_of(a, b)) for a, b in zip(grid[:-1], grid[1:])]
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    td = rate / half
    t = _balance(family)
    A_at: dict = {}

    def A_end(v, k):
        if (v, k) not in A_at:
            Al, Ah = family.at_points(k, [v])[v]
            A_at[(v, k)] = (_scaled(0.5 * (Al + Ah), t), _scaled(0.5 * (Ah - Al), t))
        return A_at[(v, k)]

    lmi = {(v, k) for a, b, k in cells for v in (a, b)}
    bounds: dict = {}
    out = {"proved": False, "interval": (lo, hi), "rate": float(rate), "decay": float(decay),
           "not_proved": [[lo, hi]], "P0": None, "P1": None, "gridded_feasible": None,
           "n_solves": 0}
    P0 = P1 = None
    for rnd in range(MAX_ROUNDS + 1):
        if P0 is None:
            points = [((v - mid) / half, A_end(v, k)[0]) for v, k in sorted(lmi)]
            for extra in DECAY_MARGINS:    # a margin that scales with P, if there is room
                sol = _solve_points(points, td, decay + extra, solver)
                out["n_solves"] += 1
                if sol["P0"] is not None:
                    break
            out.update(status=sol["status"], n_lmi_speeds=len({v for v, _ in lmi}),
                       lmi_decay_margin=extra)
            if sol["P0"] is None:
                # after a refinement: where the previous P failed (the speeds that made the
                # LMI infeasible are there); else nowhere proved
                where = out["not_proved"] if rnd else [[lo, hi]]
                out.update(reason=f"the LMI has no solution at {out['n_lmi_speeds']} speeds "
                                  f"({sol['status']}): no P(V) = P0 + theta P1 of this form",
                           not_proved=where, n_cells=len(cells))
                if out["gridded_feasible"] is None:
                    out["gridded_feasible"] = False
                return out
            P0, P1 = sol["P0"], sol["P1"]
            ends: dict = {}
            if not all(_lambda_min_lower(P0 + s * P1, P0, P1) > 0 for s in (-1.0, 1.0)):
                out.update(reason="P(V) is not positive definite at an end of the interval "
                                  "(numpy check of the solver's P0, P1)", not_proved=[[lo, hi]],
                           n_cells=len(cells), gridded_feasible=False)
                return out
        for k in {c[2] for c in cells}:     # every new end of a piece in one pass
            family.at_points(k, [v for c in cells if c[2] == k for v in c[:2]])
        derivs = family.cell_derivatives(cells, n_sub)
        for a, b, k in cells:
            for v in (a, b):
                if (v, k) not in ends:
                    ends[(v, k)] = _end_matrices(*A_end(v, k), P0, P1, (v - mid) / half, td,
                                                 decay)
        verdicts = []
        for a, b, k in cells:
            key = (a, b, k)
            if key not in bounds:
                bounds[key] = _derivative_bounds(derivs[key], t)
            verdicts.append(_cell_verdict(a, b, [ends[(a, k)], ends[(b, k)]], bounds[key],
                                          P0, P1, (a - mid) / half, (b - mid) / half, half))
        if out["gridded_feasible"] is None:   # what the gridded test alone would have said
            out["gridded_feasible"] = bool(all(v["end"] < 0 for v in verdicts))
        out.update(n_cells=len(cells), grid=sorted({c[0] for c in cells} | {hi}),
                   P0=_unscale(P0, t), P1=_unscale(P1, t),
                   margin=float(min(-v["end"] for v in verdicts)),
                   remainder_max=float(max(v["remainder"] for v in verdicts)),
                   tightest=float(max(v["remainder"] / max(-v["end"], 1e-300)
                                      for v in verdicts)))
        failed = [(c, v) for c, v in zip(cells, verdicts) if not v["proved"]]
        own = sorted(v for v, k in lmi if (v, k) in ends and ends[(v, k)]["plain"] >= 0)
        if own:   # the solver's P fails its own constraints: no refinement can help
            out.update(reason=f"the solver's P0, P1 do not satisfy the LMI at {len(own)} of its "
                              f"speeds (numpy check; status {out['status']})",
                       not_proved=_merge([[a, b] for (a, b, _), _ in failed]))
            return out
        if not failed:
            out.update(proved=True, not_proved=[], reason="")
            return out
        out["not_proved"] = _merge([[a, b] for (a, b, _), _ in failed])
        why = next((v["why"] for _, v in failed if v["why"]), None)
        out["reason"] = (f"{len(failed)} of {len(cells)} cells not proved after {rnd} "
                         "refinements" + (f" (no enclosure: {why})" if why else ""))
        weak = {(v, c[2]) for c, _ in failed for v in c[:2]
                if ends[(v, c[2])]["plain"] > -LMI_ADD} - lmi
        if len(cells) + len(failed) > max_cells or rnd == MAX_ROUNDS:
            out["reason"] += f"; the cap of {max_cells} cells is reached" \
                if len(cells) + len(failed) > max_cells else ""
            return out
        if weak:                     # P itself is not good enough there: solve again
            lmi |= weak
            P0 = P1 = None
        bad = {c for c, _ in failed}
        new = []
        for c in cells:
            if c in bad:
                a, b, k = c
                m = 0.5 * (a + b)
                new += [(a, m, k), (m, b, k)]
            else:
                new.append(c)
        cells = new
    return out


#: The LMI is solved for the decay asked plus the first of these [1/s] that is feasible: at
#: its speeds M <= -I - 2 margin P, a margin in proportion to P, which the remainder bounds
#: (also in proportion to P) can be made small against by refining.
DECAY_MARGINS = (0.05, 0.01, 0.0)
#: A grid speed whose LMI matrix is not below -LMI_ADD (the LMI imposes -1 at its speeds)
#: joins the LMI's speeds when the refinement needs it.
LMI_ADD = 0.25


def _end_matrices(A, Arad, P0, P1, th: float, td: float, decay: float) -> dict:
    """At a cell's end, for s = +-1: M (computed), E (entrywise bound of |M_exact - M|: A
    anywhere in [A - Arad, A + Arad], the enclosure of the graph at V, and the rounding of
    forming M, gamma |parts| with gamma = 16 (n + 4) u, ample for dot products of length n
    and the affine P(theta)); "plain": the unscaled upper bound of lambda_max."""
    n = A.shape[0]
    P = P0 + th * P1
    Pabs = np.abs(P0) + abs(th) * np.abs(P1)
    spread = Arad.T @ Pabs + Pabs @ Arad
    parts = np.abs(A).T @ Pabs + Pabs @ np.abs(A) + td * np.abs(P1) + 2.0 * decay * Pabs
    E = spread + 16 * (n + 4) * _U * parts
    Ms = []
    for s in (-1.0, 1.0):
        M = A.T @ P + P @ A + s * td * P1 + 2.0 * decay * P
        Ms.append(0.5 * (M + M.T))
    return {"M": Ms, "E": E, "plain": max(_lam_upper(M, E, None) for M in Ms)}


def _lam_upper(M, E, S) -> float:
    """An upper bound of lambda_max of the exact matrix, |exact - M| <= E, after the
    congruence S M S (S = diag, None: identity): ||S E S||_F (Weyl) and the symmetric
    eigensolver's backward error, taken as 10 n u ||S M S||_F (LAPACK's bound with a constant
    of our choosing; it also covers the 2 u of forming S M S)."""
    if S is not None:
        M = S[:, None] * M * S[None, :]
        E = S[:, None] * E * S[None, :]
    n = M.shape[0]
    return float(np.linalg.eigvalsh(M).max() + np.linalg.norm(E)
                 + 10 * n * _U * np.linalg.norm(M))


def _cell_verdict(a, b, ends, bounds, P0, P1, tha, thb, half) -> dict:
    d1, d2, why = bounds
    plain = max(e["plain"] for e in ends)
    if why is not None:
        return {"proved": False, "end": plain, "remainder": np.inf, "why": why}
    B2 = _second_derivative_bound(d1, d2, P0, P1, tha, thb, half)
    h2 = (b - a) ** 2 / 8.0 * (1.0 + 1e-12)
    best = (plain, h2 * float(np.linalg.norm(B2)))
    diag = np.max([-np.diag(M) for e in ends for M in e["M"]], axis=0)
    if np.all(diag > 0):                     # Jacobi scaling: the same sign, maybe tighter
        S = 1.0 / np.sqrt(diag)
        end = max(_lam_upper(M, e["E"], S) for e in ends for M in e["M"])
        rem = h2 * float(np.linalg.norm(S[:, None] * B2 * S[None, :]))
        if end + rem < best[0] + best[1]:
            best = (end, rem)
    R = _full_congruence(ends)
    if R is not None:                        # the metric of -M at the cell's ends
        Ra = np.abs(R)
        end = max(_lam_upper_full(M, e["E"], R) for e in ends for M in e["M"])
        rem = h2 * float(np.linalg.norm(Ra.T @ B2 @ Ra)) * (1.0 + 1e-12)
        if end + rem < best[0] + best[1]:
            best = (end, rem)
    return {"proved": bool(best[0] + best[1] < 0), "end": best[0], "remainder": best[1],
            "why": None}


def _full_congruence(ends):
    """R with R^T (-M_avg) R = I (M_avg: the mean of the ends' matrices), or None."""
    Mavg = np.mean([M for e in ends for M in e["M"]], axis=0)
    try:
        L = np.linalg.cholesky(-0.5 * (Mavg + Mavg.T))
        R = scipy.linalg.solve_triangular(L, np.eye(L.shape[0]), lower=True).T
    except (np.linalg.LinAlgError, ValueError):
        return None
    return R if np.all(np.isfinite(R)) else None


def _lam_upper_full(M, E, R) -> float:
    """An upper bound of lambda_max of R^T X R for the exact X, |X - M| <= E: the computed
    R^T M R (rounding <= gamma |R|^T |M| |R|, gamma = 16 (2n + 4) u), ||  |R|^T E |R| ||_F
    (Weyl) and the eigensolver's 10 n u ||.||_F (as :func:`_lam_upper`)."""
    n = M.shape[0]
    Ra = np.abs(R)
    X = R.T @ M @ R
    X = 0.5 * (X + X.T)
    err = Ra.T @ E @ Ra + 16 * (2 * n + 4) * _U * (Ra.T @ np.abs(M) @ Ra)
    return float(np.linalg.eigvalsh(X).max() + np.linalg.norm(err)
                 + 10 * n * _U * np.linalg.norm(X))


def _merge(iv):
    out = []
    for a, b in sorted(iv):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def _unscale(P: np.ndarray, t: np.ndarray) -> np.ndarray:
    """P_b in balanced coordinates x_b = T^-1 x -> T^-T P_b T^-1."""
    return P / t[:, None] / t[None, :]


def _solve_points(points, td: float, decay: float, solver: str) -> dict:
    """P0, P1 with P(+-1) >= I, A^T P + P A +- td P1 + 2 decay P <= -I at every (theta, A),
    and the smallest t with P(+-1) <= t I (a small P keeps the remainder bounds small against
    the margin 1)."""
    n = points[0][1].shape[0]
    P0 = cp.Variable((n, n), symmetric=True)
    P1 = cp.Variable((n, n), symmetric=True)
    tt = cp.Variable()
    eye = np.eye(n)
    cons = [P0 - P1 >> eye, P0 + P1 >> eye, P0 - P1 << tt * eye, P0 + P1 << tt * eye]
    for th, A in points:
        P = P0 + th * P1
        for s in (-1.0, 1.0):
            M = A.T @ P + P @ A + s * td * P1 + 2.0 * decay * P
            cons.append(0.5 * (M + M.T) << -eye)
    # The small-P objective first; near the edge of feasibility Clarabel may fail on it, then
    # the plain feasibility problem (which solution is used does not matter: the numpy proof
    # decides; a solver failure is a failed proof).
    status = "not solved"
    for objective, slv in ((tt, solver), (0, solver)):
        prob = cp.Problem(cp.Minimize(objective),
                          cons if objective is tt else cons[:2] + cons[4:])
        try:
            with solver_warnings_rechecked("LPV proof LMI"):   # the numpy proof decides
                prob.solve(solver=slv)
        except cp.SolverError as exc:
            status = f"{slv}: solver error ({str(exc).split('.')[0]})"
            continue
        status = f"{slv}: {prob.status}"
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and P0.value is not None:
            break
        if prob.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return {"status": status, "P0": None, "P1": None}
    else:
        return {"status": status, "P0": None, "P1": None}
    Q0, Q1 = np.asarray(P0.value), np.asarray(P1.value)
    if not (np.all(np.isfinite(Q0)) and np.all(np.isfinite(Q1))):
        return {"status": "non-finite solution", "P0": None, "P1": None}
    return {"status": status, "P0": 0.5 * (Q0 + Q0.T), "P1": 0.5 * (Q1 + Q1.T)}


def _lambda_min_lower(P: np.ndarray, P0: np.ndarray, P1: np.ndarray) -> float:
    """A lower bound of lambda_min of the exact P0 +- P1 (rounding as in :func:`_lam_upper`)."""
    n = P.shape[0]
    return -_lam_upper(-P, 4 * _U * (np.abs(P0) + np.abs(P1)), None) \
        if n else float("inf")


def _derivative_bounds(d, t: np.ndarray):
    """((mid, rad) of A', (mid, rad) of A'') entrywise on a cell in balanced coordinates
    from the family's enclosures ``d``, or (None, None, why) when interval arithmetic gives
    no smooth enclosure there (``d`` is then its message)."""
    if isinstance(d, str):
        return None, None, d

    def midrad(lo_, hi_):   # mid +- rad, the radius rounded outwards
        m = 0.5 * (lo_ + hi_)
        r = np.maximum(hi_ - m, m - lo_) * (1.0 + 4 * _U)
        return _scaled(m, t), _scaled(r, t)

    return midrad(*d[0]), midrad(*d[1]), None


def _second_derivative_bound(d1, d2, P0, P1, tha: float, thb: float, half: float):
    """B2 >= |M''(V)| entrywise on a cell, in midpoint-radius interval arithmetic:
    M'' = A''^T P + P A'' + 2 (A'^T Q + Q A'), Q = dP/dV = P1 / V_half (a point), A' and A''
    in their enclosures on the cell (mid, rad) and P(V) = P0 + theta P1 in mid +- rad over
    the cell's theta. |X Y - Xm Ym| <= |Xm| Yr + Xr |Ym| + Xr Yr for X in Xm +- Xr, Y in
    Ym +- Yr. The decay and rate terms are affine in V and do not contribute. The rounding of
    the midpoint products is bounded from their magnitudes; the sums of nonnegative terms are
    rounded up by a relative 1e-12."""
    (m1, r1), (m2, r2) = d1, d2
    Pm = P0 + 0.5 * (tha + thb) * P1
    Pr = 0.5 * abs(thb - tha) * np.abs(P1)
    Q = P1 / half
    n = Pm.shape[0]
    X = m2.T @ Pm + 2.0 * (m1.T @ Q)
    R = np.abs(m2).T @ Pr + r2.T @ np.abs(Pm) + r2.T @ Pr + 2.0 * (r1.T @ np.abs(Q))
    # the rounding of X (it may cancel): gamma |m2|^T |Pm| + ..., gamma = 16 (n + 4) u
    R += 16 * (n + 4) * _U * (np.abs(m2).T @ np.abs(Pm) + 2.0 * (np.abs(m1).T @ np.abs(Q)))
    mid = X + X.T
    rad = R + R.T
    return (np.abs(mid) + rad) * (1.0 + 1e-12)


def max_proved_decay(family: LpvFamily, rate: float, hi: float = 20.0, iters: int = 10,
                     speeds=None, solver: str = "CLARABEL", **kw) -> dict:
    """The largest decay rate [1/s] proved on the whole interval for |V'| <= ``rate``
    (bisection in [0, hi] on :func:`prove_rate_bounded`); {"decay": 0.0, "verdict": ...} with
    the refusal's verdict when not even decay 0 is proved."""
    v0 = prove_rate_bounded(family, rate, 0.0, speeds, solver=solver, **kw)
    if not v0["proved"]:
        return {"decay": 0.0, "proved": False, "verdict": v0}
    best = v0
    lo, up = 0.0, hi
    top = prove_rate_bounded(family, rate, up, speeds, solver=solver, **kw)
    if top["proved"]:
        return {"decay": up, "proved": True, "verdict": top}
    for _ in range(iters):
        m = 0.5 * (lo + up)
        v = prove_rate_bounded(family, rate, m, speeds, solver=solver, **kw)
        if v["proved"]:
            lo, best = m, v
        else:
            up = m
    return {"decay": lo, "proved": True, "verdict": best}
