"""Rigorous enclosures of a CasADi SX function over boxes: interval arithmetic on its
expression graph (docs/envelope.md §2, the proof between grid points).

``enclose(f, lo, hi)`` walks the instructions of the SX Function ``f`` (one vector input)
once, with every work value an interval [lo, hi] held as numpy arrays over m boxes at once,
and returns for each output an interval that contains the output's value at *every* point of
each box. Rounding is outward: after +, -, *, / and sqrt (correctly rounded in IEEE 754) each
bound moves one ulp outwards; after exp, log, sin, cos and pow (libm, not correctly rounded)
:data:`LIBM_ULPS` ulps. The enclosure is of the function as the graph computes it from its
double constants, i.e. of the model with its constants as stored.

The evaluator also proves smoothness, because the bound it serves (an interpolation remainder
from a second-derivative bound) needs it: an operation outside its smooth domain on a box (a
division or an inverse by an interval containing 0, sqrt or log of an interval reaching 0,
fabs or sign of an interval containing 0, a comparison, fmin or fmax not decided on the box)
raises :class:`~hssv_casadi.base.errors.NoEnclosure`, and so does an operation it does not know.
Boxes are closed, so a branch that switches between two adjacent boxes is undecided on at
least one of them. Hence a successful enclosure over boxes covering an interval means that
every branch of the graph is the same on the whole interval and every operation is smooth
there, so the function is smooth there and the enclosures of its AD derivatives (exact
derivatives of the same graph) bound its true derivatives.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...base.errors import NoEnclosure, ParameterError

#: Outward widening after a libm function [ulps] (glibc's documented errors for exp, log,
#: sin, cos, pow in double are at most 1-2 ulps; 4 is the margin taken).
LIBM_ULPS = 4

_OPS = {name: getattr(ca, name) for name in dir(ca) if name.startswith("OP_")}
_NAMES = {v: k for k, v in _OPS.items()}


def _out(lo, hi, ulps: int = 1):
    for _ in range(ulps):
        lo = np.nextafter(lo, -np.inf)
        hi = np.nextafter(hi, np.inf)
    return lo, hi


def _mul(a, b):
    (al, ah), (bl, bh) = a, b
    c = np.stack([al * bl, al * bh, ah * bl, ah * bh])
    return _out(c.min(axis=0), c.max(axis=0))


def _recip(a, what: str):
    al, ah = a
    if np.any((al <= 0.0) & (ah >= 0.0)):
        raise NoEnclosure(f"{what} of an interval containing 0")
    return _out(1.0 / ah, 1.0 / al)


def _sq(a):
    al, ah = a
    lo2, hi2 = al * al, ah * ah
    cross = (al <= 0.0) & (ah >= 0.0)
    lo = np.where(cross, 0.0, np.minimum(lo2, hi2))
    hi = np.maximum(lo2, hi2)
    lo, hi = _out(lo, hi)
    return np.where(cross, 0.0, lo), hi


def _positive(a, what: str):
    if np.any(a[0] <= 0.0):
        raise NoEnclosure(f"{what} of an interval reaching 0 or below")


def _periodic(a, shift: float, fn):
    """sin or cos of an interval: the extremes are the end values unless the interval holds a
    crest (+1) or a trough (-1) of fn(x) = sin(x + shift)."""
    al, ah = a
    lo = np.minimum(fn(al), fn(ah))
    hi = np.maximum(fn(al), fn(ah))
    lo, hi = _out(lo, hi, LIBM_ULPS)
    # crests of sin(x + shift) at x = pi/2 - shift + 2 k pi; troughs at -pi/2 - shift + 2 k pi.
    # k is found in floating point with a margin: a crest near an end is taken as inside.
    tol = 1e-9 * (1.0 + np.maximum(np.abs(al), np.abs(ah)))
    wide = (ah - al) >= 2.0 * np.pi - tol
    for c, sgn in ((np.pi / 2 - shift, 1.0), (-np.pi / 2 - shift, -1.0)):
        k = np.ceil((al - tol - c) / (2 * np.pi))
        inside = wide | (c + 2 * np.pi * k <= ah + tol)
        if sgn > 0:
            hi = np.where(inside, 1.0, hi)
        else:
            lo = np.where(inside, -1.0, lo)
    return np.maximum(lo, -1.0), np.minimum(hi, 1.0)


def _compare(op: str, a, b):
    (al, ah), (bl, bh) = a, b
    if op == "OP_LT":
        true, false = ah < bl, al >= bh
    elif op == "OP_LE":
        true, false = ah <= bl, al > bh
    elif op == "OP_EQ":
        true, false = (al == ah) & (bl == bh) & (al == bl), (ah < bl) | (al > bh)
    else:  # OP_NE
        true, false = (ah < bl) | (al > bh), (al == ah) & (bl == bh) & (al == bl)
    if np.any(~(true | false)):
        raise NoEnclosure(f"{op[3:].lower()} is not decided on the box (a branch switches "
                          "there)")
    return true.astype(float), true.astype(float)


def _truth(a, what: str):
    al, ah = a
    nonzero = (al > 0.0) | (ah < 0.0)
    zero = (al == 0.0) & (ah == 0.0)
    if np.any(~(nonzero | zero)):
        raise NoEnclosure(f"the condition of {what} is not decided on the box")
    return nonzero


def _pow(a, b):
    al, ah = a
    bl, bh = b
    if np.all(bl == bh) and np.all(bl == np.round(bl)):   # integer exponent, a point
        n = bl
        even = np.mod(n, 2.0) == 0.0
        if np.any(n < 0):
            a = _recip(a, "a negative power")
            n = np.abs(n)
            al, ah = a
        pl, ph = al ** n, ah ** n
        cross = (al <= 0.0) & (ah >= 0.0)
        lo = np.where(even & cross, 0.0, np.minimum(pl, ph))
        hi = np.maximum(pl, ph)
        lo, hi = _out(lo, hi, LIBM_ULPS)
        return np.where(even & cross, 0.0, lo), hi
    _positive(a, "a non-integer power")
    c = np.stack([al ** bl, al ** bh, ah ** bl, ah ** bh])   # monotone in each on x > 0
    return _out(c.min(axis=0), c.max(axis=0), LIBM_ULPS)


class Program:
    """The instructions of an SX Function of one (vector) input, decoded once, to enclose it
    over many boxes (:meth:`enclose`)."""

    def __init__(self, f: ca.Function) -> None:
        if not isinstance(f, ca.Function) or f.n_in() != 1 or not f.is_a("SXFunction"):
            raise ParameterError("f", f, "a casadi SX Function of one (vector) input")
        self.n_in = f.nnz_in(0)
        self.numel = [f.numel_out(i) for i in range(f.n_out())]
        self.where = [f.sparsity_out(i).find() for i in range(f.n_out())]
        self.code = []
        for k in range(f.n_instructions()):
            op = _NAMES.get(f.instruction_id(k), str(f.instruction_id(k)))
            const = f.instruction_constant(k) if op == "OP_CONST" else None
            self.code.append((op, tuple(f.instruction_input(k)),
                              tuple(f.instruction_output(k)), const))

    def enclose(self, lo, hi) -> list[tuple[np.ndarray, np.ndarray]]:
        """See :func:`enclose`."""
        lo = np.atleast_2d(np.asarray(lo, float))
        hi = np.atleast_2d(np.asarray(hi, float))
        if lo.shape != hi.shape or lo.shape[1] != self.n_in or not (
                np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ParameterError("box", (lo.shape, hi.shape), f"finite m x {self.n_in} bounds")
        if np.any(lo > hi):
            raise ParameterError("box", "lo > hi", "lo <= hi in every coordinate")
        m = lo.shape[0]
        work: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        outs = [(np.zeros((m, n)), np.zeros((m, n))) for n in self.numel]
        for op, i, o, const in self.code:
            if op == "OP_CONST":
                c = np.full(m, const)
                work[o[0]] = (c, c)
            elif op == "OP_INPUT":
                work[o[0]] = (lo[:, i[1]].copy(), hi[:, i[1]].copy())
            elif op == "OP_OUTPUT":
                col = self.where[o[0]][o[1]]
                outs[o[0]][0][:, col], outs[o[0]][1][:, col] = work[i[0]]
            else:
                b = work[i[1]] if len(i) > 1 and op in _BINARY else None
                r = _apply(op, work[i[0]], b)
                if not (np.all(np.isfinite(r[0])) and np.all(np.isfinite(r[1]))):
                    raise NoEnclosure(f"{op[3:].lower()} gives a non-finite bound on the box")
                work[o[0]] = r
        return outs


def enclose(f: ca.Function, lo, hi) -> list[tuple[np.ndarray, np.ndarray]]:
    """Enclosures of ``f``'s outputs over the boxes [lo[k], hi[k]] (arrays m x n_in, or 1-D for
    one box). Returns one (lower, upper) pair per output, each m x numel (column-major, a
    structural zero enclosed by [0, 0]). Raises NoEnclosure (module docstring)."""
    return Program(f).enclose(lo, hi)


_BINARY = {"OP_ADD", "OP_SUB", "OP_MUL", "OP_DIV", "OP_POW", "OP_CONSTPOW", "OP_FMIN",
           "OP_FMAX", "OP_LT", "OP_LE", "OP_EQ", "OP_NE", "OP_AND", "OP_OR",
           "OP_IF_ELSE_ZERO"}


def _apply(op: str, a, b):
    if op == "OP_ASSIGN":
        return a
    if op == "OP_ADD":
        return _out(a[0] + b[0], a[1] + b[1])
    if op == "OP_SUB":
        return _out(a[0] - b[1], a[1] - b[0])
    if op == "OP_MUL":
        return _mul(a, b)
    if op == "OP_DIV":
        return _mul(a, _recip(b, "a division"))
    if op == "OP_NEG":
        return -a[1], -a[0]
    if op == "OP_TWICE":
        return 2.0 * a[0], 2.0 * a[1]   # exact
    if op == "OP_SQ":
        return _sq(a)
    if op == "OP_INV":
        return _recip(a, "an inverse")
    if op == "OP_SQRT":
        _positive(a, "sqrt")
        return _out(np.sqrt(a[0]), np.sqrt(a[1]))
    if op == "OP_EXP":
        return _out(np.exp(a[0]), np.exp(a[1]), LIBM_ULPS)
    if op == "OP_LOG":
        _positive(a, "log")
        return _out(np.log(a[0]), np.log(a[1]), LIBM_ULPS)
    if op == "OP_SIN":
        return _periodic(a, 0.0, np.sin)
    if op == "OP_COS":
        return _periodic(a, np.pi / 2, np.cos)
    if op in ("OP_POW", "OP_CONSTPOW"):
        return _pow(a, b)
    if op == "OP_FABS":
        if np.any((a[0] <= 0.0) & (a[1] >= 0.0)):
            raise NoEnclosure("fabs of an interval containing 0 (not smooth there)")
        neg = a[1] < 0.0
        return np.where(neg, -a[1], a[0]), np.where(neg, -a[0], a[1])
    if op == "OP_SIGN":
        s = np.where(_truth(a, "sign"), np.sign(a[0]), 0.0)
        if np.any((a[0] <= 0.0) & (a[1] >= 0.0)):
            raise NoEnclosure("sign of an interval containing 0 (not smooth there)")
        return s, s
    if op in ("OP_FMIN", "OP_FMAX"):
        # a if a <= b (fmin) or b <= a (fmax) on the whole box, b if not; raises if undecided
        first = (_compare("OP_LE", a, b) if op == "OP_FMIN" else _compare("OP_LE", b, a))[0] > 0
        return np.where(first, a[0], b[0]), np.where(first, a[1], b[1])
    if op in ("OP_LT", "OP_LE", "OP_EQ", "OP_NE"):
        return _compare(op, a, b)
    if op == "OP_NOT":
        t = ~_truth(a, "not")
        return t.astype(float), t.astype(float)
    if op in ("OP_AND", "OP_OR"):
        ta, tb = _truth(a, op[3:].lower()), _truth(b, op[3:].lower())
        t = (ta & tb) if op == "OP_AND" else (ta | tb)
        return t.astype(float), t.astype(float)
    if op == "OP_IF_ELSE_ZERO":
        t = _truth(a, "if_else")
        return np.where(t, b[0], 0.0), np.where(t, b[1], 0.0)
    raise NoEnclosure(f"no interval rule for the operation {op}")
