"""The planing onset bounded over a box of vehicles, proved by interval arithmetic
(docs/mpc.md, "Robust MPC").

The onset ``w_on = (Rc - R) V / L`` (docs/model.md §4: contact begins at
``|w| = R' R V / L``), with ``Rc`` the cavity radius at the transom, is a smooth function of
the vehicle on a box of (m, L, n, V, sigma, Cx0) around a nominal one (it depends on L, V and
sigma; m, n and Cx0 do not appear in it). Two proofs, both on the same CasADi graph of
``model/cavity.py`` evaluated by the rigorous interval evaluator :mod:`.interval`:

1. **Branch and bound**: the onset's enclosure on sub-boxes, bisected (the widest relevant
   side first) until the smallest lower end of the enclosures is within ``tol`` of the best
   value found at a point (and likewise for the upper bound). The lower end of the
   enclosures, over sub-boxes covering the box, is a certified lower bound of the onset on
   the whole box (the enclosures contain every value); sound whatever the function's shape.
2. **Monotonicity**: the enclosure of the exact derivative (CasADi AD of the same graph) over
   the whole box; when every partial derivative has a decided sign on the box (or is
   identically 0), the onset is monotone in each parameter there, so its minimum and maximum
   are at the two vertices the signs name, and the bounds are the enclosures of the onset at
   those vertices (point boxes: the value with outward rounding, tight to a few ulps).

:func:`onset_bound` returns both; ``lower`` and ``upper`` are the tighter of the two proved
bounds (the monotone one when it is proved).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...base.errors import NoEnclosure, ParameterError
from ...model import cavity
from ...model.params import Vehicle
from .interval import Program

#: The vehicle parameters of the +-10 % set (the Monte Carlo's, studies/monte_carlo.py).
BOX_PARAMETERS: tuple[str, ...] = ("m", "L", "n", "V", "sigma", "Cx0")
#: Default gap [m/s] between the branch-and-bound's certified bound and the best point value
#: at which it stops (1e-4 m/s: 0.02 % of the smallest onset of the +-10 % box, far below
#: the 10 % margin the MPC takes off it).
BOUND_TOL = 1.0e-4
#: The branch and bound's cap on the boxes kept at once (a refusal beyond it, never a guess).
MAX_BOXES = 20000


def onset_function(base: Vehicle, names=BOX_PARAMETERS) -> ca.Function:
    """The SX Function ``[names] -> [w_on, d w_on / d names]``: the planing onset [m/s] of
    ``base`` with the parameters ``names`` (fields of :class:`Vehicle`) as inputs, and its
    exact gradient (CasADi AD), from the expressions of :mod:`hssv_casadi.model.cavity`."""
    _check_names(names)
    p = ca.SX.sym("p", len(names))
    val = {f.name: getattr(base, f.name) for f in dataclasses.fields(Vehicle)
           if f.name != "convention"}
    for i, n in enumerate(names):
        val[n] = p[i]
    rc = cavity.cavity_radius(val["L"], val["Rn"], val["sigma"])
    onset = (rc - val["R"]) * val["V"] / val["L"]
    return ca.Function("hssv_planing_onset", [p], [onset, ca.gradient(onset, p)],
                       ["p"], ["onset", "gradient"])


def _check_names(names) -> None:
    allowed = [f.name for f in dataclasses.fields(Vehicle) if f.name != "convention"]
    if not names or any(n not in allowed for n in names) or len(set(names)) != len(names):
        raise ParameterError("onset box parameters", names,
                             f"distinct fields of Vehicle among {allowed}")


def relative_box(base: Vehicle, rel: float = 0.10, names=BOX_PARAMETERS):
    """(lo, hi): the box ``value (1 -+ rel)`` of each parameter of ``names`` around ``base``."""
    if isinstance(rel, bool) or not isinstance(rel, (int, float)) or not 0.0 < rel < 1.0:
        raise ParameterError("rel", rel, "a fraction in (0, 1)")
    _check_names(names)
    c = np.array([getattr(base, n) for n in names], float)
    lo, hi = c * (1.0 - rel), c * (1.0 + rel)
    return np.minimum(lo, hi), np.maximum(lo, hi)


@dataclass(frozen=True)
class OnsetBound:
    """Proved bounds of the planing onset over a box of vehicles.

    Attributes
    ----------
    names : tuple of str
        The box's parameters (fields of Vehicle).
    lo, hi : numpy.ndarray
        The box.
    lower, upper : float
        Certified bounds [m/s]: ``lower <= w_on(v) <= upper`` for every vehicle v of the box
        (the tighter of the two proofs).
    bisection_lower, bisection_upper : float
        The branch and bound's certified bounds [m/s].
    bisection_gap : tuple of float
        Its gap to the best point values found (min side, max side) [m/s].
    boxes : int
        Sub-boxes the branch and bound enclosed in all.
    monotone : bool
        Whether the derivative's enclosure has a decided sign in every parameter.
    signs : dict
        parameter -> +1, -1 or 0 (identically 0 on the box), or None (undecided).
    argmin, argmax : dict or None
        The vertices of the minimum and the maximum (when ``monotone``).
    nominal : float
        The onset of ``base`` [m/s].
    """

    names: tuple
    lo: np.ndarray
    hi: np.ndarray
    lower: float
    upper: float
    bisection_lower: float
    bisection_upper: float
    bisection_gap: tuple
    boxes: int
    monotone: bool
    signs: dict
    argmin: dict | None
    argmax: dict | None
    nominal: float

    def vehicle(self, base: Vehicle, which: str = "min") -> Vehicle:
        """``base`` with the parameters of the minimum's (``"min"``) or maximum's vertex."""
        v = self.argmin if which == "min" else self.argmax
        if v is None:
            raise ParameterError("onset vertex", which, "a bound proved monotone")
        return dataclasses.replace(base, **v)


def _enclose_min(prog: Program, boxes_lo, boxes_hi, sign: float):
    """Certified lower bounds of ``sign * onset`` on each box: the better of the natural
    enclosure and the mean-value form ``f(c) + g(box) . (x - c)`` (c the box's centre, g the
    gradient's enclosure over the box; quadratic in the box's size, where the natural form is
    linear: the onset's L appears twice), and the gradient's magnitude bound (n_boxes x n)."""
    (elo, ehi), (glo, ghi) = prog.enclose(boxes_lo, boxes_hi)
    c = 0.5 * (boxes_lo + boxes_hi)
    (clo, chi), _ = prog.enclose(c, c)
    gmax = np.maximum(np.abs(glo), np.abs(ghi))
    r = np.maximum(boxes_hi - c, c - boxes_lo)
    # sum of the n products |g|_i r_i: each product and each addition is within 1 ulp, so a
    # relative widening of 4 n ulps (n <= 10) covers the rounding of the sum
    spread = np.sum(gmax * r, axis=1) * (1.0 + 4.0 * gmax.shape[1] * np.finfo(float).eps)
    if sign > 0:
        natural, centre = elo[:, 0], clo[:, 0]
    else:
        natural, centre = -ehi[:, 0], -chi[:, 0]
    mean_value = np.nextafter(centre - spread, -np.inf)
    return np.maximum(natural, mean_value), gmax, c


def _branch_and_bound(prog: Program, point: ca.Function, lo, hi, sign: float, tol: float,
                      max_boxes: int):
    """The certified min of ``sign * onset`` over [lo, hi] (a lower bound of it), the best
    point value (an upper bound of the min), and the boxes enclosed. A box is split along the
    side of the largest |d onset / d p_i| (p_i's width) (the "smear" rule: a side the onset
    does not depend on is never split)."""
    boxes_lo, boxes_hi = lo[None, :].copy(), hi[None, :].copy()
    total = 0
    best = math.inf
    for _ in range(200):
        low, gmax, mid = _enclose_min(prog, boxes_lo, boxes_hi, sign)
        total += boxes_lo.shape[0]
        vals = sign * np.array(point.map(mid.shape[0])(mid.T)).ravel()
        best = min(best, float(np.min(vals)))
        certified = float(np.min(low))
        keep = low < best - tol
        if not np.any(keep):
            return certified, best, total
        boxes_lo, boxes_hi, gmax = boxes_lo[keep], boxes_hi[keep], gmax[keep]
        if 2 * boxes_lo.shape[0] > max_boxes:
            raise ParameterError("onset bound tolerance", tol,
                                 f"a tolerance the branch and bound reaches within "
                                 f"{max_boxes} boxes (gap {best - certified:.3g} m/s left)")
        k = np.argmax(gmax * (boxes_hi - boxes_lo), axis=1)
        r = np.arange(boxes_lo.shape[0])
        m = 0.5 * (boxes_lo[r, k] + boxes_hi[r, k])
        a_hi = boxes_hi.copy()
        a_hi[r, k] = m
        b_lo = boxes_lo.copy()
        b_lo[r, k] = m
        boxes_lo = np.concatenate([boxes_lo, b_lo])
        boxes_hi = np.concatenate([a_hi, boxes_hi])
    raise ParameterError("onset bound tolerance", tol, "a tolerance reached in 200 rounds")


def onset_bound(base: Vehicle | None = None, rel: float = 0.10, *, names=BOX_PARAMETERS,
                lo=None, hi=None, tol: float = BOUND_TOL,
                max_boxes: int = MAX_BOXES) -> OnsetBound:
    """Certified lower and upper bounds of the planing onset over a box of vehicles.

    Parameters
    ----------
    base : Vehicle, optional
        The nominal vehicle (default ``Vehicle()``); the parameters not in ``names`` keep
        its values.
    rel : float, optional
        The box ``value (1 -+ rel)`` of each parameter (ignored when ``lo`` and ``hi`` are
        given).
    names : tuple of str, optional
        The box's parameters (fields of Vehicle), default (m, L, n, V, sigma, Cx0).
    lo, hi : array_like, optional
        An explicit box (one entry a name).
    tol : float, optional
        The branch and bound stops when its certified bound is within ``tol`` [m/s] of the
        best value found at a point of the box.
    max_boxes : int, optional
        The branch and bound's cap on the boxes kept at once.

    Returns
    -------
    OnsetBound
        The bounds, how each was proved, and the extremal vertices.

    Raises
    ------
    ParameterError
        A bad box, or a box holding vehicles whose cavity is not real or does not hold the
        body (the onset's graph has no enclosure there), or a tolerance not reached within
        ``max_boxes``.
    """
    base = base or Vehicle()
    if not isinstance(base, Vehicle):
        raise ParameterError("base", base, "a hssv_casadi.Vehicle")
    names = tuple(names)
    if lo is None or hi is None:
        lo, hi = relative_box(base, rel, names)
    lo, hi = np.asarray(lo, float).ravel(), np.asarray(hi, float).ravel()
    if lo.shape != (len(names),) or hi.shape != lo.shape or not (
            np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi)):
        raise ParameterError("onset box", (lo, hi), f"finite lo <= hi, {len(names)} entries")
    if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not tol > 0:
        raise ParameterError("onset bound tolerance", tol, "a number > 0 [m/s]")
    f = onset_function(base, names)
    prog = Program(f)
    point = ca.Function("onset_at", [f.sx_in(0)], [f(f.sx_in(0))[0]])
    box = {n: (float(a), float(b)) for n, a, b in zip(names, lo, hi)}
    try:
        for v in (lo, hi):  # the two extreme corners are vehicles the model accepts
            dataclasses.replace(base, **dict(zip(names, map(float, v))))
    except ParameterError as exc:
        raise ParameterError("onset box", box, f"vehicles the model accepts on the whole box "
                             f"(at a corner: {exc})") from None
    try:
        # the whole box: the onset and its gradient
        (_, _), (glo, ghi) = prog.enclose(lo, hi)
        b_lo, g_lo, n_lo = _branch_and_bound(prog, point, lo, hi, 1.0, tol, max_boxes)
        b_hi, g_hi, n_hi = _branch_and_bound(prog, point, lo, hi, -1.0, tol, max_boxes)
    except NoEnclosure as exc:
        raise ParameterError("onset box", box, f"vehicles whose cavity is real and holds the body on the whole "
                             f"box (interval arithmetic: {exc})") from None
    if not b_lo > 0.0:
        raise ParameterError("onset box", box, f"vehicles whose cavity holds the body on the "
                             f"whole box (the onset's certified lower bound is {b_lo:.4g} m/s)")
    signs = {}
    for i, n in enumerate(names):
        a, b = float(glo[0, i]), float(ghi[0, i])
        signs[n] = 0 if (a == 0.0 and b == 0.0) else 1 if a > 0.0 else -1 if b < 0.0 else None
    monotone = all(s is not None for s in signs.values())
    lower, upper = b_lo, -b_hi
    argmin = argmax = None
    if monotone:
        vmin = np.array([lo[i] if signs[n] > 0 else hi[i] if signs[n] < 0 else
                         0.5 * (lo[i] + hi[i]) for i, n in enumerate(names)])
        vmax = np.array([hi[i] if signs[n] > 0 else lo[i] if signs[n] < 0 else
                         0.5 * (lo[i] + hi[i]) for i, n in enumerate(names)])
        (mlo, _), _ = prog.enclose(vmin, vmin)
        (_, Mhi), _ = prog.enclose(vmax, vmax)
        lower, upper = max(lower, float(mlo[0, 0])), min(upper, float(Mhi[0, 0]))
        argmin = {n: float(v) for n, v in zip(names, vmin) if signs[n] != 0}
        argmax = {n: float(v) for n, v in zip(names, vmax) if signs[n] != 0}
    return OnsetBound(names=names, lo=lo, hi=hi, lower=lower, upper=upper,
                      bisection_lower=b_lo, bisection_upper=-b_hi,
                      bisection_gap=(g_lo - b_lo, g_hi - b_hi), boxes=n_lo + n_hi,
                      monotone=monotone, signs=signs, argmin=argmin, argmax=argmax,
                      nominal=float(base.planing_onset_w))


def box_vertices(bound: OnsetBound) -> list[dict]:
    """Every vertex of the bound's box, as {parameter: value} (2^n of them)."""
    return [dict(zip(bound.names, map(float, c)))
            for c in itertools.product(*zip(bound.lo, bound.hi))]


__all__ = ["BOX_PARAMETERS", "OnsetBound", "onset_bound", "onset_function", "relative_box",
           "box_vertices"]
