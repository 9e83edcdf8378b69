"""The region certified with both servo limits for every vehicle of a box at once
(docs/robust.md): §2's LMI of docs/saturation.md with one common Lyapunov function at every
vertex of the polytope of :mod:`.robust_box`, its remainder absorbed by a norm bound, the slab
below the lowest planing onset; and a synthesis of the law that maximises that region.

For every vehicle theta of the box, about its own equilibrium x*(theta),
{dx : dx^T P dx <= 1} is invariant and every trajectory of the full model with both limits
from it converges to x*(theta). The decrease condition at vertex v (scaled coordinates, W =
P^-1, Q_v the remainder's bound below):

    [ A_v W + W A_v^T + 2 alpha W + Q_v   B1 S1 + W Kv^T - Y1^T   B2 S2 + W Cr^T - Y2^T ]
    [ *                                   -2 S1                   -omega S1             ] < 0
    [ *                                   *                       -2 S2                 ]

is affine in A_v, so it holds on the convex hull; the remainder Delta (|Delta_ij| <= R_ij)
adds Delta W + W Delta^T <= sum_j t_j r_j^2 Pi + t_j^-1 (W e_j)(W e_j)^T =: Q_v (Young's
inequality column by column, r_j^2 = sum_i R_ij^2, Pi the projector on the rows with a
remainder, t_j > 0 variables; the second term by a Schur complement). Measured: a norm bound
2 ||Delta|| lambda_max(W) I is infeasible even for a +-2 % box (W is far from isotropic);
Young entry by entry (9 Schur columns instead of 4) made Clarabel fail on every box tried
(SCS then 'inaccurate' after 200 s, solutions refused by the numpy check). Planing is the slab: |w - w*| <=
(lowest onset over the box) - |w*| where Fp = 0 exactly, so psi is absent. The equilibria's
shift from the nominal one is taken off the angle margins and the slab (the one step not
proved: :func:`equilibrium_shift`). Everything is re-checked in numpy.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np

from ...base.errors import LmiInfeasible, LmiSolverFailure, NotStabilising, ParameterError
from ...model.params import Ladrc, Params
from . import saturation_lmi as sat
from .robust_box import ParameterBox, RobustLoopData, loop_over_box
from .saturated_loop import SaturatedLoop, saturated_loop
from .saturation_synthesis import synthesize

#: Strictness margin of the robust LMIs (scaled coordinates), as saturation_lmi's.
LMI_MARGIN = sat.LMI_MARGIN


@dataclass(frozen=True)
class RobustCertificate:
    """{x : (x - x*(theta))^T P (x - x*(theta)) <= 1} certified for every vehicle theta of the
    box (module docstring).

    Attributes
    ----------
    state_names, x_eq_nominal, P : the ellipsoid (about each vehicle's own equilibrium)
    alpha : decay-rate floor of the region [1/s]
    alpha_linear : proved decay rate of the linear part over the box [1/s]
    equilibrium_bound : the bound of the equilibria's shift used and how it was obtained
    u0_effective, y_effective : the margins the inclusions were checked against
    level, residuals, status, solver, solve_time_s, objective, objective_value : as
        SaturationCertificate's
    box : the box's summary; G1, G2, T1, T2 : the multipliers
    """

    state_names: tuple
    x_eq_nominal: np.ndarray
    P: np.ndarray
    G1: np.ndarray
    G2: np.ndarray
    T1: np.ndarray
    T2: np.ndarray
    alpha: float
    alpha_linear: float
    equilibrium_bound: dict
    u0_effective: np.ndarray
    y_effective: float
    level: float
    residuals: dict
    status: str
    solver: str
    solve_time_s: float
    objective: str
    objective_value: float
    box: dict
    name: str = ""
    directions: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        """The number of the loop's states."""
        return self.P.shape[0]

    def intercepts(self) -> dict:
        """Half-width along each state axis through the equilibrium: 1/sqrt(P_ii)."""
        return {s: float(1.0 / math.sqrt(self.P[i, i])) for i, s in enumerate(self.state_names)}

    def sample(self, n: int, rng, centre, *, boundary: bool = False,
               scale: float = 1.0) -> np.ndarray:
        """n states uniformly inside (or on ``scale`` x the boundary of) the ellipsoid about
        ``centre`` (a vehicle's own equilibrium)."""
        d = self.n
        u = rng.standard_normal((n, d))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        r = np.ones(n) if boundary else rng.random(n) ** (1.0 / d)
        L = np.linalg.cholesky(self.P)
        dx = np.linalg.solve(L.T, (u * (scale * r)[:, None]).T).T
        return np.asarray(centre, float) + dx

    def as_dict(self) -> dict:
        """JSON-ready: P, intercepts (SI and degrees), margins, decay rates, solver, box."""
        return {"name": self.name, "state_names": list(self.state_names),
                "x_eq_nominal": self.x_eq_nominal.tolist(), "P": self.P.tolist(),
                "intercepts": self.intercepts(),
                "intercepts_display": sat.display_intercepts(self.intercepts()),
                "alpha": self.alpha, "alpha_linear": self.alpha_linear,
                "equilibrium_bound": self.equilibrium_bound, "u0_effective_deg": np.degrees(self.u0_effective).tolist(),
                "y_effective_m_s": self.y_effective, "level": self.level,
                "residuals": self.residuals, "status": self.status, "solver": self.solver,
                "solve_time_s": self.solve_time_s, "objective": self.objective,
                "objective_value": self.objective_value, "box": self.box,
                "directions": self.directions,
                "G1": self.G1.tolist(), "G2": self.G2.tolist(),
                "T1": np.diag(self.T1).tolist(), "T2": np.diag(self.T2).tolist()}


#: Remainder entries below this fraction of the largest are rounded up to it (a larger bound
#: is sound; it keeps the LMI's scale range moderate).
REMAINDER_FLOOR = 1e-3


def remainder_entries(data: RobustLoopData) -> list:
    """Per L cell, the remainder's entries in scaled coordinates: (rows i, columns j, R_ij)."""
    D = sat.state_scales(data.loop.state_names)
    out = []
    for R in data.remainder:
        Rs = (1.0 / D)[:, None] * R * D[None, :]
        ij = np.argwhere(Rs > 0)
        r = Rs[Rs > 0]
        r = np.maximum(r, REMAINDER_FLOOR * r.max()) if r.size else r
        out.append((ij[:, 0], ij[:, 1], r))
    return out


def remainder_columns(data: RobustLoopData) -> list:
    """Per L cell, in scaled coordinates: (columns j with a remainder, r_j^2 = sum_i R_ij^2,
    the projector on the rows that have one)."""
    D = sat.state_scales(data.loop.state_names)
    out = []
    for R in data.remainder:
        Rs = (1.0 / D)[:, None] * R * D[None, :]
        cols = np.flatnonzero(np.any(Rs > 0, axis=0))
        rows = np.flatnonzero(np.any(Rs > 0, axis=1))
        Pi = np.zeros((len(D), len(D)))
        Pi[rows, rows] = 1.0
        out.append((cols, np.sum(Rs[:, cols] ** 2, axis=0), Pi))
    return out


def _young_columns(W, t, rem):
    """Delta W + W Delta^T <= sum_j t_j r_j^2 Pi + t_j^-1 (W e_j)(W e_j)^T for every
    |Delta| <= R (Young's inequality column by column, Cauchy-Schwarz over the rows):
    (the linear part, the Schur columns W e_j)."""
    cols, r2, Pi = rem
    if isinstance(t, np.ndarray):
        lin = float(np.sum(t * r2)) * Pi
    else:
        lin = cp.sum(cp.multiply(t, r2)) * Pi
    return lin, W[:, cols]


def _scaled(data: RobustLoopData):
    """Scaled loop, scaled vertices, the remainder's columns per L cell."""
    sl = sat.scaled_loop(data.loop)
    D = sl.D
    Di = 1.0 / D
    As = [Di[:, None] * V * D[None, :] for V in data.vertices]
    return sl, As, remainder_columns(data)


def _young(X, tau, ent, n, side: str):
    """The bound of Delta X + X Delta^T (side "W": Delta W + W Delta^T; side "P": with
    X = P, P Delta + Delta^T P) over |Delta_ij| <= R_ij, entry by entry (Young's inequality):
    W side: sum R_ij (tau_ij e_i e_i^T + tau_ij^-1 (W e_j)(W e_j)^T); P side:
    sum R_ij (tau_ij e_j e_j^T + tau_ij^-1 (P e_i)(P e_i)^T). With t_ij = tau_ij / R_ij as the
    variable (conditioning: R_ij spans 1e-9 .. 10): the linear part sum R_ij^2 t_ij e e^T, the
    Schur block -diag(t). Returns (the linear part, the Schur columns, their count)."""
    rows, cols, r = ent
    k = len(r)
    lin_idx = rows if side == "W" else cols
    sch_idx = cols if side == "W" else rows
    E = np.zeros((k, n))
    E[np.arange(k), lin_idx] = 1.0
    if isinstance(tau, np.ndarray):
        lin = (E.T * (tau * r ** 2)) @ E
    else:
        lin = E.T @ cp.diag(cp.multiply(tau, r ** 2)) @ E
    return lin, X[:, sch_idx], k


def _problem(data: RobustLoopData, *, alpha, u0, y_max, objective, directions, margin,
             synthesis=False, pole_radius=None, alpha_linear=None):
    loop = data.loop
    sl, As, rems = _scaled(data)
    D, Di = sl.D, 1.0 / sl.D
    n, nu = loop.n, len(loop.omega)
    om = loop.omega
    W = cp.Variable((n, n), symmetric=True)
    s1, s2 = cp.Variable(nu, pos=True), cp.Variable(nu, pos=True)
    Y1, Y2 = cp.Variable((nu, n)), cp.Variable((nu, n))
    S1, S2 = cp.diag(s1), cp.diag(s2)
    YK = cp.Variable((nu, n)) if synthesis else None
    WKt = YK.T if synthesis else W @ sl.Kv.T
    WCrt = (WKt - W @ sl.E.T) @ np.diag(om)
    o1 = sl.B1 @ S1 + WKt - Y1.T
    o2 = sl.B2 @ S2 + WCrt - Y2.T
    cons = [W >> margin * np.eye(n)]
    taus = []
    for v, Av in enumerate(As):
        AW = Av @ W + (sl.B_cmd @ YK if synthesis else 0)
        ent = rems[int(data.cell_of_vertex[v])]
        k = len(ent[0])
        tau = cp.Variable(max(k, 1), pos=True)
        taus.append(tau)
        top = AW + AW.T + 2 * alpha * W
        if k:
            lin, Wc = _young_columns(W, tau[:k], ent)
            top = top + lin
            blk = -cp.diag(tau[:k])
            M = cp.bmat([[top, o1, o2, Wc],
                         [o1.T, -2 * S1, -np.diag(om) @ S1, np.zeros((nu, k))],
                         [o2.T, (-np.diag(om) @ S1).T, -2 * S2, np.zeros((nu, k))],
                         [Wc.T, np.zeros((k, nu)), np.zeros((k, nu)), blk]])
        else:
            M = cp.bmat([[top, o1, o2], [o1.T, -2 * S1, -np.diag(om) @ S1],
                         [o2.T, (-np.diag(om) @ S1).T, -2 * S2]])
        cons.append((M + M.T) / 2 << -margin * np.eye(M.shape[0]))
        if alpha_linear is not None and alpha_linear > alpha:
            tl = cp.Variable(max(k, 1), pos=True)
            top2 = AW + AW.T + 2 * alpha_linear * W
            if k:
                lin2, Wc2 = _young_columns(W, tl[:k], ent)
                ML = cp.bmat([[top2 + lin2, Wc2],
                              [Wc2.T, -cp.diag(tl[:k])]])
            else:
                ML = top2
            cons.append((ML + ML.T) / 2 << -margin * np.eye(ML.shape[0]))
        if synthesis and pole_radius is not None:
            cons.append(cp.bmat([[-pole_radius * W, AW], [AW.T, -pole_radius * W]]) << 0)
    for i in range(nu):
        cons.append(cp.bmat([[W, Y1[i:i + 1, :].T], [Y1[i:i + 1, :], np.array([[u0[i] ** 2]])]])
                    >> 0)
        cons.append(cp.bmat([[W, Y2[i:i + 1, :].T],
                             [Y2[i:i + 1, :], np.array([[loop.rate_max[i] ** 2]])]]) >> 0)
    cons.append(sl.C @ W @ sl.C.T <= y_max ** 2)
    eta = None
    dirs = {}
    if objective == "logdet":
        obj = cp.Maximize(cp.log_det(W))
    else:
        dirs, vecs = sat.direction_vectors(loop, directions, objective)
        eta = cp.Variable(pos=True)
        for e in vecs:
            es = (Di * e).reshape(-1, 1)
            cons.append(cp.bmat([[np.eye(1), eta * es.T], [eta * es, W]]) >> 0)
        obj = cp.Maximize(eta + sat.LOGDET_REGULARISATION * cp.log_det(W) / n)
    prob = cp.Problem(obj, cons)

    def extract():
        vals = [W.value, s1.value, s2.value, Y1.value, Y2.value]
        if synthesis:
            vals.append(YK.value)
        if any(v is None or not np.all(np.isfinite(v)) for v in vals):
            raise LmiSolverFailure("the SDP solver returned no finite solution")
        Ws = (W.value + W.value.T) / 2
        out = {"Ws": Ws, "s1": s1.value, "s2": s2.value, "Y1": Y1.value, "Y2": Y2.value,
               "eta": None if eta is None else float(eta.value),
               "tau": [np.asarray(t.value, float) for t in taus]}
        if synthesis:
            out["K"] = (YK.value * D[None, :]) @ np.linalg.inv(D[:, None] * Ws * D[None, :])
        return out
    return prob, extract, dirs


def _check(data: RobustLoopData, sol, alpha: float) -> dict:
    """Numpy re-check of the W-form at every vertex with the remainder bound computed from
    the solution's own largest eigenvalue of W; the proved linear decay rate alpha_linear."""
    loop = data.loop
    sl, As, rems = _scaled(data)
    Ws = sol["Ws"]
    n, nu = loop.n, len(loop.omega)
    om = loop.omega
    lam = np.linalg.eigvalsh(Ws)
    if not lam.min() > 0:
        raise LmiSolverFailure(f"the solver's W is not positive definite ({lam.min():.3g})")
    if not (np.all(sol["s1"] > 0) and np.all(sol["s2"] > 0)):
        raise LmiSolverFailure("the solver's multipliers are not positive")
    S1, S2 = np.diag(sol["s1"]), np.diag(sol["s2"])
    WKt = Ws @ sl.Kv.T
    WCrt = (WKt - Ws @ sl.E.T) @ np.diag(om)
    o1 = sl.B1 @ S1 + WKt - sol["Y1"].T
    o2 = sl.B2 @ S2 + WCrt - sol["Y2"].T
    Wih = np.linalg.inv(np.linalg.cholesky(Ws))     # L^-1, W = L L^T
    worst, a_lin = -np.inf, np.inf
    for v, Av in enumerate(As):
        ent = rems[int(data.cell_of_vertex[v])]
        k = len(ent[0])
        tau = np.atleast_1d(np.asarray(sol["tau"][v], float))[:k]
        if not np.all(tau > 0):
            raise LmiSolverFailure("the solver's remainder multipliers are not positive")
        AW = Av @ Ws
        bound = np.zeros((n, n))
        if k:   # the bound the solver's Schur form stands for, built in numpy
            lin, Wc = _young_columns(Ws, tau, ent)
            bound = lin + (Wc / tau) @ Wc.T
        top = AW + AW.T + 2 * alpha * Ws + bound
        M = np.block([[top, o1, o2], [o1.T, -2 * S1, -np.diag(om) @ S1],
                      [o2.T, (-np.diag(om) @ S1).T, -2 * S2]])
        worst = max(worst, sat.max_scaled_eig((M + M.T) / 2))
        N = AW + AW.T + bound
        a_lin = min(a_lin, -0.5 * float(np.linalg.eigvalsh(Wih @ N @ Wih.T).max()))
    if not worst < 0:
        raise LmiSolverFailure(f"the robust decrease LMI is not negative definite at every "
                               f"vertex (max scaled eigenvalue {worst:.3g})")
    if not a_lin > 0:
        raise LmiSolverFailure(f"the linear part's decay over the box is not proved "
                               f"({a_lin:.3g})")
    return {"decrease_max_eig_scaled": worst, "alpha_linear": a_lin, "n_vertices": len(As)}


def _finish(data, sol, res, alpha, status, solver, dt, objective, dirs, name, u0_eff, y_eff,
            shift) -> RobustCertificate:
    loop = data.loop
    D = sat.state_scales(loop.state_names)
    Ps = np.linalg.inv(sol["Ws"])
    Ps = (Ps + Ps.T) / 2
    P = Ps / D[:, None] / D[None, :]
    G1 = (sol["Y1"] * D[None, :]) @ P
    G2 = (sol["Y2"] * D[None, :]) @ P
    T1, T2 = np.diag(1.0 / sol["s1"]), np.diag(1.0 / sol["s2"])
    Pi = np.linalg.inv(P)
    wi = list(loop.state_names).index("w")
    ang = np.array([G1[i] @ Pi @ G1[i] for i in range(G1.shape[0])]) / u0_eff ** 2
    rate = np.array([G2[i] @ Pi @ G2[i] for i in range(G2.shape[0])]) / loop.rate_max ** 2
    wv = float(Pi[wi, wi]) / y_eff ** 2
    level = min(1.0, 1.0 / max(float(ang.max()), float(rate.max()), wv))
    res = dict(res, angle_inclusion_use=ang.tolist(), rate_inclusion_use=rate.tolist(),
               w_inclusion_use=wv, level=level)
    return RobustCertificate(
        state_names=loop.state_names, x_eq_nominal=np.array(loop.x_eq), P=P / level, G1=G1,
        G2=G2, T1=T1, T2=T2, alpha=alpha, alpha_linear=res["alpha_linear"],
        equilibrium_bound=shift, u0_effective=np.asarray(u0_eff, float),
        y_effective=float(y_eff), level=level, residuals=res,
        status=status, solver=solver, solve_time_s=dt, objective=objective,
        objective_value=(float(-np.linalg.slogdet(P / level)[1]) if sol["eta"] is None
                         else sol["eta"] * math.sqrt(level)),
        box=data.summary(), name=name, directions=dict(dirs))


#: Decay rates tried by the equilibrium-shift bound, as fractions of the slowest vertex's
#: stability margin (the bound is ~ 1/alpha, a larger alpha constrains P more).
SHIFT_ALPHA_FRACTIONS = (0.2, 0.45, 0.7)
#: Outputs whose shift is bounded: the servo angles and w.
SHIFT_STATES = ("delta_c", "delta_f", "w")


def equilibrium_shift_proved(data: RobustLoopData, solver: str | None = None) -> dict:
    """Proved bounds on |x*(theta) - x0| for the servo angles and w over the box (x0 the
    nominal equilibrium, x* = x0 + s with A s = -r, r = A x0 + c).

    For any P > 0 with A^T P + P A <= -2 alpha P for every A of the set, 0 = 2 s^T P (A s + r)
    <= -2 alpha ||s||_P^2 + 2 ||s||_P ||r||_P, so ||s||_P <= ||r||_P / alpha and
    |e_k^T s| <= sqrt(e_k^T P^-1 e_k) ||r||_P / alpha. r is affine in a: a convex combination
    of the vertices' r_v plus a remainder |y| <= b (robust_box), ||r||_P <= max ||r_v||_P +
    sqrt(b^T |P| b). P is chosen by an SDP (scaled coordinates): the decay at every vertex,
    the remainder of A by Young's inequality entry by entry (:func:`_young`), P >= I, least
    trace (a bound minimising the product directly was numerically fragile: Clarabel
    failed, SCS 'inaccurate' after 80 s); for a few alpha, the smallest bounds kept. The bounds are evaluated in
    numpy from the solution (alpha re-derived there), never taken from the solver."""
    loop = data.loop
    n = loop.n
    D = sat.state_scales(loop.state_names)
    Di = 1.0 / D
    names = list(loop.state_names)
    ks = [names.index(k) for k in SHIFT_STATES]
    As = [Di[:, None] * V * D[None, :] for V in data.vertices]
    rr = remainder_entries(data)
    rv = [Di * r for r in data.residual_vertices]
    margin0 = min(-float(np.linalg.eigvals(V).real.max()) for V in data.vertices)
    weights = np.concatenate([1.0 / data.u0 ** 2, [1.0 / data.y_max ** 2]])
    best = None
    for frac in SHIFT_ALPHA_FRACTIONS:
        alpha = frac * margin0
        P = cp.Variable((n, n), symmetric=True)
        cons = [P >> np.eye(n)]
        taus = []
        for v, Av in enumerate(As):
            ent = rr[int(data.cell_of_vertex[v])]
            k = len(ent[2])
            tau = cp.Variable(max(k, 1), pos=True)
            taus.append(tau)
            top = P @ Av + Av.T @ P + 2 * alpha * P
            if k:
                lin, Pe, _ = _young(P, tau[:k], ent, n, "P")
                M = cp.bmat([[top + lin, Pe],
                             [Pe.T, -cp.diag(tau[:k])]])
            else:
                M = top
            cons.append((M + M.T) / 2 << -LMI_MARGIN * np.eye(M.shape[0]))
        prob = cp.Problem(cp.Minimize(cp.trace(P)), cons)
        try:
            s, status, _ = sat.solve_problem(prob, solver)
        except LmiSolverFailure:
            continue
        if status.startswith("infeasible") or P.value is None:
            continue
        Pv = (P.value + P.value.T) / 2
        if not np.linalg.eigvalsh(Pv).min() > 0:
            continue
        # numpy: the decay rate the solution proves, then the bounds
        Lc = np.linalg.cholesky(Pv)
        Li = np.linalg.inv(Lc)
        a_chk = np.inf
        for v, Av in enumerate(As):
            ent = rr[int(data.cell_of_vertex[v])]
            k = len(ent[2])
            tau = np.asarray(taus[v].value, float)[:k]
            if k and not np.all(tau > 0):
                a_chk = -np.inf
                break
            N = Pv @ Av + Av.T @ Pv
            if k:
                lin, Pe, _ = _young(Pv, tau, ent, n, "P")
                N = N + lin + (Pe / tau) @ Pe.T
            a_chk = min(a_chk, -0.5 * float(np.linalg.eigvalsh(Li @ N @ Li.T).max()))
        if not a_chk > 0:
            continue
        Pi = np.linalg.inv(Pv)
        rmax = 0.0
        for ci in range(len(data.remainder)):
            vs = np.flatnonzero(data.cell_of_vertex == ci)
            b = Di * data.residual_remainder[ci]
            rmax = max(rmax, max(math.sqrt(max(float(rv[v] @ Pv @ rv[v]), 0.0)) for v in vs)
                       + math.sqrt(float(b @ np.abs(Pv) @ b)))
        bounds = {name: float(D[kk] * math.sqrt(Pi[kk, kk]) * rmax / a_chk)
                  for name, kk in zip(SHIFT_STATES, ks)}
        score = sum(w * bounds[k] ** 2 for w, k in zip(weights, SHIFT_STATES))
        if best is None or score < best[0]:
            best = (score, {"bounds": bounds, "alpha": a_chk, "alpha_target": alpha,
                            "residual_P_max": rmax})
    if best is None:
        raise LmiInfeasible(f"no bound on the equilibria of {loop.name or 'the loop'} over the "
                            f"box (no common decay certificate of the linear part)")
    return best[1]


#: The sampled equilibrium shift: the box's vertices and this many seeded interior vehicles,
#: times this safety factor (docs/robust.md §4: the one step not proved).
SHIFT_SAMPLES = 64
SHIFT_SAFETY = 1.5


def equilibrium_shift(data: RobustLoopData, seed: int = 0) -> dict:
    """The largest |x*(theta) - x0| of the servo angles and w over the box's 64 vertices and
    SHIFT_SAMPLES seeded interior vehicles, times SHIFT_SAFETY. **Not a proof** (the proved
    bound, :func:`equilibrium_shift_proved`, is 10^3 - 10^4 times the true shift at +-10 %:
    measured 26.8 rad against 0.0034 rad for lqr-rate's delta_c); the certificate says so
    (``equilibrium_bound``) and the simulation check flies the vertices."""
    box = data.box
    rng = np.random.default_rng(seed)
    th = np.vstack([box.vertices(), box.lo + (box.hi - box.lo) * rng.random(
        (SHIFT_SAMPLES, len(box.lo)))])
    xs = data.equilibria(th)
    names = list(data.loop.state_names)
    x0 = np.asarray(data.loop.x_eq, float)
    bounds = {k: float(SHIFT_SAFETY * np.max(np.abs(xs[:, names.index(k)]
                                                     - x0[names.index(k)])))
              for k in SHIFT_STATES}
    return {"bounds": bounds, "method": f"sampled: {len(box.vertices())} vertices + "
            f"{SHIFT_SAMPLES} seeded interior vehicles (seed {seed}), x{SHIFT_SAFETY:g}; "
            "not proved"}


def check_vertices_stable(data: RobustLoopData, alpha: float = 0.0) -> None:
    """Refuse at once (NotStabilising) a box with a polytope vertex whose linear part has a
    pole with real part >= -alpha: no common quadratic certificate can exist then."""
    worst = max(float(np.linalg.eigvals(V).real.max()) for V in data.vertices)
    if worst >= -alpha:
        raise NotStabilising(f"the linear part of {data.loop.name or 'the loop'} has a pole "
                             f"with real part {worst:.6g} 1/s at a vertex of the vehicles' "
                             f"polytope (box {data.box.as_dict()['bounds']}): no common "
                             f"certificate")


def robust_certify(loop: SaturatedLoop, box: ParameterBox, *, objective: str = "logdet",
                   directions=None, alpha: float = 0.0, solver: str | None = None,
                   data: RobustLoopData | None = None) -> RobustCertificate:
    """The largest ellipsoid certified for every vehicle of ``box`` flying ``loop``'s law.

    Parameters
    ----------
    loop : SaturatedLoop
        The nominal loop (its law is flown unchanged on every vehicle).
    box : ParameterBox
        The vehicles (m, L, n, V, sigma, Cx0).
    objective : {"logdet", "axes", "box"}, optional
        As :func:`saturation_lmi.certify`.
    directions : dict, optional
        As :func:`saturation_lmi.certify`.
    alpha : float, optional
        Decay-rate floor on the region [1/s].
    solver : str, optional
        "CLARABEL" or "SCS".
    data : RobustLoopData, optional
        :func:`robust_box.loop_over_box` of (loop, box), if already computed.

    Returns
    -------
    RobustCertificate
        The ellipsoid, numpy-checked, with the proved margins.

    Raises
    ------
    NotStabilising
        A polytope vertex is not stable (with margin alpha).
    LmiInfeasible
        No common ellipsoid, or the equilibria move beyond the margins.
    LmiSolverFailure
        The solver failed or its solution failed the numpy check.
    NoEnclosure
        A step of the proof over the box failed.
    """
    if objective not in sat.OBJECTIVES:
        raise ParameterError("objective", objective, f"one of {sat.OBJECTIVES}")
    alpha = float(alpha)
    if not (math.isfinite(alpha) and alpha >= 0):
        raise ParameterError("alpha", alpha, "a decay rate >= 0 [1/s]")
    data = data if data is not None else loop_over_box(loop, box)
    check_vertices_stable(data, alpha)
    shift = equilibrium_shift(data)
    b = shift["bounds"]
    u0 = data.u0 - np.array([b["delta_c"], b["delta_f"]])
    ym = data.y_max - b["w"]
    if np.any(u0 <= 0) or ym <= 0:
        raise LmiInfeasible(f"no robust region for {loop.name or 'the loop'}: the vehicles' "
                            f"equilibria move by more than the margins (angle margins left "
                            f"{np.degrees(u0).tolist()} deg, slab {ym:.4g} m/s)")
    margin, err, total = LMI_MARGIN, None, 0.0
    for _ in range(sat.MARGIN_RETRIES):
        prob, extract, dirs = _problem(data, alpha=alpha, u0=u0, y_max=ym, objective=objective,
                                       directions=directions, margin=margin)
        s, status, dt = sat.solve_problem(prob, solver)
        total += dt
        if status.startswith("infeasible"):
            raise LmiInfeasible(f"no ellipsoid certified for every vehicle of the box for "
                                f"{loop.name or 'the loop'} ({s}: {status})")
        try:
            sol = extract()
            res = _check(data, sol, alpha)
            return _finish(data, sol, res, alpha, status, s, total, objective, dirs, loop.name,
                           u0, ym, shift)
        except LmiSolverFailure as exc:
            err = exc
            margin *= 100.0
    raise err


@dataclass(frozen=True)
class RobustSynthesis:
    """A law synthesised for the robust region and its robust certificate (the analysis LMI
    on the synthesised loop, :func:`robust_certify`)."""

    K: np.ndarray
    delta_ff: np.ndarray
    x_ref: np.ndarray
    certificate: RobustCertificate
    loop: SaturatedLoop
    alpha: float

    def params(self, base: Params | None = None) -> Params:
        """``base`` with this law (LADRC off)."""
        base = base or Params()
        return dataclasses.replace(base, K=self.K, ladrc=Ladrc(), delta_ff=tuple(self.delta_ff),
                                   x_ref=tuple(self.x_ref))

    def as_dict(self) -> dict:
        """JSON-ready: the law and its certificate."""
        return {"K": self.K.tolist(), "delta_ff": self.delta_ff.tolist(),
                "x_ref": self.x_ref.tolist(), "alpha": self.alpha,
                "certificate": self.certificate.as_dict()}


def robust_synthesize(base: Params | None = None, rel: float = 0.10, *, box=None,
                      alpha: float = 2.0, objective: str = "box", directions=None,
                      pole_radius: float = 1500.0, solver: str | None = None,
                      margins_from: SaturatedLoop | None = None) -> RobustSynthesis:
    """K on [x; delta] maximising the region certified for every vehicle of the box, with
    the linear part decaying at ``alpha`` over the box (the region at 0: the relaxed reading
    of docs/saturation.md §3). The angle margins and slab of the synthesis LMI are those of
    ``margins_from`` (default: the shipped sat-lmi law's), since the equilibria depend on the
    law; the synthesised law is then certified by :func:`robust_certify`, which alone decides.
    """
    base = base or Params()
    open_loop = dataclasses.replace(base, K=np.zeros((2, 6)), ladrc=Ladrc())
    loop0 = saturated_loop(open_loop, name="open loop (robust synthesis)")
    box = box if box is not None else ParameterBox.relative(base, rel)
    data0 = loop_over_box(loop0, box, require_stable=False)
    ref = margins_from
    if ref is None:
        r = synthesize(base, alpha=2.0, objective="box")
        ref = r.loop
    dref = loop_over_box(ref, box)
    prob, extract, dirs = _problem(data0, alpha=0.0, u0=dref.u0 * 0.9, y_max=dref.y_max * 0.9,
                                   objective=objective, directions=directions,
                                   margin=LMI_MARGIN, synthesis=True, pole_radius=pole_radius,
                                   alpha_linear=alpha)
    s, status, dt = sat.solve_problem(prob, solver)
    if status.startswith("infeasible"):
        raise LmiInfeasible(f"no state feedback certifies a region for every vehicle of the box "
                            f"({s}: {status})")
    K = np.asarray(extract()["K"], float)
    p = dataclasses.replace(base, K=K, ladrc=Ladrc())
    loop = saturated_loop(p, name="robust synthesis")
    cert = robust_certify(loop, box, objective=objective, directions=directions, alpha=0.0,
                          solver=solver)
    return RobustSynthesis(K=K, delta_ff=np.array(loop0.params.delta_ff),
                           x_ref=np.array(loop0.params.x_ref), certificate=cert, loop=loop,
                           alpha=float(alpha))


__all__ = ["RobustCertificate", "RobustSynthesis", "robust_certify", "robust_synthesize",
           "check_vertices_stable", "ParameterBox"]
