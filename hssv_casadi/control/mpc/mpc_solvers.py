"""Solving the MPC's OCP: the real-time iteration (one Gauss-Newton SQP step, QP by PIQP /
OSQP / HPIPM through ``casadi.conic``) and the full NLP (fatrop, IPOPT) (docs/mpc.md).

Every solver has one method, ``solve(x0, guess) -> Solve``; a failed solve (solver status,
NaN) is reported in ``Solve.ok`` and never raised: the loop decides what to do.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np
import scipy.sparse

from ...base.errors import ParameterError
from .mpc_ocp import N_THETA_CONST, NU, NV, NX, OcpData, stage_function, stage_jacobian_function
from .mpc_ocp import shift as shift_plan

QP_SOLVERS = ("piqp", "osqp", "hpipm")
NLP_SOLVERS = ("fatrop", "ipopt")
SOLVERS = ("rti",) + NLP_SOLVERS
DEFAULT_QP = "piqp"
#: QP solvers the RTI accepts beyond :data:`QP_SOLVERS` (not loop options): ``qrqp``, CasADi's
#: own active-set solver, which CasADi generates as C without any library or allocation: the
#: flight code's QP (:mod:`hssv_casadi.flight.mpc_export`); here it runs in the VM, the
#: reference the generated C is compared with.
CODEGEN_QP_SOLVERS = ("qrqp",)
#: Solver statuses that say the solve was stopped from outside (an interrupt), not that it
#: failed: the loop raises KeyboardInterrupt on them instead of counting a failed solve.
INTERRUPTED_STATUSES = ("User_Requested_Stop", "interrupted")


@dataclass
class Solve:
    """One solve: the plan, whether it is usable, its wall time and the solver's word."""

    w: np.ndarray
    ok: bool
    seconds: float
    status: str
    iterations: int = 1


def _finite(a) -> bool:
    return bool(np.all(np.isfinite(a)))


def _error_status(exc: Exception) -> str:
    """A failed solve's status from an exception CasADi raised inside it (one line)."""
    text = str(exc).strip().splitlines()
    return "error: " + (text[-1][:200] if text else type(exc).__name__)


def constraint_matrix(ocp: OcpData, Am, Bm) -> ca.MX:
    """The linearised constraint rows of the RTI's QP, a stage at a time: the gap rows
    ``A_k x_k + B_k v_k - x_{k+1}`` then the path rows ``G_path [x_k; u_k]``, as a sparse MX.

    ``Am`` = [A_0 ... A_{N-1}] (6 x 6N) and ``Bm`` likewise, column-major nonzeros: A_k[i, j]
    at (k*6 + j)*6 + i."""
    N = ocp.N
    stride = NX + NU
    ngp = ocp.ng_path
    ng, nw = N * (NX + ngp), ocp.nw
    rows, cols, src = [], [], []     # src: ("A", flat) | ("B", flat) | ("c", value)
    for k in range(N):
        r0 = k * (NX + ngp)
        cx, cu, cn = k * stride, k * stride + NX, (k + 1) * stride
        for i in range(NX):
            for j in range(NX):
                rows.append(r0 + i), cols.append(cx + j), src.append(("A", (k * NX + j) * NX + i))
            for j in range(NV):
                rows.append(r0 + i), cols.append(cu + j), src.append(("B", (k * NV + j) * NX + i))
            rows.append(r0 + i), cols.append(cn + i), src.append(("c", -1.0))
        for i in range(ngp):
            for j in range(NX + NU):
                if ocp.G_path[i, j] != 0.0:
                    rows.append(r0 + NX + i), cols.append(cx + j)
                    src.append(("c", float(ocp.G_path[i, j])))
    consts = [val for kind, val in src if kind == "c"]
    nA, nB = NX * NX * N, NX * NV * N
    pool_index = []
    ci = 0
    for kind, val in src:
        if kind == "A":
            pool_index.append(val)
        elif kind == "B":
            pool_index.append(nA + val)
        else:
            pool_index.append(nA + nB + ci)
            ci += 1
    ids = scipy.sparse.csc_matrix((np.arange(1, len(src) + 1, dtype=float), (rows, cols)),
                                  shape=(ng, nw))
    ids.sort_indices()
    order = ids.data.astype(np.int64) - 1
    Asp = ca.Sparsity(ng, nw, ids.indptr.tolist(), ids.indices.tolist())
    pool = ca.vertcat(ca.vec(Am), ca.vec(Bm), ca.DM(consts))
    return ca.MX(Asp, pool[[int(pool_index[o]) for o in order]])


def row_bounds(ocp: OcpData, d_pool):
    """(lba, uba) of :func:`constraint_matrix`'s rows from ``d_pool`` = [vec(d) (6N);
    lbg_path; ubg_path]: a gap row's both bounds are d_k, a path row's its own."""
    N, ngp = ocp.N, ocp.ng_path
    lo_idx, hi_idx = [], []
    for k in range(N):
        lo_idx += [k * NX + i for i in range(NX)]
        hi_idx += [k * NX + i for i in range(NX)]
        lo_idx += [N * NX + i for i in range(ngp)]
        hi_idx += [N * NX + ngp + i for i in range(ngp)]
    return d_pool[lo_idx], d_pool[hi_idx]


class RtiSolver:
    """The real-time iteration: linearise the RK4 stage map at the guess (the compiled or the
    symbolic ``hssv_mpc_stage_jac``), solve the QP with the exact (Gauss-Newton) cost Hessian,
    take the full step. Iterated, it converges to a KKT point of the NLP.

    The whole step (shift of the previous plan, the N stage linearisations, the assembly of
    the sparse QP, the QP solver, the check of the QP's own constraints) is one CasADi
    Function of MX nodes, so a solve is one call from Python.
    """

    #: A QP solution is accepted when it satisfies the QP's constraints to this [SI]: OSQP's
    #: residual at eps 1e-7 on rows of size ~10 (rate rows, rad/s) is ~1e-6; far below the
    #: limits' back-off (1e-2 rad/s on the rate, 3.5e-4 rad on the angle).
    QP_FEASIBILITY_TOL = 1.0e-5

    def __init__(self, ocp: OcpData, *, qp: str = DEFAULT_QP, stage_jac: ca.Function | None = None,
                 qp_options: dict | None = None, parametric: bool = False) -> None:
        """``parametric``: the prediction model's constant stage parameters (theta's
        [p, K_in, Ts], so V and sigma), the cost Hessian, the linear cost and the path rows'
        bounds are inputs of the step instead of the OCP's numbers (:meth:`set_problem`; the
        MPC along a profile, :mod:`hssv_casadi.control.mpc.mpc_scheduled`); same QP structure."""
        if qp not in QP_SOLVERS + CODEGEN_QP_SOLVERS:
            raise ParameterError("mpc qp solver", qp, f"one of {QP_SOLVERS + CODEGEN_QP_SOLVERS}")
        if stage_jac is None:
            stage_jac = stage_jacobian_function(ocp.extra.get("substeps"))
        self.ocp = ocp
        self.qp_name = qp
        N = ocp.N
        stride = NX + NU
        nw = ocp.nw
        NG_PATH = ocp.ng_path
        ng = N * (NX + NG_PATH)
        jac_map = stage_jac.map("hssv_mpc_stages", "serial", N, [2], [])

        # --- symbolic step ---
        x0 = ca.MX.sym("x0", NX)
        w_prev = ca.MX.sym("w_prev", nw)
        do_shift = ca.MX.sym("shift")
        lam_x0 = ca.MX.sym("lam_x0", nw)
        lam_a0 = ca.MX.sym("lam_a0", ng)
        x_t = ca.MX.sym("x_t", NX)
        v_t = ca.MX.sym("v_t", NV)
        dist = ca.MX.sym("d", 2)
        self.parametric = bool(parametric)
        theta_c = ca.MX.sym("theta_c", N_THETA_CONST)
        lbg_in = ca.MX.sym("lbg_path", NG_PATH)
        ubg_in = ca.MX.sym("ubg_path", NG_PATH)
        g_in = ca.MX.sym("g", nw)
        theta = ca.vertcat(theta_c if parametric else ca.DM(ocp.theta[:N_THETA_CONST]), x_t,
                           dist)
        shift_idx = np.concatenate([np.arange(stride, nw - NX),       # stage k <- k+1
                                    np.arange(nw - NX, nw),           # x_{N-1} <- x_N
                                    np.arange(nw - NX - NU, nw - NX),  # u_{N-1} <- u_{N-1}
                                    np.arange(nw - NX, nw)])          # x_N <- x_N
        guess = ca.if_else(do_shift > 0.5, w_prev[shift_idx.tolist()], w_prev)
        guess = ca.vertcat(x0, guess[NX:])
        xs_idx = [k * stride + j for j in range(NX) for k in range(N)]
        vs_idx = [k * stride + NX + j for j in range(NV) for k in range(N)]
        xs = ca.reshape(guess[xs_idx], N, NX).T
        vs = ca.reshape(guess[vs_idx], N, NV).T
        _, Am, Bm, dm = jac_map(xs, vs, theta)
        # Am = [A_0 ... A_{N-1}] (6 x 6N), column-major nonzeros: A_k[i, j] at
        # (k*6 + j)*6 + i; likewise B and d
        A = constraint_matrix(ocp, Am, Bm)
        # bounds of the rows: gap rows = d_k, path rows constant
        shift_g = ca.mtimes(ca.DM(ocp.path_map), x_t)
        if parametric:
            d_pool = ca.vertcat(ca.vec(dm), lbg_in, ubg_in)
        else:
            d_pool = ca.vertcat(ca.vec(dm), ca.DM(ocp.lbg0) + shift_g,
                                ca.DM(ocp.ubg0) + shift_g)
        lba, uba = row_bounds(ocp, d_pool)
        lbw = ca.vertcat(x0, ca.DM(ocp.lbw[NX:]))
        ubw = ca.vertcat(x0, ca.DM(ocp.ubw[NX:]))
        Hs = scipy.sparse.csc_matrix(ocp.H)
        Hs.eliminate_zeros()
        if parametric:  # the terminal block structurally dense: P(V) fills it
            ixN = slice(N * stride, N * stride + NX)
            mask = ocp.H != 0.0
            mask[ixN, ixN] = True
            Hs = scipy.sparse.csc_matrix(mask.astype(float))  # values: set_problem below
            self._H_mask = mask
        Hs.sort_indices()
        Hsp = ca.Sparsity(nw, nw, Hs.indptr.tolist(), Hs.indices.tolist())
        self._H = ca.DM(Hsp, Hs.data)
        opts = {"error_on_fail": False}
        if qp == "piqp":
            opts["piqp"] = {"eps_abs": 1e-8, "eps_rel": 1e-9, "verbose": False}
        elif qp == "osqp":
            opts["osqp"] = {"eps_abs": 1e-7, "eps_rel": 1e-7, "verbose": False,
                            "max_iter": 20000, "polish": True}
            opts["warm_start_primal"] = True
            opts["warm_start_dual"] = True
        elif qp == "hpipm":
            # "speed": as accurate here as "balance"/"robust" (plans within 4e-7 of PIQP's);
            # "speed_abs" is faster but stops early (plans 1e-4 off PIQP's, cost 5e-8 higher)
            opts["hpipm"] = {"mode": "speed", "iter_max": 50}
            opts["N"] = N
            opts["nx"] = [NX] * (N + 1)
            opts["nu"] = [NU] * N + [0]
            opts["ng"] = [NG_PATH] * N + [0]
        elif qp == "qrqp":
            opts.update({"print_iter": False, "print_header": False, "print_info": False})
        opts.update(qp_options or {})
        self._qp = ca.conic("hssv_mpc_qp", qp, {"h": Hsp, "a": A.sparsity()}, opts)
        H_in = ca.MX.sym("H", Hsp)
        cost = g_in if parametric else \
            ca.DM(ocp.c0) + ca.mtimes(ca.DM(ocp.cost_map), ca.vertcat(x_t, v_t))
        sol = self._qp(h=H_in, g=cost, a=A, lba=lba, uba=uba, lbx=lbw, ubx=ubw,
                       x0=guess, lam_x0=lam_x0, lam_a0=lam_a0)
        w = sol["x"]
        x1_pred = stage_jac(x0, w[NX:NX + NV], theta)[0]
        Aw = ca.mtimes(A, w)
        viol = ca.mmax(ca.vertcat(ca.fmax(lba - Aw, 0.0), ca.fmax(Aw - uba, 0.0),
                                  ca.fmax(lbw - w, 0.0), ca.fmax(w - ubw, 0.0)))
        ins = [x0, w_prev, do_shift, lam_x0, lam_a0, H_in, x_t, v_t, dist]
        names = ["x0", "w_prev", "shift", "lam_x0", "lam_a0", "H", "x_t", "v_t", "d"]
        if parametric:
            ins += [theta_c, g_in, lbg_in, ubg_in]
            names += ["theta_c", "g", "lbg_path", "ubg_path"]
        self._step = ca.Function("hssv_mpc_rti_step", ins,
                                 [w, sol["lam_x"], sol["lam_a"], viol, guess, x1_pred],
                                 names, ["w", "lam_x", "lam_a", "violation", "guess", "x1_pred"])
        #: the step's graph, for the flight code's generator (hssv_casadi.flight.mpc_export)
        self.graph = {"inputs": ins, "names": names, "shift": do_shift, "A": A, "lba": lba,
                      "uba": uba, "lbw": lbw, "ubw": ubw, "g": cost, "guess": guess,
                      "theta": theta, "qp": self._qp, "stage_jac": stage_jac}
        self._problem = ()
        if parametric:
            self.set_problem(ocp.theta[:N_THETA_CONST], ocp.H,
                             ocp.c0 + ocp.cost_map @ np.concatenate([ocp.x_trim, ocp.v_trim]),
                             ocp.lbg0 + ocp.path_map @ ocp.x_trim,
                             ocp.ubg0 + ocp.path_map @ ocp.x_trim)
        self._target = ca.DM(ocp.x_trim), ca.DM(ocp.v_trim), ca.DM.zeros(2)
        self._lam_x = ca.DM.zeros(nw)
        self._lam_a = ca.DM.zeros(ng)
        self._last = None
        #: set by tests to force a failure of the next QP (a NaN Hessian)
        self.fail_next = False

    def set_target(self, x_t, v_t, d) -> None:
        """The steady state the cost pulls to and the disturbance estimate of the prediction
        (offset-free MPC; default: the trim without disturbance)."""
        self._target = ca.DM(x_t), ca.DM(v_t), ca.DM(d)

    def reset(self) -> None:
        """Forget every warm start (the multipliers and the last plan), as after
        construction: a run that starts with a reset does not depend on earlier runs."""
        self._lam_x = ca.DM.zeros(self._lam_x.numel())
        self._lam_a = ca.DM.zeros(self._lam_a.numel())
        self._last = None

    def set_problem(self, theta_c, H, g, lbg_path, ubg_path) -> None:
        """A parametric solver's problem for the next solves: the constant stage parameters
        theta_c = [p, K_in, Ts], the dense cost Hessian H (its structure that of the OCP's,
        the terminal block dense), the linear cost g and the path rows' bounds; an argument
        None keeps the current one."""
        if not self.parametric:
            raise ParameterError("RtiSolver.set_problem", "called", "a parametric solver")
        if H is not None:  # None: keep the current one
            H = np.asarray(H, float)
            if np.any(H[~self._H_mask] != 0.0):
                raise ParameterError("RtiSolver.set_problem H", "entries outside the "
                                     "structure", "the OCP's Hessian structure (stage blocks, "
                                     "dense terminal)")
            # the structure's nonzeros in CSC order (column-major, rows sorted)
            self._H = ca.DM(self._H.sparsity(), H.T[self._H_mask.T])
        # None: keep that input (a numpy -> DM conversion costs about as much as a solve's
        # Python overhead)
        old = self._problem or (None,) * 4
        self._problem = tuple(o if v is None else ca.DM(np.asarray(v, float))
                              for o, v in zip(old, (theta_c, g, lbg_path, ubg_path)))

    def _call(self, x0, w_prev, shift: bool):
        H = self._H
        if self.fail_next:
            self.fail_next = False
            H = ca.DM(H.sparsity(), np.full(H.nnz(), np.nan))
        # the plan returned by the last solve goes back in as the DM it came out as (a
        # numpy -> DM conversion of the plan costs about as much as the MX graph)
        if self._last is not None and w_prev is self._last[0]:
            w_prev = self._last[1]
        else:
            w_prev = np.asarray(w_prev, float)
        return self._step(np.asarray(x0, float), w_prev, 1.0 if shift else 0.0, self._lam_x,
                          self._lam_a, H, *self._target, *self._problem)

    def _result(self, out, t0) -> Solve:
        w, lam_x, lam_a, viol, guess, x1 = out
        v = float(viol)
        wn = w.full().ravel()
        ok = math.isfinite(v) and v <= self.QP_FEASIBILITY_TOL and _finite(wn)
        if ok:
            self._lam_x, self._lam_a = lam_x, lam_a
            self._last = (wn, w)
        else:
            self._last = None
        status = "solved" if ok else ("nan" if not _finite(wn) else f"infeasible ({v:.3g})")
        s = Solve(wn, ok, time.perf_counter() - t0, status)
        # the linearisation point (the shifted plan): what a failed solve falls back on
        s.guess = None if ok else guess.full().ravel()
        s.x1_pred = x1.full().ravel()
        return s

    def _solve(self, x0, w_prev, shift: bool) -> Solve:
        t0 = time.perf_counter()
        try:
            out = self._call(x0, w_prev, shift)
        except RuntimeError as exc:   # CasADi's own error inside the step: a failed solve
            self._last = None
            guess = np.array(w_prev, float)
            if shift:
                guess = shift_plan(self.ocp, guess)
            guess[:NX] = np.asarray(x0, float)
            s = Solve(guess, False, time.perf_counter() - t0, _error_status(exc))
            s.guess, s.x1_pred = guess, None
            return s
        return self._result(out, t0)

    def solve(self, x0, guess) -> Solve:
        """One RTI step linearised at ``guess`` (its x_0 replaced by the measurement)."""
        return self._solve(x0, guess, False)

    def solve_shifted(self, x0, previous) -> Solve:
        """One RTI step linearised at ``previous`` shifted one period (the loop's step); when
        it fails, ``Solve.guess`` is that shifted plan (what the loop falls back on)."""
        return self._solve(x0, previous, True)

    def iterate(self, x0, guess, n: int) -> tuple[np.ndarray, list[float]]:
        """``n`` SQP iterations from ``guess`` (full steps); returns the plan and the step
        norms (for the convergence test)."""
        w = np.array(guess, float)
        steps = []
        for _ in range(n):
            s = self.solve(x0, w)
            if not s.ok:
                raise RuntimeError(f"QP failed: {s.status}")
            steps.append(float(np.max(np.abs(s.w - w))))
            w = s.w
        return w, steps


class NlpSolver:
    """The full NLP by fatrop (structure detected from the stage-wise ordering) or IPOPT, on
    the symbolic stage map (evaluated by CasADi's virtual machine; nothing is compiled at run
    time)."""

    def __init__(self, ocp: OcpData, *, solver: str = "fatrop", tol: float = 1e-8,
                 max_iter: int = 200, options: dict | None = None) -> None:
        if solver not in NLP_SOLVERS:
            raise ParameterError("mpc nlp solver", solver, f"one of {NLP_SOLVERS}")
        self.ocp = ocp
        self.name = solver
        F = stage_function(ocp.extra.get("substeps"))
        N = ocp.N
        w = ca.SX.sym("w", ocp.nw)
        # parameters: the target [x_t; v_t] and the disturbance estimate d (offset-free);
        # the path rows are written as G [x; u] - path_map x_t within lbg0..ubg0
        par = ca.SX.sym("p", NX + NV + 2)
        x_t, dist = par[:NX], par[NX + NV:]
        theta = ca.vertcat(ca.DM(ocp.theta[:N_THETA_CONST]), x_t, dist)
        g, lbg, ubg = [], [], []
        for k in range(N):
            xk, uk = w[ocp.x_index(k)], w[ocp.u_index(k)]
            g.append(w[ocp.x_index(k + 1)] - F(xk, uk[:NV], theta))
            lbg += [0.0] * NX
            ubg += [0.0] * NX
            g.append(ca.mtimes(ca.DM(ocp.G_path), ca.vertcat(xk, uk))
                     - ca.mtimes(ca.DM(ocp.path_map), x_t))
            lbg += list(ocp.lbg0)
            ubg += list(ocp.ubg0)
        Hs = ca.DM(scipy.sparse.csc_matrix(ocp.H))
        cost = ca.DM(ocp.c0) + ca.mtimes(ca.DM(ocp.cost_map), par[:NX + NV])
        f = 0.5 * ca.bilin(Hs, w, w) + ca.dot(cost, w)
        nlp = {"x": w, "f": f, "g": ca.vertcat(*g), "p": par}
        self._F = ca.Function("F", [w, par], [F(w[:NX], w[NX:NX + NV], theta)])
        self._par = np.concatenate([ocp.x_trim, ocp.v_trim, [0.0, 0.0]])
        self._lbg, self._ubg = np.array(lbg), np.array(ubg)
        if solver == "fatrop":
            opts = {"structure_detection": "auto", "expand": True, "print_time": False,
                    "fatrop": {"print_level": 0, "tol": tol, "max_iter": max_iter,
                               "mu_init": 1e-2},
                    "equality": [bool(a == b) for a, b in zip(lbg, ubg)],
                    "error_on_fail": False}
        else:
            opts = {"print_time": False, "error_on_fail": False,
                    "ipopt": {"print_level": 0, "tol": tol, "max_iter": max_iter,
                              "sb": "yes", "hessian_approximation": "exact",
                              "mu_init": 1e-2, "warm_start_init_point": "yes"}}
        opts.update(options or {})
        self._solver = ca.nlpsol("hssv_mpc_" + solver, solver, nlp, opts)
        self._lam_x = np.zeros(ocp.nw)
        self._lam_g = np.zeros(len(lbg))

    def solve(self, x0, guess) -> Solve:
        """Solve the full NLP from the measured state ``x0``, warm-started at ``guess``.

        Parameters
        ----------
        x0 : array_like
            The measured state (6,) [z [m], w [m/s], q [rad/s], theta [rad], delta_c,
            delta_f [rad]], fixed as x_0.
        guess : array_like
            (nw,) decision vector to start from (its x_0 replaced by ``x0``); the multipliers
            of the last successful solve are reused.

        Returns
        -------
        Solve
            The plan, whether it is usable (solver success and finite), the wall time [s], the
            solver's status and iteration count, and the predicted next state.
        """
        t0 = time.perf_counter()
        ocp = self.ocp
        lbx, ubx = ocp.lbw.copy(), ocp.ubw.copy()
        lbx[:NX] = x0
        ubx[:NX] = x0
        guess = np.array(guess, float)
        guess[:NX] = x0
        try:
            sol = self._solver(x0=guess, lbx=lbx, ubx=ubx, lbg=self._lbg, ubg=self._ubg,
                               lam_x0=self._lam_x, lam_g0=self._lam_g, p=self._par)
        except RuntimeError as exc:   # CasADi's own error inside the solve: a failed solve
            s = Solve(guess, False, time.perf_counter() - t0, _error_status(exc), 0)
            s.x1_pred = None
            return s
        w = np.asarray(sol["x"]).ravel()
        st = self._solver.stats()
        ok = bool(st.get("success", False)) and _finite(w)
        if ok:
            self._lam_x = np.asarray(sol["lam_x"]).ravel()
            self._lam_g = np.asarray(sol["lam_g"]).ravel()
        s = Solve(w, ok, time.perf_counter() - t0, str(st.get("return_status", "")),
                  int(st.get("iter_count", -1)))
        s.x1_pred = np.asarray(self._F(w, self._par)).ravel()
        return s

    def set_target(self, x_t, v_t, d) -> None:
        """The steady state ``x_t``, its decision ``v_t`` and the disturbance estimate ``d``."""
        self._par = np.concatenate([x_t, v_t, d])

    def reset(self) -> None:
        """Forget the warm start (the previous solve's multipliers), as after construction:
        a run that starts with a reset does not depend on earlier runs."""
        self._lam_x = np.zeros(self.ocp.nw)
        self._lam_g = np.zeros(len(self._lbg))


def timing_stats(seconds, deadline_s: float) -> dict:
    """p50/p95/p99/max of the solve times [ms] and the misses of the deadline."""
    t = np.asarray(seconds, float) * 1e3
    if t.size == 0:
        return {"n": 0}
    q = np.percentile(t, [50, 95, 99])
    misses = int(np.count_nonzero(t > deadline_s * 1e3))
    return {"n": int(t.size), "p50": float(q[0]), "p95": float(q[1]), "p99": float(q[2]),
            "max": float(t.max()), "deadline_ms": deadline_s * 1e3, "deadline_misses": misses,
            "deadline_miss_rate": misses / t.size}


def cpu_and_clock() -> dict:
    """The CPU model (from /proc/cpuinfo) and the clock the times come from."""
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    info = time.get_clock_info("perf_counter")
    return {"cpu": cpu, "clock": f"time.perf_counter ({info.implementation}, resolution "
                                 f"{info.resolution:g} s)"}


