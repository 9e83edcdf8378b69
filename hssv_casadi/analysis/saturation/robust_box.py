"""The saturated loop over a box of vehicles (m, L, n, V, sigma, Cx0): a polytope of linear
parts with a proved remainder, and proved bounds on every vehicle's equilibrium and planing
onset (docs/robust.md §2). The robust certificate on it is :mod:`.robust_lmi`'s.

What the proof rests on, in order:

1. **Affine in the coefficients (from the graph, checked symbolically).** With the planing
   force removed (its force scale set to 0: in the slab it is exactly 0), the closed loop of
   the CasADi graph is ``x' = A(a) x + c(a)``, affine in x, with A and c affine in the derived
   coefficients ``a = pd[0:11]`` = (V, A_wq, B_wq, gravity). Both facts are checked on the
   graph (``casadi.depends_on`` of the Jacobians) and a loop where they fail is refused.
2. **a = F(L) g(theta) (from the model's equations, checked on the graph).** Every entry of
   An and Bn (docs/model.md §3) is one of g = (C' V n/m, V, C' V^2 n/m, C' V^2/m), C' =
   Cx0 (1 + sigma), times a function of L, and Mn depends on L alone; so A_wq, B_wq are
   F(L) g with F (9 x 4) a function of L only, and the gravity terms depend on L only. F(L)
   is identified on the graph from four vehicles of the same L; the identity is checked at
   every vertex of the box and at the box's centre (relative error <= STRUCTURE_TOL) and a
   box where it fails is refused. The g are monomials, monotone in each parameter: their
   range over the box is exact, at its corners.
3. **Interval arithmetic in L only (where the dependency is).** F(L) is enclosed on fine
   sub-cells of L by :mod:`..lpv.interval` (the graph's own enclosure, outward rounding) in the
   mean-value form ``f(c) + [f'](cell)(cell - c)``. Enclosing the entries over the whole 6-D
   box instead gives intervals 3-10x the true range even on 15,625 sub-boxes (the symbolic
   inverse of Mn cancels), and the interval matrix of the exact ranges already contains
   unstable matrices (measured: a vertex with a pole at +53.8 1/s for lqr-rate), so the
   correlations must be kept: hence the structure of 2.
4. **The polytope.** On each L cell [La, Lb], F(L) = F_lin(L) + E(L), F_lin linear in
   phi = L^-2 between F(La) and F(Lb), |E| <= the enclosed remainder. Then A(theta) for every vehicle with L in
   the cell is a convex combination of the matrices A(F(Le) g_v) (Le an end, g_v one of the
   points of :func:`g_corners`: F_lin g is bilinear in (phi, g)) plus a remainder Delta with
   |Delta| <= sum_k |D_k| (E g_max)_k entrywise (D_k = dA/da_k, constant by 1.).
5. **Equilibria.** Every vehicle's equilibrium x*(theta) = x0 - A^-1 r, r = A x0 + c (x0 the
   nominal equilibrium), is bounded with the certificate's own P (:mod:`.robust_lmi`): r is
   affine in a, so it is a convex combination of the vertices' r_v plus a remainder bounded
   entrywise, and ``||x* - x0||_P <= max ||r||_P / alpha_lin``. (A Krawczyk enclosure of the
   interval linear system was tried first: its contraction |A_c^-1| rad A was 373 on cells of
   (L, g), far from < 1; the slow z mode makes A_c^-1 large.)
6. **Planing onset.** (Rc - R) V / (L R) R over cells of (L, sigma, V) (it depends on nothing
   else, checked), the smallest lower bound.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from ...base import schema
from ...base import vectors as layout
from ...base.errors import NoEnclosure, NotStabilising, ParameterError
from ...model import closed_loop as cl_model
from ...model.coefficients import PD_INDEX, derived_size, unpack
from ...model.functions import build
from ...model.params import Params
from ..lpv.interval import Program
from .saturated_loop import SaturatedLoop

#: The parameters of the box, in this order (the Monte Carlo's, studies.monte_carlo).
BOX_PARAMETERS = ("m", "L", "n", "V", "sigma", "Cx0")
#: Derived coefficients the linear part depends on: V, A_wq (4), B_wq (4); then gravity (2).
N_COEF = 9
N_COEF_ALL = 11
#: Relative error allowed in the check a = F(L) g (both sides are the same rational function
#: evaluated two ways in double precision: rounding of a few dozen operations, ~1e-14; the
#: identification's 4x4 inverse has condition ~1e2).
STRUCTURE_TOL = 1e-9
#: L cells of the polytope, sub-cells of each for the remainder,
#: cells of the onset bound (L, sigma, V).
L_CELLS = 2
SUB_CELLS = 4096
ONSET_CELLS = (16, 16, 2)


@dataclass(frozen=True)
class ParameterBox:
    """A box of vehicles: ``lo[i] <= theta_i <= hi[i]`` for theta = BOX_PARAMETERS [SI]."""

    lo: np.ndarray
    hi: np.ndarray
    rel: float | None = None

    def __post_init__(self):
        lo = np.asarray(self.lo, float)
        hi = np.asarray(self.hi, float)
        if lo.shape != (len(BOX_PARAMETERS),) or hi.shape != lo.shape:
            raise ParameterError("box", (lo.shape, hi.shape),
                                 f"bounds for the {len(BOX_PARAMETERS)} parameters "
                                 f"{BOX_PARAMETERS}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo > 0)
                and np.all(hi >= lo)):
            bad = int(np.flatnonzero(~(np.isfinite(lo) & np.isfinite(hi) & (lo > 0)
                                       & (hi >= lo)))[0])
            raise ParameterError(f"box.{BOX_PARAMETERS[bad]}", [float(lo[bad]), float(hi[bad])],
                                 "finite bounds 0 < low <= high")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def relative(cls, params: Params, rel: float) -> "ParameterBox":
        """+-rel about the vehicle of ``params`` (rel = 0.1 for +-10 %)."""
        if isinstance(rel, bool) or not (isinstance(rel, (int, float)) and 0 <= rel < 0.5):
            raise ParameterError("rel", rel, "a fraction in [0, 0.5)")
        nom = nominal(params)
        return cls(nom * (1 - rel), nom * (1 + rel), float(rel))

    def vertices(self) -> np.ndarray:
        """The 2^6 corners (rows)."""
        return np.array([np.where(np.array(s) == 1, self.hi, self.lo)
                         for s in itertools.product((0, 1), repeat=len(BOX_PARAMETERS))])

    def centre(self) -> np.ndarray:
        """The box's centre."""
        return 0.5 * (self.lo + self.hi)

    def params_at(self, base: Params, theta) -> Params:
        """``base`` with the vehicle's parameters theta."""
        th = np.asarray(theta, float)
        veh = dataclasses.replace(base.vehicle, **{k: float(v)
                                                   for k, v in zip(BOX_PARAMETERS, th)})
        return dataclasses.replace(base, vehicle=veh)

    def as_dict(self) -> dict:
        """JSON-ready: {parameter: [low, high]} and rel."""
        return {"bounds": {k: [float(a), float(b)] for k, a, b in
                           zip(BOX_PARAMETERS, self.lo, self.hi)}, "rel": self.rel}


#: The schema of a box file (TOML): ``rel`` (the relative half-width of every parameter not
#: listed, default 0) and, per parameter, ``[low, high]`` in SI units.
BOX_FILE = schema.Table({"rel": schema.Real(0.0, 0.5, hi_open=True),
                         **{k: schema.Array(((2,),), schema.Real(0.0, lo_open=True))
                            for k in BOX_PARAMETERS}}, what="a TOML document")


def read_box_file(path, params: Params) -> ParameterBox:
    """The box of a TOML file (:data:`BOX_FILE`), about ``params``' vehicle; every value
    checked before any work, a refusal names the file, the key and the value."""
    data = schema.check(BOX_FILE, schema.load_toml(path, "box file"), path)
    rel = data.get("rel", 0.0)
    nom = nominal(params)
    lo, hi = nom * (1 - rel), nom * (1 + rel)
    for i, k in enumerate(BOX_PARAMETERS):
        if k in data:
            a, b = (float(x) for x in data[k])
            if not a <= b:
                raise schema.refuse(path, k, data[k].tolist(), "[low, high] with low <= high")
            lo[i], hi[i] = a, b
    return ParameterBox(lo, hi, rel if not any(k in data for k in BOX_PARAMETERS) else None)


def nominal(params: Params) -> np.ndarray:
    """theta of ``params``' vehicle."""
    return np.array([float(getattr(params.vehicle, k)) for k in BOX_PARAMETERS])


def g_of(theta) -> np.ndarray:
    """g(theta) = (C' V n/m, V, C' V^2 n/m, C' V^2/m), C' = Cx0 (1 + sigma); rows theta."""
    t = np.atleast_2d(np.asarray(theta, float))
    m, _, n, V, s, cx = t.T
    cp_ = cx * (1.0 + s)
    return np.stack([cp_ * V * n / m, V, cp_ * V**2 * n / m, cp_ * V**2 / m], axis=1)


def g_range(box: ParameterBox) -> tuple[np.ndarray, np.ndarray]:
    """Exact range of g over the box (monomials: extremes at corners), outward by 4 ulps."""
    gv = g_of(box.vertices())
    lo, hi = gv.min(axis=0), gv.max(axis=0)
    for _ in range(4):
        lo, hi = np.nextafter(lo, -np.inf), np.nextafter(hi, np.inf)
    return lo, hi


def g_corners(box: ParameterBox) -> np.ndarray:
    """Points whose convex hull holds g(theta) for every theta of the box.

    g is multilinear in (C', V, nu, n, mu) with C' = Cx0 (1 + sigma) (g is linear in it, and
    C' spans an interval), nu = V^2 (relaxed to its own interval, the curve (V, V^2) inside
    the rectangle) and mu = 1/m: g1 = C' V n mu, g2 = V, g3 = C' nu n mu, g4 = C' nu mu. A
    multilinear function on a box is the multilinear interpolation of its corner values,
    whose weights are >= 0 and sum to 1: so g(theta) is a convex combination of its values at
    the 32 corners (duplicates removed). Tighter than the box of g's ranges (16 corners),
    which forgets that g3 = g1 V and g4 = g3/n; with it no common certificate of the linear
    part existed for +-10 % (measured)."""
    m, _, n, V, s, cx = box.lo
    M, _, N, VV, S, CX = box.hi
    rng = {"c": (cx * (1 + s), CX * (1 + S)), "V": (V, VV), "nu": (V * V, VV * VV),
           "n": (n, N), "mu": (1.0 / M, 1.0 / m)}
    out = []
    for c, v, nu, nn, mu in itertools.product(*rng.values()):
        out.append([c * v * nn * mu, v, c * nu * nn * mu, c * nu * mu])
    return np.unique(np.array(out), axis=0)


@dataclass(frozen=True)
class RobustLoopData:
    """The loop over a box (module docstring).

    Attributes
    ----------
    loop : the nominal SaturatedLoop (its B1, B2, Kv, E, omega, rate limits serve every vehicle)
    box : the ParameterBox
    vertices : (N, n, n) the polytope's matrices (every vehicle's A is a convex combination of
        the vertices of its L cell plus a remainder)
    cell_of_vertex : (N,) the L cell of each vertex
    remainder : (cells, n, n) entrywise bound of the remainder Delta per L cell (original
        coordinates)
    u0 : (2,) angle margins about the nominal equilibrium, delta_max - |delta_eq0| [rad]
        (the equilibria's shift is subtracted by the certificate, module docstring 5.)
    y_max : min onset over the box - |w_eq0| [m/s] (likewise)
    residual_vertices : (N, n) r_v = A_v x0 + c_v, the nominal equilibrium's residual
    residual_remainder : (cells, n) entrywise bound of r's remainder per L cell
    onset_bounds : [low, high] of the planing onset over the box (proved) [m/s]
    """

    loop: SaturatedLoop
    box: ParameterBox
    vertices: np.ndarray
    cell_of_vertex: np.ndarray
    remainder: np.ndarray
    u0: np.ndarray
    y_max: float
    residual_vertices: np.ndarray
    residual_remainder: np.ndarray
    onset_bounds: np.ndarray
    L_edges: np.ndarray
    maps: tuple = ()

    def equilibria(self, thetas) -> np.ndarray:
        """Each vehicle's equilibrium x*(theta) (rows), from the graph's affine maps:
        A(a(theta)) x = -c(a(theta)) (exact up to rounding; not an enclosure)."""
        A0, D, c0, Dc, fa = self.maps
        th = np.atleast_2d(np.asarray(thetas, float))
        out = []
        for t in th:
            a = np.array(fa(t)[0]).ravel()
            A = A0 + np.einsum("k,kij->ij", a, D)
            out.append(np.linalg.solve(A, -(c0 + Dc @ a)))
        return np.array(out)

    def linear_part(self, theta) -> np.ndarray:
        """A(a(theta)) of one vehicle (the graph's affine map)."""
        A0, D, _, _, fa = self.maps
        a = np.array(fa(np.asarray(theta, float))[0]).ravel()
        return A0 + np.einsum("k,kij->ij", a, D)

    def summary(self) -> dict:
        """JSON-ready: the box, the proved bounds, the polytope's size, the remainders."""
        return {"box": self.box.as_dict(), "n_vertices": int(len(self.vertices)),
                "L_cells": self.L_edges.tolist(),
                "remainder_max_abs": [float(np.abs(r).max()) for r in self.remainder],
                "u0_rad": self.u0.tolist(), "u0_deg": np.degrees(self.u0).tolist(),
                "y_max_m_s": self.y_max,
                "onset_bounds_m_s": self.onset_bounds.tolist(),
                "vertex_max_real_pole": float(max(np.linalg.eigvals(V).real.max()
                                                  for V in self.vertices))}


@lru_cache(maxsize=4)
def _closed_loop_of_pd(order: int) -> ca.Function:
    x = ca.SX.sym("x", len(layout.cl_states(order)))
    v = ca.SX.sym("v", len(layout.CL_INPUTS))
    t = ca.SX.sym("t")
    pd = ca.SX.sym("pd", derived_size(order))
    xd, sig = cl_model.closed_loop(x, v, t, unpack(pd, order), order)
    return ca.Function("robust_cl_pd", [x, v, t, pd], [xd, sig])


def _affine_maps(loop: SaturatedLoop):
    """A(a) = A0 + sum a_k D_k, c(a) = c0 + sum a_k Dc_k on the graph, planing removed;
    checked affine (module docstring, 1.)."""
    p = loop.params
    order = p.ladrc.order
    p_ideal = dataclasses.replace(p, actuators=dataclasses.replace(p.actuators, mode="ideal"))
    pd0 = np.array(build()["hssv_derive"](p_ideal.to_vector())).ravel()
    a = ca.SX.sym("a", N_COEF_ALL)
    pd = ca.SX(ca.DM(pd0))
    pd[0:N_COEF_ALL] = a
    pd[PD_INDEX["force_scale"]] = 0.0
    ncl = len(layout.cl_states(order))
    n = loop.n
    X = ca.SX.sym("x", ncl)
    xd, _ = _closed_loop_of_pd(order)(X, ca.DM.zeros(len(layout.CL_INPUTS)), 0.0, pd)
    xd = xd[:n]
    A = ca.jacobian(xd, X[:n])
    c = ca.substitute(xd, X, ca.DM.zeros(ncl))
    if ca.depends_on(A, X) or ca.depends_on(ca.jacobian(ca.vec(A), a), a) \
            or ca.depends_on(ca.jacobian(c, a), a) \
            or (n < ncl and ca.depends_on(xd, X[n:])):
        raise NoEnclosure(f"the loop {loop.name!r} without planing is not affine in its state "
                          "and in the derived coefficients (V, A_wq, B_wq, gravity)")
    f = ca.Function("robust_affine", [a], [A, ca.jacobian(ca.vec(A), a), c,
                                           ca.jacobian(c, a)])
    A0, DA, c0, Dc = (np.array(v) for v in f(np.zeros(N_COEF_ALL)))
    D = np.stack([DA[:, k].reshape(n, n, order="F") for k in range(N_COEF_ALL)])
    return A0, D, c0.ravel(), Dc, pd0[:N_COEF_ALL]


def _theta_points(base_theta: np.ndarray) -> np.ndarray:
    """Four vehicles at the same L whose g are independent (the identification of F(L))."""
    out = []
    for k, f in ((None, 1.0), (3, 1.1), (2, 1.1), (0, 1.1)):   # nominal, V, n, m x 1.1
        t = base_theta.copy()
        if k is not None:
            t[k] *= f
        out.append(t)
    return np.array(out)


def _coef_function(params: Params) -> tuple[ca.Function, ca.Function]:
    """(theta -> a = pd[0:11]) on the graph, and (L -> the stacked a of the four
    identification vehicles at L: 4 x 11), with its L-derivative."""
    names = layout.param_names()
    idx = [names.index(k) for k in BOX_PARAMETERS]
    pv = params.to_vector()
    th = ca.SX.sym("theta", len(BOX_PARAMETERS))
    p = ca.SX(ca.DM(pv))
    for k, i in enumerate(idx):
        p[i] = th[k]
    pd = build()["hssv_derive"](p)
    fa = ca.Function("robust_coef", [th], [pd[0:N_COEF_ALL],
                                           pd[PD_INDEX["gap"]] / pd[PD_INDEX["immersion_per_w"]]])
    grav = pd[N_COEF:N_COEF_ALL]
    if ca.depends_on(grav, ca.vertcat(th[0], th[2], th[3], th[4], th[5])):
        raise NoEnclosure("the gravity terms depend on more than L")
    onset = pd[PD_INDEX["gap"]] / pd[PD_INDEX["immersion_per_w"]]
    if ca.depends_on(onset, ca.vertcat(th[0], th[2], th[5])):
        raise NoEnclosure("the planing onset depends on more than L, V, sigma")
    Ls = ca.SX.sym("L")
    pts = _theta_points(nominal(params))
    stacked = []
    for t in pts:
        tt = ca.vertcat(t[0], Ls, *t[2:])
        stacked.append(fa(tt)[0])
    s = ca.vertcat(*stacked)
    fl = ca.Function("robust_coef_L", [Ls], [s, ca.jacobian(s, Ls)])
    return fa, fl


def _F_from_stacked(a_stack: np.ndarray, Ginv: np.ndarray) -> np.ndarray:
    """F (N_COEF x 4) from the stacked a (4 vehicles x N_COEF_ALL): F = [a_j] Ginv."""
    return a_stack[:, :N_COEF].T @ Ginv


def _enclose_L(fl: ca.Function, edges_lo, edges_hi):
    """Mean-value enclosures of the stacked a over L cells: (lo, hi), each (cells, 4 x 11)."""
    prog_v = Program(ca.Function("v", [fl.sx_in(0)], [fl(fl.sx_in(0))[0]]))
    prog_d = Program(ca.Function("d", [fl.sx_in(0)], [fl(fl.sx_in(0))[1]]))
    a, b = np.asarray(edges_lo, float), np.asarray(edges_hi, float)
    c = 0.5 * (a + b)
    r = 0.5 * (b - a)
    (vl, vh), = prog_v.enclose(c[:, None], c[:, None])
    (dl, dh), = prog_d.enclose(a[:, None], b[:, None])
    s = np.maximum(np.abs(dl), np.abs(dh)) * r[:, None]
    lo = np.nextafter(vl - s, -np.inf)
    hi = np.nextafter(vh + s, np.inf)
    return lo.reshape(-1, 4, N_COEF_ALL), hi.reshape(-1, 4, N_COEF_ALL)


def _phi_t(L, La, Lb) -> float:
    """The interpolation weight of L in [La, Lb] in the variable phi = L^-2 (monotone, so an
    interval of L maps to the interval of its ends' weights). F is 5x closer to linear in
    L^-2 than in L over the +-10 % range (measured: interpolation error x g 7.1 against 33.9;
    1/L 11.2, L^-3 14.1)."""
    return (L ** -2 - La ** -2) / (Lb ** -2 - La ** -2)


def _interval_matmul_point(lo, hi, M):
    """[lo, hi] @ M for a point matrix M: (lo', hi') (mid-radius, exact in exact arithmetic;
    widened by a relative 1e-12 for its rounding)."""
    mid, rad = 0.5 * (lo + hi), 0.5 * (hi - lo)
    m2 = mid @ M
    r2 = rad @ np.abs(M) + 1e-12 * (np.abs(mid) @ np.abs(M))
    return m2 - r2, m2 + r2


#: The outer sets of g offered: the box of g's exact ranges (16 corners; the default: the
#: robust LMI on it solves in seconds) or the multilinear hull (:func:`g_corners`, 32 close
#: points, tighter, but Clarabel fails on the LMI with them: measured on +-2 % boxes).
G_HULLS = ("box", "multilinear")


def loop_over_box(loop: SaturatedLoop, box: ParameterBox, *, l_cells: int = L_CELLS,
                  sub_cells: int = SUB_CELLS, g_hull: str = "box",
                  require_stable: bool = True) -> RobustLoopData:
    """The polytope, remainders and proved bounds of ``loop``'s law flown on every vehicle
    of ``box`` (module docstring). The law (K, LESO, delta_ff, x_ref) is the loop's, fixed.

    Raises NotStabilising (a vertex of the box is not stabilised), NoEnclosure (a step of the
    proof fails: the box is too wide for it), ParameterError.
    """
    if not isinstance(box, ParameterBox):
        raise ParameterError("box", box, "a ParameterBox")
    if not isinstance(loop, SaturatedLoop):
        raise ParameterError("loop", loop, "a SaturatedLoop")
    n = loop.n
    A0, D, c0, Dc, a_nom = _affine_maps(loop)
    fa, fl = _coef_function(loop.params)
    Ginv = np.linalg.inv(g_of(_theta_points(nominal(loop.params))).T)
    # 2. the structure a = F(L) g, checked at the box's vertices and centre
    checks = np.vstack([box.vertices(), box.centre()])
    for t in checks:
        a_true = np.array(fa(t)[0]).ravel()
        a_stack = np.array(fl(t[1])[0]).reshape(4, N_COEF_ALL)
        a_struct = _F_from_stacked(a_stack, Ginv) @ g_of(t)[0]
        err = np.abs(a_struct - a_true[:N_COEF]) / (1.0 + np.abs(a_true[:N_COEF]))
        if err.max() > STRUCTURE_TOL:
            raise NoEnclosure(f"the coefficients are not F(L) g at the vehicle {t.tolist()} "
                              f"(relative error {err.max():.3g})")
    # a vehicle of the box that the law does not stabilise: refused before any enclosure
    # (``require_stable=False``: the open loop of a synthesis)
    for t in (box.vertices() if require_stable else ()):
        a = np.array(fa(t)[0]).ravel()
        re = float(np.linalg.eigvals(A0 + np.einsum("k,kij->ij", a, D)).real.max())
        if re >= 0:
            raise NotStabilising(f"the law of {loop.name or 'the loop'} does not stabilise the "
                                 f"vehicle at the box's vertex "
                                 f"{dict(zip(BOX_PARAMETERS, t.tolist()))}: a pole with real "
                                 f"part {re:.6g} 1/s")
    if g_hull not in G_HULLS:
        raise ParameterError("g_hull", g_hull, f"one of {G_HULLS}")
    glo, ghi = g_range(box)
    # a coordinate of g with a width of rounding only (a point box in those parameters) is
    # taken at its middle, its half-width added to the remainder (near-identical vertices make
    # the SDP degenerate: Clarabel fails on them)
    flat = (ghi - glo) <= 1e-9 * np.abs(ghi)
    g_half = np.where(flat, 0.5 * (ghi - glo), 0.0)
    gl2 = np.where(flat, 0.5 * (glo + ghi), glo)
    gh2 = np.where(flat, 0.5 * (glo + ghi), ghi)
    gverts = g_corners(box) if g_hull == "multilinear" else np.unique(np.array(
        [np.where(np.array(s) == 1, gh2, gl2) for s in itertools.product((0, 1), repeat=4)]),
        axis=0)
    Llo, Lhi = box.lo[1], box.hi[1]
    edges = np.linspace(Llo, Lhi, l_cells + 1) if Lhi > Llo else np.array([Llo, Lhi])
    verts, cell_of, rems = [], [], []
    for ci in range(len(edges) - 1):
        La, Lb = edges[ci], edges[ci + 1]
        ends = []
        for Le in (La, Lb):
            lo, hi = _enclose_L(fl, [Le], [Le])
            Flo, Fhi = _interval_matmul_point(lo[0, :, :N_COEF].T, hi[0, :, :N_COEF].T, Ginv)
            ends.append((Flo, Fhi))
        Fa = 0.5 * (ends[0][0] + ends[0][1])
        Fb = 0.5 * (ends[1][0] + ends[1][1])
        # remainder of the linear interpolation over sub-cells (plus the end points' radii)
        if Lb > La:
            sub = np.linspace(La, Lb, sub_cells + 1)
            lo, hi = _enclose_L(fl, sub[:-1], sub[1:])
            E = np.zeros((N_COEF, 4))
            for j in range(sub_cells):
                Flo, Fhi = _interval_matmul_point(lo[j, :, :N_COEF].T, hi[j, :, :N_COEF].T,
                                                  Ginv)
                t0, t1 = _phi_t(sub[j], La, Lb), _phi_t(sub[j + 1], La, Lb)
                i0, i1 = Fa + t0 * (Fb - Fa), Fa + t1 * (Fb - Fa)
                ilo, ihi = np.minimum(i0, i1), np.maximum(i0, i1)
                E = np.maximum(E, np.maximum(np.abs(Fhi - ilo), np.abs(ihi - Flo)))
        else:
            E = np.zeros((N_COEF, 4))
        for Flo, Fhi in ends:
            E = E + 0.5 * (Fhi - Flo)
        Fabs = np.maximum(np.abs(Fa), np.abs(Fb)) + E
        da = E @ ghi + (Fabs @ g_half if g_hull == "box" else 0.0)   # g >= 0
        rem = np.einsum("k,kij->ij", da, np.abs(D[:N_COEF]))
        rems.append(rem)
        for F in (Fa, Fb):
            for gv in gverts:
                a = np.concatenate([F @ gv, a_nom[N_COEF:]])
                verts.append(A0 + np.einsum("k,kij->ij", a, D))
                cell_of.append(ci)
    # 5. the residual of the nominal equilibrium on each vehicle: r = A x0 + c (affine in a)
    x0 = np.asarray(loop.x_eq, float)
    r_verts, r_rem = [], []
    for ci in range(len(edges) - 1):
        La, Lb = edges[ci], edges[ci + 1]
        if Lb > La:
            sub = np.linspace(La, Lb, sub_cells + 1)
            glo_, ghi_ = _enclose_L(fl, sub[:-1], sub[1:])
        else:
            glo_, ghi_ = _enclose_L(fl, [La], [La])
        grl, grh = glo_[:, 0, N_COEF:].min(axis=0), ghi_[:, 0, N_COEF:].max(axis=0)
        gm, gr = 0.5 * (grl + grh), 0.5 * (grh - grl)
        for v in np.flatnonzero(np.array(cell_of) == ci):
            r_verts.append(verts[v] @ x0 + c0 + Dc[:, N_COEF:] @ gm)
        r_rem.append(rems[ci] @ np.abs(x0) + np.abs(Dc[:, N_COEF:]) @ gr)
    names = list(loop.state_names)
    si = [names.index(s) for s in layout.INPUTS]
    wi = names.index("w")
    onset = _onset_bounds(fa, box)
    u0 = loop.params.actuators.delta_max - np.abs(x0[si])
    y_max = onset[0] - abs(x0[wi])
    if y_max <= 0:
        raise NoEnclosure(f"over the box the planing onset reaches down to {onset[0]:.4g} m/s, "
                          f"below the nominal equilibrium's |w| = {abs(x0[wi]):.4g} m/s")
    return RobustLoopData(loop=loop, box=box, vertices=np.array(verts),
                          cell_of_vertex=np.array(cell_of), remainder=np.array(rems), u0=u0,
                          y_max=float(y_max), residual_vertices=np.array(r_verts),
                          residual_remainder=np.array(r_rem), onset_bounds=onset,
                          L_edges=edges, maps=(A0, D, c0, Dc, fa))


def _onset_bounds(fa: ca.Function, box: ParameterBox) -> np.ndarray:
    """[low, high] of the planing onset over the box (module docstring, 6.)."""
    th = fa.sx_in(0)
    prog = Program(ca.Function("onset", [th], [fa(th)[1]]))
    nL, ns, nV = ONSET_CELLS
    axes = {1: nL, 4: ns, 3: nV}
    edges = {k: np.linspace(box.lo[k], box.hi[k], c + 1) for k, c in axes.items()}
    los, his = [], []
    for cell in itertools.product(*(range(axes[k]) for k in (1, 4, 3))):
        lo, hi = box.lo.copy(), box.hi.copy()
        for k, ci in zip((1, 4, 3), cell):
            lo[k], hi[k] = edges[k][ci], edges[k][ci + 1]
        los.append(lo)
        his.append(hi)
    (ol, oh), = prog.enclose(np.array(los), np.array(his))
    return np.array([float(ol.min()), float(oh.max())])


__all__ = ["BOX_PARAMETERS", "BOX_FILE", "read_box_file", "ParameterBox", "RobustLoopData", "loop_over_box", "g_of", "g_corners",
           "g_range", "nominal"]
