"""The robust MPC over a box of vehicles (docs/mpc.md, "Robust MPC").

- **Tightened transom bound** (``MpcOptions(robust="tighten")``): the soft bound on ``|w|``
  is a margin times the *certified* lower bound of the planing onset over the box
  (:func:`certified_onset`, interval arithmetic on the onset's graph:
  :mod:`hssv_casadi.analysis.lpv.onset_bound`), not a fraction of the nominal onset.
- **Multi-stage (scenario-tree) real-time iteration** (``robust="multistage"``,
  :class:`MultistageRtiSolver`): one QP holding S copies of the OCP, one a scenario vehicle
  (:func:`default_scenarios`: the nominal one and vertices of the box), each linearised
  with its own exact stage Jacobians, coupled by non-anticipativity of the first input
  (``v_0`` equal in every scenario: the command flown must not depend on which vehicle it
  is). Robust horizon 1: the later inputs of each scenario are free (they may react to the
  vehicle revealed). The cost is the scenarios' mean; every scenario has the tightened
  bound. Each scenario's disturbance estimate is its own prediction error's (as the nominal
  MPC's, :meth:`hssv_casadi.control.mpc.mpc_loop.Controller.estimate`), so each copy is
  offset-free for the vehicle it models.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import casadi as ca
import numpy as np
import scipy.sparse

from ...analysis.lpv.onset_bound import BOX_PARAMETERS, OnsetBound, onset_bound
from ...base.errors import ParameterError
from ...model.params import Vehicle
from . import mpc_ocp as O
from .mpc_ocp import N_THETA_CONST, NU, NV, NX, OcpData, stage_jacobian_function
from .mpc_solvers import RtiSolver, Solve, constraint_matrix, row_bounds


def _finite(a) -> bool:
    return bool(np.all(np.isfinite(a)))


def _error_status(exc: Exception) -> str:
    """A failed solve's status from an exception CasADi raised (its last line), as the
    nominal RTI's."""
    text = str(exc).strip().splitlines()
    return "error: " + (text[-1][:200] if text else type(exc).__name__)


@functools.lru_cache(maxsize=32)
def certified_onset(vehicle: Vehicle, rel: float = 0.10) -> OnsetBound:
    """The planing onset's proved bounds over the box ``+-rel`` of (m, L, n, V, sigma, Cx0)
    around ``vehicle`` (cached: the vehicle is frozen)."""
    return onset_bound(vehicle, rel)


def default_scenarios(vehicle: Vehicle, rel: float = 0.10) -> tuple[Vehicle, ...]:
    """The scenario vehicles of the multi-stage MPC: the nominal one first, then the four
    vertices at the corner of the smallest onset (L, V, sigma at the ends the onset's proved
    monotonicity names: :func:`certified_onset`) with (n, Cx0) both low or both high (the
    least and the most control authority: the cavitator's force is ~ Cx0, the fin's ~ n Cx0)
    and m low or high (the lightest and the heaviest body). The onset corner is where the
    transom bound is tight and where the nominal model predicts the worst; the 64 vertices
    of the box would make the QP 13 times larger (docs/mpc.md)."""
    b = certified_onset(vehicle, rel)
    corner = b.vehicle(vehicle, "min")
    out = [vehicle]
    for auth in (1.0 - rel, 1.0 + rel):
        for m in (1.0 - rel, 1.0 + rel):
            out.append(dataclasses.replace(corner, m=vehicle.m * m, n=vehicle.n * auth,
                                           Cx0=vehicle.Cx0 * auth))
    return tuple(out)


def _stage_rows(ocp: OcpData, Am, Bm, dm, x_t):
    """The linearised constraint rows of one scenario's QP (gap rows then path rows a stage,
    as :class:`RtiSolver` assembles them: :func:`constraint_matrix`, :func:`row_bounds`):
    (A (sparse MX), lba, uba)."""
    shift_g = ca.mtimes(ca.DM(ocp.path_map), x_t)
    d_pool = ca.vertcat(ca.vec(dm), ca.DM(ocp.lbg0) + shift_g, ca.DM(ocp.ubg0) + shift_g)
    lba, uba = row_bounds(ocp, d_pool)
    return constraint_matrix(ocp, Am, Bm), lba, uba


class MultistageRtiSolver(RtiSolver):
    """The scenario-tree real-time iteration: one Gauss-Newton SQP step a period on the QP of
    S scenario copies of the OCP (one a vehicle; scenario 0 the nominal prediction model)
    with non-anticipativity of the first input. The plan is the S scenario plans stacked
    (scenario 0 first, so the command is the first decision of the plan as for
    :class:`RtiSolver`); the step is one CasADi Function of MX nodes, as the nominal one's.
    ``x1_pred`` of a solve is scenario 0's; the others' are kept for their own disturbance
    estimates.
    """

    def __init__(self, ocps: list[OcpData], *, qp: str = "piqp",
                 stage_jac: ca.Function | None = None, estimator_gain: float = 0.5,
                 offset_free: bool = True, qp_options: dict | None = None) -> None:
        if qp not in ("piqp", "osqp"):
            raise ParameterError("mpc qp solver", qp, "'piqp' or 'osqp' (multistage)")
        if len(ocps) < 1:
            raise ParameterError("mpc scenarios", len(ocps), "at least one scenario")
        ocp = ocps[0]
        for o in ocps[1:]:
            if (o.N, o.Ts, o.ng_path) != (ocp.N, ocp.Ts, ocp.ng_path) or \
                    not np.array_equal(o.G_path, ocp.G_path):
                raise ParameterError("mpc scenarios", "different OCP structures",
                                     "scenario OCPs of one horizon, period and path rows")
        if stage_jac is None:
            stage_jac = stage_jacobian_function(ocp.extra.get("substeps"))
        self.ocp, self.ocps, self.qp_name, self.parametric = ocp, list(ocps), qp, False
        self.S = S = len(ocps)
        self.estimator_gain, self.offset_free = float(estimator_gain), bool(offset_free)
        N, nw, stride = ocp.N, ocp.nw, NX + NU
        ng1 = N * (NX + ocp.ng_path)
        jac_map = stage_jac.map("hssv_mpc_stages", "serial", N, [2], [])
        x0 = ca.MX.sym("x0", NX)
        w_prev = ca.MX.sym("w_prev", S * nw)
        do_shift = ca.MX.sym("shift")
        lam_x0 = ca.MX.sym("lam_x0", S * nw)
        lam_a0 = ca.MX.sym("lam_a0", S * ng1 + (S - 1) * NV)
        x_t = ca.MX.sym("x_t", S * NX)
        v_t = ca.MX.sym("v_t", S * NV)
        dist = ca.MX.sym("d", S * 2)
        shift_idx = np.concatenate([np.arange(stride, nw - NX), np.arange(nw - NX, nw),
                                    np.arange(nw - NX - NU, nw - NX), np.arange(nw - NX, nw)])
        xs_idx = [k * stride + j for j in range(NX) for k in range(N)]
        vs_idx = [k * stride + NX + j for j in range(NV) for k in range(N)]
        guesses, As, lbas, ubas, lbws, ubws, costs, thetas = [], [], [], [], [], [], [], []
        for s, o in enumerate(ocps):
            wp = w_prev[s * nw:(s + 1) * nw]
            g = ca.if_else(do_shift > 0.5, wp[shift_idx.tolist()], wp)
            g = ca.vertcat(x0, g[NX:])
            xt_s, vt_s = x_t[s * NX:(s + 1) * NX], v_t[s * NV:(s + 1) * NV]
            th = ca.vertcat(ca.DM(o.theta[:N_THETA_CONST]), xt_s, dist[2 * s:2 * s + 2])
            xs = ca.reshape(g[xs_idx], N, NX).T
            vs = ca.reshape(g[vs_idx], N, NV).T
            _, Am, Bm, dm = jac_map(xs, vs, th)
            A, lba, uba = _stage_rows(o, Am, Bm, dm, xt_s)
            guesses.append(g), As.append(A), lbas.append(lba), ubas.append(uba)
            lbws.append(ca.vertcat(x0, ca.DM(o.lbw[NX:])))
            ubws.append(ca.vertcat(x0, ca.DM(o.ubw[NX:])))
            costs.append((ca.DM(o.c0) + ca.mtimes(ca.DM(o.cost_map), ca.vertcat(xt_s, vt_s)))
                         / S)
            thetas.append(th)
        # non-anticipativity: v_0 of scenario s equals scenario 0's (s = 1 .. S-1)
        na = scipy.sparse.lil_matrix(((S - 1) * NV, S * nw))
        for s in range(1, S):
            for j in range(NV):
                na[(s - 1) * NV + j, s * nw + NX + j] = 1.0
                na[(s - 1) * NV + j, NX + j] = -1.0
        A = ca.vertcat(ca.diagcat(*As), ca.DM(na.tocsc())) if S > 1 else As[0]
        zeros = ca.DM.zeros((S - 1) * NV)
        lba = ca.vertcat(*lbas, zeros)
        uba = ca.vertcat(*ubas, zeros)
        lbw, ubw, guess = ca.vertcat(*lbws), ca.vertcat(*ubws), ca.vertcat(*guesses)
        Hs = scipy.sparse.block_diag([scipy.sparse.csc_matrix(o.H) / S for o in ocps],
                                     format="csc")
        Hs.eliminate_zeros()
        Hs.sort_indices()
        Hsp = ca.Sparsity(S * nw, S * nw, Hs.indptr.tolist(), Hs.indices.tolist())
        self._H = ca.DM(Hsp, Hs.data)
        opts = {"error_on_fail": False}
        if qp == "piqp":
            opts["piqp"] = {"eps_abs": 1e-8, "eps_rel": 1e-9, "verbose": False}
        else:
            opts["osqp"] = {"eps_abs": 1e-7, "eps_rel": 1e-7, "verbose": False,
                            "max_iter": 20000, "polish": True}
            opts["warm_start_primal"] = True
            opts["warm_start_dual"] = True
        opts.update(qp_options or {})
        Asp = A.sparsity()
        self._qp = ca.conic("hssv_mpc_multistage_qp", qp, {"h": Hsp, "a": Asp}, opts)
        H_in = ca.MX.sym("H", Hsp)
        sol = self._qp(h=H_in, g=ca.vertcat(*costs), a=A, lba=lba, uba=uba, lbx=lbw, ubx=ubw,
                       x0=guess, lam_x0=lam_x0, lam_a0=lam_a0)
        w = sol["x"]
        x1 = ca.vertcat(*[stage_jac(x0, w[s * nw + NX:s * nw + NX + NV], thetas[s])[0]
                          for s in range(S)])
        Aw = ca.mtimes(A, w)
        viol = ca.mmax(ca.vertcat(ca.fmax(lba - Aw, 0.0), ca.fmax(Aw - uba, 0.0),
                                  ca.fmax(lbw - w, 0.0), ca.fmax(w - ubw, 0.0)))
        self._step = ca.Function(
            "hssv_mpc_multistage_step",
            [x0, w_prev, do_shift, lam_x0, lam_a0, H_in, x_t, v_t, dist],
            [w, sol["lam_x"], sol["lam_a"], viol, guess, x1],
            ["x0", "w_prev", "shift", "lam_x0", "lam_a0", "H", "x_t", "v_t", "d"],
            ["w", "lam_x", "lam_a", "violation", "guess", "x1_pred"])
        self._problem = ()
        self._lam_x = ca.DM.zeros(S * nw)
        self._lam_a = ca.DM.zeros(S * ng1 + (S - 1) * NV)
        self._last = None
        self.fail_next = False
        self._nominal_target = (ocp.x_trim, ocp.v_trim, np.zeros(2))
        self.reset()

    @property
    def nw_total(self) -> int:
        """The decision variables of the scenario tree's QP (S plans)."""
        return self.S * self.ocp.nw

    def reset(self) -> None:
        """Forget every warm start and every scenario's disturbance estimate."""
        super().reset()
        self._d = np.zeros((self.S, 2))
        self._x1_all = None
        self._set_targets()

    def set_target(self, x_t, v_t, d) -> None:
        """The nominal scenario's target and disturbance estimate (from the controller); the
        other scenarios' targets follow their own estimates (:meth:`_solve`)."""
        self._nominal_target = (np.asarray(x_t, float), np.asarray(v_t, float),
                                np.asarray(d, float))
        self._d[0] = self._nominal_target[2]
        self._set_targets()

    def _set_targets(self) -> None:
        xs, vs = [self._nominal_target[0]], [self._nominal_target[1]]
        for s in range(1, self.S):
            x, v = self.ocps[s].target(self._d[s])
            xs.append(x), vs.append(v)
        self._target = (ca.DM(np.concatenate(xs)), ca.DM(np.concatenate(vs)),
                        ca.DM(self._d.ravel()))

    def _estimate(self, x0) -> None:
        """Each scenario s >= 1 takes its own prediction error of the last period into its
        disturbance estimate (the nominal one's is the controller's)."""
        if not self.offset_free or self._x1_all is None:
            return
        x0 = np.asarray(x0, float)
        for s in range(1, self.S):
            e = x0[1:3] - self._x1_all[s * NX + 1:s * NX + 3]
            if np.all(np.isfinite(e)):
                self._d[s] = self._d[s] + self.estimator_gain * e / self.ocp.Ts
        self._set_targets()

    def _solve(self, x0, w_prev, shift: bool) -> Solve:
        t0 = time.perf_counter()
        self._estimate(x0)
        w_prev = np.asarray(w_prev, float) if not (
            self._last is not None and w_prev is self._last[0]) else w_prev
        if np.size(w_prev) == self.ocp.nw:      # a single plan (a cold start): every scenario
            w_prev = np.tile(w_prev, self.S)
        try:
            out = self._call(x0, w_prev, shift)
        except RuntimeError as exc:   # CasADi's own error inside the step: a failed solve
            self._last = self._x1_all = None
            nw = self.ocp.nw
            guess = np.concatenate([O.shift(self.ocp, w_prev[s * nw:(s + 1) * nw]) if shift
                                    else np.array(w_prev[s * nw:(s + 1) * nw], float)
                                    for s in range(self.S)])
            for s in range(self.S):
                guess[s * nw:s * nw + NX] = np.asarray(x0, float)
            sol = Solve(guess, False, time.perf_counter() - t0, _error_status(exc))
            sol.guess, sol.x1_pred = guess, None
            return sol
        sol = self._result(out, t0)
        x1 = sol.x1_pred
        self._x1_all = x1 if sol.ok and _finite(x1) else None
        sol.x1_pred = x1[:NX]
        sol.x1_scenarios = x1.reshape(self.S, NX)
        if not sol.ok and sol.guess is not None:
            for s in range(1, self.S):
                sol.guess[s * self.ocp.nw:s * self.ocp.nw + NX] = np.asarray(x0, float)
        return sol


def multistage_solver(ocp: OcpData, options, stage_jac: ca.Function | None = None,
                      scenarios=None) -> MultistageRtiSolver:
    """The scenario-tree RTI for the MPC of ``options`` (an ``MpcOptions``) whose nominal OCP
    is ``ocp``: the scenario OCPs are ``ocp``'s with the scenario vehicles
    (:func:`default_scenarios` of the prediction model's vehicle over ``options.robust_rel``
    unless ``scenarios`` is given, nominal first), each with ``ocp``'s transom bound."""
    base = ocp.params.vehicle
    vehicles = scenarios or default_scenarios(base, options.robust_rel)
    ocps = [ocp]
    for v in vehicles[1:]:
        if not isinstance(v, Vehicle):
            raise ParameterError("mpc scenario", v, "a hssv_casadi.Vehicle")
        p = dataclasses.replace(ocp.params, vehicle=v)
        ocps.append(O.build_ocp(p, N=ocp.N, Ts=ocp.Ts, K_in=ocp.K_in, z_ref=ocp.x_trim[0],
                                weights=ocp.weights, substeps=ocp.extra["substeps"],
                                backoff=ocp.extra["backoff"], w_soft=ocp.w_soft))
    return MultistageRtiSolver(ocps, qp=options.qp, stage_jac=stage_jac,
                               estimator_gain=options.estimator_gain,
                               offset_free=options.offset_free)


__all__ = ["certified_onset", "default_scenarios", "MultistageRtiSolver", "multistage_solver",
           "BOX_PARAMETERS"]
