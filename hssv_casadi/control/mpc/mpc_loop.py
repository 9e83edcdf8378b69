"""The MPC in the closed loop over the compiled plant (docs/mpc.md).

Every period Ts the MPC measures the full state [x; delta] of the compiled loop, solves (by
default one real-time iteration warm-started by the shifted plan), and holds its command over
the period through the runtime ``delta_ff`` parameter of the compiled command law
``delta_cmd = delta_ff + K (x_f - x_ref)``: K = 0 for pure MPC, the rate-penalised LQR
(``controllers.lqr_rate``) for the cascade, whose set point x_ref is the trim. The compiled
library integrates the period (RK4 at dt, servos with their clips): the trajectory is the
compiled model's. A failed solve (QP infeasible or not converged, NaN) keeps the shifted
previous plan, projected onto the limits at the measured state, and is counted.
"""

from __future__ import annotations

import dataclasses
import math
import signal
import threading
from dataclasses import dataclass, field

import numpy as np

from ...runtime.run_config import RunConfig
from .. import controllers
from ...base import vectors as layout
from ...base.errors import ParameterError, SimulationDiverged
from ...model.params import Ladrc, Params
from ...runtime import SimResult, load_compiled
from ...runtime.checks import (bound_vector, check_budget, check_run, check_servo_start, prepare_x0,
                               record_count, step_count)
from . import mpc_ocp as O
from .mpc_compiled import load_mpc_functions
from .mpc_robust import certified_onset, multistage_solver
from .mpc_solvers import (INTERRUPTED_STATUSES, QP_SOLVERS, SOLVERS, NlpSolver, RtiSolver,
                          cpu_and_clock, timing_stats)

FUNCTIONS = ("compiled", "symbolic")
#: The robust variants of the MPC (docs/mpc.md, "Robust MPC"): None (the nominal MPC),
#: "tighten" (the transom bound from the onset's certified lower bound over the +-rel box),
#: "multistage" (a scenario tree over vertices of the box, the tightened bound in each).
ROBUST = (None, "tighten", "multistage")
#: The cascade's limits are backed off further: its command c = v + K (x - x_ref) moves within
#: a period (the inner loop runs at dt) while the OCP constrains it at the samples only.
CASCADE_BACKOFF = 0.05
#: Failed solves listed by time and status in ``extra["mpc"]["failures"]`` (all are counted).
MAX_FAILURES_KEPT = 20
#: Bytes the loop keeps a period: the held command (2 doubles), the solve time, the ok flag.
PERIOD_BYTES = 8 * 3 + 1


class InterruptWatch:
    """SIGINT seen during the MPC's loop, whoever caught it.

    IPOPT and fatrop catch the KeyboardInterrupt that CasADi's signal check raises inside a
    solve: IPOPT returns ``NonIpopt_Exception_Thrown`` (which the loop would count as a failed
    solve), fatrop goes on and returns success, and the run carried on to its end and exited
    0 with a changed result. In the main thread, with Python's default SIGINT handler, the
    watch installs a handler that records the signal and then raises KeyboardInterrupt as the
    default one does (so a solver that looks at it stops early); :meth:`check`, called after
    every solve, raises KeyboardInterrupt when a signal was seen. Elsewhere (another thread,
    where no signal arrives; a handler of the caller's own) it does nothing."""

    def __init__(self) -> None:
        self.seen = False
        self._old = None

    def _handler(self, signum, frame) -> None:
        self.seen = True
        raise KeyboardInterrupt

    def __enter__(self) -> "InterruptWatch":
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None

    def check(self, sol, t: float) -> None:
        """KeyboardInterrupt if SIGINT arrived (or the solver says it was stopped)."""
        if self.seen or sol.status in INTERRUPTED_STATUSES:
            raise KeyboardInterrupt(f"the MPC was interrupted at t = {t:g} s (the solve's "
                                    f"status: {sol.status})")


@dataclass(frozen=True, kw_only=True)
class MpcOptions:
    """How the MPC runs. Every field is checked at construction (ParameterError by name)."""

    horizon: int = 20
    """N, the number of shooting intervals."""
    period: float = 5.0e-3
    """Ts [s]: the sampling period and the length of a shooting interval."""
    solver: str = "rti"
    """"rti" (one Gauss-Newton SQP step a period, the default), "fatrop" or "ipopt" (full
    NLP a period)."""
    qp: str = "piqp"
    """QP solver of the real-time iteration: "piqp", "osqp" or "hpipm"."""
    cascade: bool = False
    """False: pure MPC (K = 0); True: MPC over the rate-penalised LQR inner loop."""
    z_ref: float = 0.0
    """Depth target [m]."""
    weights: O.Weights = field(default_factory=O.Weights)
    functions: str = "compiled"
    """"compiled": the stage Jacobians from libhssv_mpc.so (refused when missing or stale);
    "symbolic": the same graph evaluated by CasADi's virtual machine (no compiler needed)."""
    model: Params | None = None
    """The prediction model's parameters (default: the flown plant's own)."""
    offset_free: bool = True
    """Estimate a constant disturbance on [w', q'] from each period's prediction error and
    add it to the prediction, with the steady-state target moved accordingly (offset-free
    MPC: no steady depth error under model mismatch). False: the nominal model only."""
    estimator_gain: float = 0.5
    """Fraction of each period's prediction error taken into the disturbance estimate."""
    transom_w_max: float | None = None
    """The soft bound on ``|w|`` [m/s] keeping the transom off the cavity wall (default: 90 % of
    the model's planing onset, Vehicle.planing_onset_w)."""
    max_depth_error: float = 0.1
    """The depth error the OCP sees is clipped to +- this [m] (a reference governor: the
    horizon N Ts = 0.1 s cannot plan a large depth change; docs/mpc.md). inf: no clip."""
    robust: str | None = None
    """None: the nominal MPC. "tighten": the soft transom bound is ``robust_margin`` times
    the certified lower bound of the planing onset over the box ``+-robust_rel`` of (m, L, n,
    V, sigma, Cx0) around the prediction model's vehicle (interval arithmetic,
    :mod:`hssv_casadi.analysis.lpv.onset_bound`). "multistage": a scenario-tree RTI over
    vertices of that box (:mod:`.mpc_multistage`; the tightened bound in every scenario)."""
    robust_rel: float = 0.10
    """The relative half-width of the box of the robust variants."""
    robust_margin: float = 0.9
    """The tightened transom bound as a fraction of the onset's certified lower bound."""

    def __post_init__(self) -> None:
        O._check_int("mpc horizon", self.horizon, 2, 200)
        O._check_period(self.period)
        if self.solver not in SOLVERS:
            raise ParameterError("mpc solver", self.solver, f"one of {SOLVERS}")
        if self.qp not in QP_SOLVERS:
            raise ParameterError("mpc qp solver", self.qp, f"one of {QP_SOLVERS}")
        if not isinstance(self.cascade, (bool, np.bool_)):
            raise ParameterError("mpc cascade", self.cascade, "True or False")
        if self.functions not in FUNCTIONS:
            raise ParameterError("mpc functions", self.functions, f"one of {FUNCTIONS}")
        if not isinstance(self.weights, O.Weights):
            raise ParameterError("mpc weights", self.weights, "a hssv_casadi.control.mpc.Weights")
        if self.model is not None and not isinstance(self.model, Params):
            raise ParameterError("mpc model", self.model, "a hssv_casadi.Params or None")
        if not isinstance(self.offset_free, (bool, np.bool_)):
            raise ParameterError("mpc offset_free", self.offset_free, "True or False")
        g = self.estimator_gain
        if isinstance(g, bool) or not isinstance(g, (int, float)) or not 0.0 < g <= 1.0:
            raise ParameterError("mpc estimator_gain", g, "a number in (0, 1]")
        m = self.max_depth_error
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not m > 0:
            raise ParameterError("mpc max_depth_error", m, "a number > 0 [m] (inf: no clip)")
        z = self.z_ref
        if isinstance(z, bool) or not isinstance(z, (int, float)) or not math.isfinite(z):
            raise ParameterError("mpc z_ref", z, "a finite depth [m]")
        if self.robust not in ROBUST:
            raise ParameterError("mpc robust", self.robust, f"one of {ROBUST}")
        if self.robust is not None:
            r, mg = self.robust_rel, self.robust_margin
            if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0.0 < r < 0.5:
                raise ParameterError("mpc robust_rel", r, "a fraction in (0, 0.5)")
            if isinstance(mg, bool) or not isinstance(mg, (int, float)) or not 0.0 < mg <= 1.0:
                raise ParameterError("mpc robust_margin", mg, "a fraction in (0, 1]")
            if self.transom_w_max is not None:
                raise ParameterError("mpc transom_w_max", self.transom_w_max,
                                     f"None with robust = {self.robust!r} (the robust MPC "
                                     "sets the bound from the onset's certified bound)")
        if self.robust == "multistage" and (self.solver != "rti" or self.qp == "hpipm"):
            raise ParameterError("mpc robust", self.robust, "with solver 'rti' and qp 'piqp' "
                                 "or 'osqp' (the scenario tree is a real-time iteration; its "
                                 "QP is not an OCP of HPIPM's stage structure)")


@dataclass
class Controller:
    """An MPC ready to run: its OCP, its solver and the loop's parameters."""

    options: MpcOptions
    ocp: O.OcpData
    solver: object
    loop_params: Params
    K_in: np.ndarray
    x_t: np.ndarray = None
    d_hat: np.ndarray = None

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Back to the undisturbed trim and a cold solver (before a new run): no warm start,
        multiplier or plan of an earlier run is kept, so a run does not depend on what the
        controller flew before (an MPC sweep's samples, whatever chunk or worker runs them)."""
        self.solver.reset()
        self.d_hat = np.zeros(2)
        self.x_t, v_t = self.ocp.target(self.d_hat)
        self.solver.set_target(self.x_t, v_t, self.d_hat)

    def estimate(self, x6, x1_pred) -> None:
        """Update the disturbance estimate from the prediction error of the last period
        (its w and q rows) and move the target."""
        if not self.options.offset_free or x1_pred is None:
            return
        e = np.asarray(x6, float)[1:3] - np.asarray(x1_pred, float)[1:3]
        if not np.all(np.isfinite(e)):
            return
        self.d_hat = self.d_hat + self.options.estimator_gain * e / self.ocp.Ts
        self.retarget()

    def retarget(self) -> None:
        """Move the target to the current disturbance estimate."""
        self.x_t, v_t = self.ocp.target(self.d_hat)
        self.solver.set_target(self.x_t, v_t, self.d_hat)

    def depth_target(self) -> float:
        """The depth the OCP regulates to now [m] (the trim's)."""
        return float(self.ocp.x_trim[0])

    def first_plan(self, x6) -> np.ndarray:
        """A cold start: the trim everywhere, x_0 = the measurement ``x6`` (6,) [SI, rad]."""
        return O.initial_guess(self.ocp, x6)

    def governed(self, x6) -> tuple[np.ndarray, float]:
        """(the state the OCP sees, its depth offset): the depth error to
        :meth:`depth_target` clipped to +-max_depth_error. The plant does not depend on z
        (only z' does), so this is the same as moving the depth target towards the vehicle."""
        zr, m = self.depth_target(), self.options.max_depth_error
        xs = np.array(x6, float)
        xs[0] = zr + min(max(xs[0] - zr, -m), m)
        return xs, float(x6[0] - xs[0])

    def step(self, x6, plan, first: bool):
        """(plan, command v, Solve) for the (governed) state x6, from the previous plan."""
        s = self.solver
        if isinstance(s, RtiSolver):
            sol = s.solve(x6, plan) if first else s.solve_shifted(x6, plan)
        else:
            guess = plan if first else O.shift(self.ocp, plan)
            sol = s.solve(x6, guess)
            sol.guess = guess
        if sol.ok:
            new = sol.w
        else:
            new = np.array(sol.guess, float)
            new[:O.NX] = x6
        v = O.command(self.ocp, new)
        if not sol.ok:
            v = self.project(x6, v)
        return new, v, sol

    def project(self, x6, v) -> np.ndarray:
        """The command moved onto the OCP's angle and rate limits at the measured state (a
        fallback plan was feasible for its predicted state, not necessarily for this one)."""
        a = self.loop_params.actuators
        b = self.ocp.extra["backoff"]
        dmax = a.delta_max * (1 - b)
        rstep = a.rate_max * (1 - b) / a.omega
        fb = self.K_in @ (x6 - self.x_t)
        c = v + fb
        delta = x6[4:6]
        c = np.clip(c, delta - rstep, delta + rstep)
        c = np.clip(c, -dmax, dmax)
        return c - fb


def make_controller(params: Params, options: MpcOptions | None = None,
                    library_dir=None) -> Controller:
    """The MPC for flying ``params``: its OCP, its solver and the loop's parameters.

    Its vehicle, actuators and disturbance are flown; its K and LADRC are replaced by the
    MPC's loop.

    Parameters
    ----------
    params : Params
        The plant flown (servos ``"limited"`` or ``"ideal"``: the prediction has the lag).
    options : MpcOptions, optional
        Horizon, period [s], solver, QP, weights, depth target [m]; default ``MpcOptions()``.
    library_dir : str or os.PathLike, optional
        The folder of the compiled MPC functions (``options.functions == "compiled"``);
        default ``generated/``.

    Returns
    -------
    Controller
        The MPC, ready for :func:`simulate_mpc`.

    Raises
    ------
    ParameterError
        Options that are not MpcOptions, params that are not Params, or servos without lag.
    LibraryError
        The compiled MPC functions asked for are missing or stale.
    """
    options = options or MpcOptions()
    if not isinstance(options, MpcOptions):
        raise ParameterError("mpc options", options, "a hssv_casadi.control.mpc.MpcOptions")
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    if params.actuators.mode == "no_lag":
        raise ParameterError("Actuators.mode", "no_lag",
                             "'limited' or 'ideal' (the MPC's prediction has the servo lag)")
    model = options.model or params
    K_in = controllers.lqr_rate(model.vehicle).K if options.cascade else np.zeros((2, 6))
    w_soft = options.transom_w_max
    if options.robust is not None:
        w_soft = options.robust_margin * certified_onset(model.vehicle,
                                                         options.robust_rel).lower
    ocp = O.build_ocp(model, N=options.horizon, Ts=options.period, K_in=K_in,
                      z_ref=options.z_ref, weights=options.weights,
                      backoff=CASCADE_BACKOFF if options.cascade else O.LIMIT_BACKOFF,
                      w_soft=w_soft)
    if options.robust == "multistage":
        jac = None
        if options.functions == "compiled":
            jac = load_mpc_functions(library_dir)["hssv_mpc_stage_jac"]
        solver = multistage_solver(ocp, options, stage_jac=jac)
    elif options.solver == "rti":
        jac = None
        if options.functions == "compiled":
            jac = load_mpc_functions(library_dir)["hssv_mpc_stage_jac"]
        solver = RtiSolver(ocp, qp=options.qp, stage_jac=jac)
    else:
        solver = NlpSolver(ocp, solver=options.solver)
    loop_params = dataclasses.replace(params, K=K_in, ladrc=Ladrc(order=params.ladrc.order),
                                      x_ref=tuple(ocp.x_trim), delta_ff=(0.0, 0.0))
    return Controller(options, ocp, solver, loop_params, K_in)


def period_steps(Ts: float, dt: float, t_final: float, record_every,
                 row_bytes: int | None = None) -> tuple:
    """(dt, n_steps, steps a period) of an MPC run with period ``Ts``, checked before any
    work with the simulator's own checks (:mod:`hssv_casadi.runtime.checks`): the horizon
    and step (``step_count``), the period a multiple of dt, t_final a multiple of the period,
    ``record_every`` a positive integer dividing the steps and, with ``row_bytes`` (the bytes
    of one recorded row), the rows it keeps within the memory budget (``record_count``);
    ParameterError naming the field otherwise."""
    dt, n_steps = step_count(dt, t_final, 0.0)
    spp = Ts / dt
    if abs(spp - round(spp)) > 1e-9 * spp or round(spp) < 1:
        raise ParameterError("mpc period", Ts, f"a multiple of dt = {dt:g} s")
    spp = int(round(spp))
    if n_steps % spp:
        raise ParameterError("t_final", t_final, f"a multiple of the MPC period {Ts:g} s")
    record_count(record_every, n_steps, 0 if row_bytes is None else row_bytes)
    # what the loop keeps a period (held command, solve time, flag): within the budget too
    check_budget("t_final", t_final, n_steps // spp, PERIOD_BYTES, "an MPC command log",
                 "a shorter horizon or a longer MPC period")
    return dt, n_steps, spp


def simulate_mpc(params: Params, options: MpcOptions | None = None,
                 config: RunConfig | None = None, *, model=None,
                 controller: Controller | None = None, **run_options) -> SimResult:
    """The MPC in closed loop with the compiled plant, one solve a period.

    Parameters
    ----------
    params : Params
        The plant flown (see :func:`make_controller`).
    options : MpcOptions, optional
        The MPC's settings; default ``MpcOptions()`` (ignored when ``controller`` is given).
    config : RunConfig, optional
        The run, as every path's (:class:`~hssv_casadi.runtime.run_config.RunConfig`):
        ``x0`` (the 4 plant states [z [m], w [m/s], q [rad/s], theta [rad]] or the full
        closed-loop state), ``t_final`` [s] (a multiple of the MPC period), ``dt`` [s] (the
        plant's RK4 step; the period a multiple of it), ``record_every``, ``bounds``. The
        fields that do not apply to this loop are refused: ``t0`` other than 0, a
        ``profile`` (:func:`hssv_casadi.control.mpc.mpc_scheduled.simulate_mpc_profile`
        flies one), ``locate_switches``, ``cavity_memory``, ``servos``.
    model : CompiledModel, optional
        The compiled plant; default :func:`hssv_casadi.load_compiled`.
    controller : Controller, optional
        A controller made by :func:`make_controller` (reused across runs); default made here.
    **run_options
        Fields of :class:`~hssv_casadi.runtime.run_config.RunConfig` overriding
        ``config``'s.

    Returns
    -------
    SimResult
        The run like every run, with ``extra["mpc"]`` (solver, timing, failed solves) and
        ``extra["mpc_commands"]`` (the held decisions, one row a period).

    Raises
    ------
    ParameterError
        Bad options or inputs (before any work), e.g. a period that dt does not divide.
    SimulationDiverged
        The compiled plant left its bounds (``partial`` holds the run so far).
    """
    cfg = RunConfig.of(config, **run_options)
    for name, off in (("t0", cfg.t0 == 0.0), ("profile", cfg.profile is None),
                      ("locate_switches", not cfg.locate_switches),
                      ("cavity_memory", not cfg.cavity_memory), ("servos", cfg.servos is None)):
        if not off:
            raise ParameterError(name, getattr(cfg, name), "its default with the MPC loop "
                                 "(a profile: mpc_scheduled.simulate_mpc_profile)")
    cfg.refuse_sampled("the MPC loop")     # the MPC fed by an estimate: not yet
    x0, t_final, dt = cfg.x0, cfg.t_final, cfg.dt
    record_every, bounds = cfg.record_every, cfg.bounds
    if model is None:
        model = load_compiled()
    ctl = controller or make_controller(params, options)
    dt, n_steps, spp = period_steps(ctl.options.period, dt, t_final, record_every,
                                    8 * (model.nx + model.ns))
    names = model.cl_states
    x = prepare_x0(x0, names)
    bound = bound_vector(names, bounds)
    p = ctl.loop_params.to_vector()
    i_ff = layout.param_names().index(f"delta_ff[{layout.INPUTS[0]}]")
    i_xref = layout.param_names().index(f"x_ref[{layout.FEEDBACK_STATES[0]}]")

    def plant(x, t, v, z_off):
        # the inner loop (cascade) is set to the target, with the governed depth error
        p[i_xref:i_xref + O.NX] = ctl.x_t
        p[i_xref] = ctl.x_t[0] + z_off
        p[i_ff:i_ff + 2] = v
        return model.run_raw(x, p, t0=t, dt=dt, n_steps=spp, record_every=1, bound=bound)

    ctl.reset()
    return run_periods(ctl, model, x, dt=dt, n_periods=n_steps // spp, spp=spp,
                       record_every=record_every, plant=plant,
                       plan=ctl.first_plan(x[:O.NX]), what="under MPC")


def run_periods(ctl: Controller, model, x, *, dt: float, n_periods: int, spp: int,
                record_every: int, plant, plan=None, before=None,
                what: str = "under MPC", observe=None) -> SimResult:
    """The MPC's loop over the compiled plant, shared by :func:`simulate_mpc` and
    :func:`hssv_casadi.control.mpc.mpc_scheduled.simulate_mpc_profile`: at each period ``before(t)`` (if
    given), the governed state, the disturbance estimate, one solve (from ``plan``, or a first
    guess from the first governed state), then ``plant(x, t, v, z_off)`` runs the compiled
    plant ``spp`` steps with the held command and returns its raw run. Refuses (before any
    step) a LADRC order other than the library's, a run the simulator's own check refuses
    (``check_run``: dt against the fastest mode and the reference sinusoid) and servo angles
    of ``x`` beyond the angle limit. Only the rows every ``record_every`` steps are kept.

    Ctrl-C: SIGINT is watched for the length of the loop (:class:`InterruptWatch`) and the
    watch is checked after every solve, so an interrupt a solver caught and turned into a
    status of its own (IPOPT, fatrop) still ends the run with a KeyboardInterrupt, within one
    solve, and is never counted as a failed solve.

    ``observe(x, t, v_prev)`` (optional): the state the MPC is fed at t from the loop's true
    state x and the command of the period before (None at the first): an estimator from the
    measurements (docs/estimation.md §8); default the true state.

    Raises SimulationDiverged (``partial`` the run so far) when the plant leaves its bounds."""
    lp = ctl.loop_params
    if lp.ladrc.order != model.options.ladrc_order:
        raise ParameterError("Ladrc.order", lp.ladrc.order,
                             f"{model.options.ladrc_order}, the library's")
    check_run(lp.to_vector(), dt=dt, t_final=n_periods * spp * dt, t0=0.0,
              ladrc_order=model.options.ladrc_order)
    names = model.cl_states
    check_servo_start(x, names, lp.actuators.delta_max)
    x1_pred = None
    xs, sigs, statuses = [], [], []
    cmds = np.zeros((n_periods, 2))
    times = np.zeros(n_periods)
    ok_flags = np.zeros(n_periods, bool)
    t = 0.0
    r = int(record_every)
    with InterruptWatch() as watch:
        for j in range(n_periods):
            if before is not None:
                before(t)
            fed = x[:O.NX] if observe is None else \
                observe(x, t, cmds[j - 1].copy() if j else None)
            x6, z_off = ctl.governed(fed)
            ctl.estimate(x6, x1_pred)
            if plan is None:
                plan = ctl.first_plan(x6)
            plan, v, sol = ctl.step(x6, plan, first=(j == 0))
            watch.check(sol, t)
            x1_pred = getattr(sol, "x1_pred", None) if sol.ok else None
            times[j] = sol.seconds
            ok_flags[j] = sol.ok
            if not sol.ok and len(statuses) < MAX_FAILURES_KEPT:
                statuses.append((t, sol.status))
            cmds[j] = v
            raw = plant(x, t, v, z_off)
            i0 = (-j * spp) % r      # the first row of this period on the record grid
            if raw.status != 0:
                n_ok = max(raw.fail_step - 1, 0)
                xs.append(raw.x[i0:n_ok + 1:r])
                sigs.append(raw.signals[i0:n_ok + 1:r])
                res = _result(xs, sigs, lp, names, dt, r, cmds[:j + 1], times[:j + 1],
                              ok_flags[:j + 1], statuses, ctl)
                t_fail = t + raw.fail_step * dt
                state = dict(zip(names, (float(v_) for v_ in raw.x_fail)))
                raise SimulationDiverged(t_fail, state,
                                         f"the compiled plant left its bounds {what}",
                                         partial=res if res.time.size > 1 else None)
            last = j == n_periods - 1
            xs.append(raw.x[i0::r] if last else raw.x[i0:-1:r])
            sigs.append(raw.signals[i0::r] if last else raw.signals[i0:-1:r])
            x = raw.x[-1].copy()
            t = (j + 1) * spp * dt
    return _result(xs, sigs, lp, names, dt, r, cmds, times, ok_flags, statuses, ctl)


def _robust_info(ctl) -> dict:
    """The robust variant's entry of ``extra["mpc"]`` (nothing for the nominal MPC)."""
    o = ctl.options
    if o.robust is None:
        return {}
    return {"robust": {"variant": o.robust, "rel": o.robust_rel, "margin": o.robust_margin,
                       "transom_w_max": float(ctl.ocp.w_soft),
                       "scenarios": int(getattr(ctl.solver, "S", 1))}}


def _result(xs, sigs, lp, names, dt, record_every, cmds, times, ok_flags, statuses, ctl):
    """The SimResult of an MPC run from its periods' records."""
    X = np.concatenate(xs)
    S = np.concatenate(sigs)
    time = dt * record_every * np.arange(X.shape[0])
    o = ctl.options
    stats = timing_stats(times, o.period)
    mpc = {"controller": "mpc-cascade" if o.cascade else "mpc", "solver": o.solver,
           "qp": o.qp if o.solver == "rti" else None, "horizon": o.horizon,
           "period_s": o.period, "functions": o.functions if o.solver == "rti" else "symbolic",
           "z_ref_m": o.z_ref, "solves": len(times),
           "failed_solves": int(np.count_nonzero(~np.asarray(ok_flags, bool))),
           "failures": [{"t_s": t, "status": s} for t, s in statuses[:MAX_FAILURES_KEPT]],
           "solve_time_ms": {k: stats.get(k) for k in ("p50", "p95", "p99", "max")},
           "deadline_misses": stats.get("deadline_misses", 0),
           "deadline_miss_rate": stats.get("deadline_miss_rate", 0.0),
           "trim_deg": [math.degrees(v) for v in ctl.ocp.c_trim],
           "offset_free": o.offset_free,
           "final_disturbance_estimate": [float(v) for v in ctl.d_hat],
           **_robust_info(ctl), **cpu_and_clock()}
    commands = np.array(cmds, float).reshape(-1, 2)
    return SimResult(time=time, states=X, signals=S, state_names=tuple(names), params=lp, dt=dt,
                     record_every=record_every,
                     extra={"mpc": mpc, "mpc_commands": commands,
                            "mpc_command_times": o.period * np.arange(commands.shape[0]),
                            "mpc_solve_seconds": np.array(times, float)})
