"""The MPC along a profile: its prediction model, trim and constraints following (V, sigma)
(docs/envelope.md §2).

The OCP of :mod:`hssv_casadi.mpc.ocp` depends on the operating point through

* the prediction model: the raw parameter vector p in the stage parameters theta (V and sigma
  enter the graph ``hssv_plant_rhs`` through the derivation of its coefficients, so the same
  compiled stage Jacobian predicts at any (V, sigma));
* the trim the cost pulls to (u_trim, and B_wq^-1 that moves it with the disturbance
  estimate) and the terminal weight P (the discrete LQR at the trim);
* the soft transom bound w_soft = 0.9 x the planing onset of (V, sigma).

``schedule="grid"``: the OCP is built (:func:`~hssv_casadi.mpc.ocp.build_ocp`) at every node of
the (V, sigma) grid of :mod:`hssv_casadi.scheduling`; at each solve (every period Ts) the
prediction model is the nominal model at the solve's time (p interpolated in the profile's
knot table, as the C loop does) and held over the horizon, and the trim, B_wq^-1, P and
w_soft are interpolated bilinearly at (V(t), sigma(t)). ``schedule="none"``: everything built
at the profile's first point and flown unchanged (the prediction model too). In both ways the
depth target follows the profile's depth set point z_ref(t). The QP is that of the real-time
iteration with these as inputs (:class:`~hssv_casadi.mpc.solvers.RtiSolver`, parametric);
same structure, one QP a period.

Pure MPC only (K_in = 0): the cascade's inner gain is a structural constant of the QP's path
rows, so it is refused along a profile, as are the full-NLP solvers (their problem is built
with fixed parameters).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import layout, scheduling, validation
from ..errors import ParameterError
from ..params import Ladrc, Params
from ..profiles import KnotTable, Profile, knot_table, params_at
from ..runtime import load_compiled
from ..runtime.checks import bound_vector, prepare_x0
from . import ocp as O
from .compiled import load_mpc_functions
from .loop import Controller, MpcOptions, period_steps, run_periods
from .solvers import RtiSolver

_I_V = layout.param_names().index("V")
_I_SIGMA = layout.param_names().index("sigma")
_I_FF = layout.param_names().index(f"delta_ff[{layout.INPUTS[0]}]")
_I_XREF = layout.param_names().index(f"x_ref[{layout.FEEDBACK_STATES[0]}]")


def _lerp_rows(times: np.ndarray, rows: np.ndarray, t: float) -> np.ndarray:
    """The row of ``rows`` at t, linear between knots, held outside."""
    if times.size == 1 or t <= times[0]:
        return rows[0].copy()
    if t >= times[-1]:
        return rows[-1].copy()
    i = int(np.searchsorted(times, t, side="right") - 1)
    f = (t - times[i]) / (times[i + 1] - times[i])
    out = rows[i] + f * (rows[i + 1] - rows[i])
    same = rows[i] == rows[i + 1]
    out[same] = rows[i][same]
    return out


class ScheduledMpc(Controller):
    """The MPC whose OCP follows the profile (``schedule="grid"``) or is the first point's
    (``"none"``). Built by :func:`make_scheduled_controller`."""

    def __init__(self, options, ocp, solver, loop_params, K_in, *, schedule, profile,
                 model_table, V_nodes, sigma_nodes, nodes):
        self.schedule = schedule
        self.profile = profile
        self._mt = np.asarray(model_table.times, float)
        self._mp = model_table.vectors()
        self.V_nodes, self.sigma_nodes, self.nodes = V_nodes, sigma_nodes, nodes
        self.t = 0.0
        self.z_ref = 0.0
        self._data = None
        self.p_frozen = self._mp[0].copy()     # the prediction model of schedule "none"
        super().__init__(options, ocp, solver, loop_params, K_in)

    # --- the operating point at time t --------------------------------------------------
    def at(self, t: float) -> dict:
        """The OCP's operating-point data at t: p (prediction model), P, u_trim0, B_wq_inv,
        path bounds, z_ref."""
        z_ref = self.profile.depth_at(t, self.options.z_ref)
        if self.schedule == "none":
            n = self.nodes[0][0]
            return {**n, "p": self.p_frozen.copy(), "z_ref": z_ref}
        p = _lerp_rows(self._mt, self._mp, t)
        out = {"p": p, "z_ref": z_ref}
        for key in ("P", "u_trim0", "B_wq_inv", "lbg", "ubg"):
            out[key] = sum(wt * self.nodes[i][j][key] for (i, j), wt in
                           scheduling.bilinear_weights(self.V_nodes, self.sigma_nodes,
                                                       float(p[_I_V]), float(p[_I_SIGMA]))
                           if wt != 0.0)
        return out

    def update(self, t: float) -> None:
        """Take the operating point of time t into the QP (before the period's solve)."""
        self.t = float(t)
        self._data = self.at(t)
        self.z_ref = self._data["z_ref"]
        self._target_and_problem()

    def _target(self):
        d = self._data
        c_t = d["u_trim0"] - d["B_wq_inv"] @ self.d_hat
        lim = 0.9 * self.loop_params.actuators.delta_max
        c_t = np.clip(c_t, -lim, lim)
        return np.concatenate([[self.z_ref, 0.0, 0.0, 0.0], c_t]), c_t.copy()

    def _target_and_problem(self, hessian: bool = True) -> None:
        """The QP's inputs at the current operating point and disturbance estimate
        (``hessian``: also H, which does not depend on the estimate)."""
        d, ocp = self._data, self.ocp
        self.x_t, v_t = self._target()
        N, stride = ocp.N, O.NX + O.NU
        ixN = slice(N * stride, N * stride + O.NX)
        if hessian:
            H = ocp.H.copy()
            H[ixN, ixN] = 2.0 * d["P"]
        g = ocp.c0 + ocp.cost_map @ np.concatenate([self.x_t, v_t])
        g[ixN] = ocp.c0[ixN] - 2.0 * d["P"] @ self.x_t
        if hessian:
            theta_c = np.concatenate([d["p"], self.K_in.ravel(), [ocp.Ts]])
            self.solver.set_problem(theta_c, H, g, d["lbg"], d["ubg"])
        else:
            self.solver.set_problem(None, None, g, None, None)
        self.solver.set_target(self.x_t, v_t, self.d_hat)

    # --- the loop's hooks (loop.Controller) ---------------------------------------------
    def reset(self) -> None:
        """As :meth:`Controller.reset`: the first point's target, a cold solver."""
        self.solver.reset()
        self.d_hat = np.zeros(2)
        self.update(0.0)

    def retarget(self) -> None:
        """The target and the QP's linear cost at the new disturbance estimate (the operating
        point's Hessian kept)."""
        self._target_and_problem(hessian=False)

    def depth_target(self) -> float:
        return float(self.z_ref)       # the profile's depth now

    def first_plan(self, x6) -> np.ndarray:
        """A cold start at the current target (the trim of t), x_0 = the measurement."""
        w = O.initial_guess(self.ocp, x6)
        for k in range(1, self.ocp.N + 1):
            w[self.ocp.x_index(k)] = self.x_t
        for k in range(self.ocp.N):
            w[self.ocp.u_index(k)][:O.NV] = self.x_t[4:6]
        return w


def make_scheduled_controller(params: Params, profile: Profile, options: MpcOptions | None = None,
                              schedule: str = "grid", library_dir=None,
                              frozen_at: float | None = None) -> ScheduledMpc:
    """The MPC flying ``profile`` on ``params`` (the prediction model: ``options.model`` or
    ``params``, with the profile's V, sigma and depth set point). ``frozen_at`` [m/s] (with
    ``schedule="none"``): the prediction model, trim, terminal weight and transom bound of that
    speed (at the profile's first sigma) instead of the first point's, flown unchanged."""
    options = options or MpcOptions()
    if not isinstance(options, MpcOptions):
        raise ParameterError("mpc options", options, "a hssv_casadi.mpc.MpcOptions")
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    if not isinstance(profile, Profile):
        raise ParameterError("profile", profile, "a hssv_casadi.profiles.Profile")
    if schedule not in scheduling.SCHEDULES:
        raise ParameterError("schedule", schedule, f"one of {scheduling.SCHEDULES}")
    if options.cascade:
        raise ParameterError("mpc cascade", True, "False along a profile (the inner gain is a "
                             "constant of the QP's path rows: not scheduled)")
    if options.solver != "rti":
        raise ParameterError("mpc solver", options.solver, "'rti' along a profile (the NLP "
                             "solvers' problem is built with fixed parameters)")
    if params.actuators.mode == "no_lag":
        raise ParameterError("Actuators.mode", "no_lag",
                             "'limited' or 'ideal' (the MPC's prediction has the servo lag)")
    model = options.model or params
    profile.check(model.vehicle)
    model = dataclasses.replace(model, K=np.zeros((2, 6)), ladrc=Ladrc(order=model.ladrc.order))
    model_table = knot_table(model, profile)

    def ocp_at(vehicle):
        return O.build_ocp(dataclasses.replace(model, vehicle=vehicle), N=options.horizon,
                           Ts=options.period, z_ref=0.0, weights=options.weights,
                           backoff=O.LIMIT_BACKOFF, w_soft=options.transom_w_max)

    first = profile.start(model.vehicle)
    if frozen_at is not None:
        if schedule != "none":
            raise ParameterError("frozen_at", frozen_at, "None with schedule 'grid'")
        frozen_at = validation.positive("frozen_at", frozen_at)
        dataclasses.replace(first, V=frozen_at)        # a Vehicle there: refused if not one
    if schedule == "grid":
        Vn, sn = scheduling.grid_nodes(model.vehicle, profile)
    else:
        Vn = np.array([first.V if frozen_at is None else frozen_at])
        sn = np.array([first.sigma])
    # the first point's OCP gives the QP's structure and its V-independent numbers (stage
    # weights, bounds); the nodes give what depends on (V, sigma)
    ocp0 = ocp_at(first)
    nodes = []
    for V in Vn:
        row = []
        for sg in sn:
            veh = dataclasses.replace(model.vehicle, V=float(V), sigma=float(sg))
            o = ocp0 if (V, sg) == (first.V, first.sigma) else ocp_at(veh)
            row.append({"P": o.P, "u_trim0": o.u_trim0, "B_wq_inv": o.B_wq_inv,
                        "lbg": o.lbg0 + o.path_map @ o.x_trim,
                        "ubg": o.ubg0 + o.path_map @ o.x_trim, "V": float(V),
                        "sigma": float(sg)})
        nodes.append(row)
    jac = None
    if options.functions == "compiled":
        jac = load_mpc_functions(library_dir)["hssv_mpc_stage_jac"]
    solver = RtiSolver(ocp0, qp=options.qp, stage_jac=jac, parametric=True)
    K_in = np.zeros((2, 6))
    loop_params = dataclasses.replace(params, K=K_in, ladrc=Ladrc(order=params.ladrc.order),
                                      x_ref=tuple(ocp0.x_trim), delta_ff=(0.0, 0.0))
    ctl = ScheduledMpc(options, ocp0, solver, loop_params, K_in, schedule=schedule,
                       profile=profile, model_table=model_table, V_nodes=Vn, sigma_nodes=sn,
                       nodes=nodes)
    if frozen_at is not None:
        ctl.p_frozen = ctl.p_frozen.copy()
        ctl.p_frozen[_I_V] = frozen_at
        ctl.reset()
    return ctl


def plant_table(ctl: ScheduledMpc, params: Params | None = None) -> KnotTable:
    """The knot table of the plant flown by ``ctl`` (``params``' vehicle, default the loop's)
    along its profile, with the MPC's loop (K = 0, LADRC off)."""
    base = ctl.loop_params if params is None else dataclasses.replace(
        ctl.loop_params, vehicle=params.vehicle)
    times = ctl.profile.times() or (0.0,)
    return KnotTable(times, tuple(params_at(base, ctl.profile, t) for t in times),
                     ctl.profile, ctl.schedule)


def simulate_mpc_profile(ctl: ScheduledMpc, *, table: KnotTable | None = None,
                         x0=None, t_final: float = 6.0, dt: float = 1.0e-4,
                         record_every: int = 1, bounds: dict | None = None, model=None):
    """The scheduled (or first-point) MPC in closed loop with the compiled plant flying the
    knot table ``table`` (default :func:`plant_table`; a perturbed plant for a Monte Carlo),
    each period on the compiled profile loop with the MPC's held command. ``x0``: the plant
    state (default the first point's trim: at rest, servos at the trim angles).

    Raises ParameterError (before any work) and SimulationDiverged (``partial`` the run)."""
    model = model or load_compiled()
    options = ctl.options
    table = table or plant_table(ctl)
    dt, n_steps, spp = period_steps(options.period, dt, t_final, record_every,
                                    8 * (model.nx + model.ns))
    names = model.cl_states
    ctl.reset()
    if x0 is None:
        x0 = np.zeros(len(names))
        x0[4:6] = ctl.x_t[4:6]
    x = prepare_x0(x0, names)
    bound = bound_vector(names, bounds)
    knot_t = np.asarray(table.times, float)
    knot_p = table.vectors()

    def plant(x, t, v, z_off):
        kp = knot_p.copy()
        kp[:, _I_FF:_I_FF + 2] = v
        kp[:, _I_XREF:_I_XREF + O.NX] = ctl.x_t
        return model.run_raw_profile(x, knot_t, kp, t0=t, dt=dt, n_steps=spp, record_every=1,
                                     bound=bound, interruptible=False)

    res = run_periods(ctl, model, x, dt=dt, n_periods=n_steps // spp, spp=spp,
                      record_every=record_every, plant=plant, before=ctl.update,
                      what="under the MPC along a profile")
    res.extra["mpc"]["schedule"] = ctl.schedule
    res.extra["knot_table"] = table      # the plant's table: its depth set point for the metrics
    return res


__all__ = ["ScheduledMpc", "make_scheduled_controller", "plant_table", "simulate_mpc_profile"]
