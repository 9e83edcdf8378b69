"""The one place that builds every named CasADi Function of the project.

Names follow ``hssv_<role>``; each Function has ``name_in``/``name_out``; the C symbol is the
Python lookup key. Physical parameters, K, limits and LADRC settings are the runtime input
``p`` (order :func:`hssv_casadi.base.vectors.param_names`), so changing them needs no recompile.
Only the structural options of :class:`BuildOptions` change the generated C.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca

from ..base import vectors as layout
from ..base.errors import ParameterError
from . import cavity, closed_loop, sampled_law, sensors, vehicle
from .coefficients import derive, derived_size, unpack


#: The LADRC orders the compiled library is built for (BuildOptions.ladrc_order).
BUILT_LADRC_ORDERS = (2,)


@dataclass(frozen=True, kw_only=True)
class BuildOptions:
    """Structural options: these, and only these, change the generated code."""

    ladrc_order: int = 2
    """Relative order p of the LADRC (the LESO has p + 1 states). Only 2 is built: it is the
    order of every shipped design and the only one the compiled loops are tested at (other
    orders were once accepted here but never built or tested)."""
    sim_chunk: int = 100
    """Number of RK4 steps of the exported ``hssv_sim`` Function."""

    def __post_init__(self) -> None:
        if isinstance(self.ladrc_order, bool) or self.ladrc_order not in BUILT_LADRC_ORDERS:
            raise ParameterError("BuildOptions.ladrc_order", self.ladrc_order,
                                 f"one of {BUILT_LADRC_ORDERS} (the orders the library is "
                                 f"built and tested for)")
        if isinstance(self.sim_chunk, bool) or not isinstance(self.sim_chunk, int) \
                or self.sim_chunk < 1:
            raise ParameterError("BuildOptions.sim_chunk", self.sim_chunk, "an integer >= 1")


DEFAULT_OPTIONS = BuildOptions()


def _sym_p() -> ca.SX:
    return ca.SX.sym("p", layout.N_PARAMS)


#: Largest |omega dt/2| of the reference sinusoid for which the step's rotation is exact.
MAX_HALF_PHASE_STEP = 0.01

#: Servo modes with a specialised step: name -> (limits_on, lag_on), as in Params.to_vector.
STEP_MODES: dict[str, tuple[float, float]] = {
    "limited": (1.0, 1.0), "ideal": (0.0, 1.0), "no_lag": (0.0, 0.0),
}


def _rk4_step(name, xcl, t, dt, pd, cd, order, nv, stage_pd=None,
              memory: bool = False, held: bool = False) -> ca.Function:
    """One RK4 step (x_cl, t, dt, pd) -> (x_next, signals at t).

    ``stage_pd = (pd0, pd_half, pd1)``: the profile step (docs/envelope.md §1), whose derived
    coefficients are given at t, t + dt/2 and t + dt (the C loop derives them along the speed
    and cavitation-number profile); inputs (x_cl, t, dt, pd0, pd_half, pd1). With the three
    equal it performs the same operations on the same values as the constant-coefficient step.

    The reference's sin/cos are computed once at t and rotated by omega dt/2 to the later
    stages (one sincos per step instead of ten sin/cos calls). The rotation's sin/cos of
    a = omega dt/2 are Taylor polynomials, exact to rounding for |a| <= MAX_HALF_PHASE_STEP
    (the simulator refuses larger steps).

    ``held``: the step of a sampled controller (docs/sensors.md §4), inputs (x_cl, t, dt, pd,
    u): the servo command u held over the step, the LESO frozen.
    """
    sn, cs = ca.SX.sym("sin_wt"), ca.SX.sym("cos_wt")
    zd = ca.SX.sym("z_delayed")
    u_held = ca.SX.sym("u", len(layout.INPUTS))
    if held:
        cl_held = ca.Function(name + "_rhs", [xcl, t, sn, cs, pd, u_held],
                              list(closed_loop.closed_loop(xcl, ca.DM.zeros(nv, 1), t, cd, order,
                                                           phase=(sn, cs), held_cmd=u_held)))
    elif memory:
        cl_mem = ca.Function(name + "_rhs", [xcl, t, sn, cs, pd, zd],
                             list(closed_loop.closed_loop(xcl, ca.DM.zeros(nv, 1), t, cd, order,
                                                          phase=(sn, cs), z_delayed=zd)))
        zds = [ca.SX.sym(f"z_delayed{i}") for i in range(3)]
    else:
        cl_phase = ca.Function(name + "_rhs", [xcl, t, sn, cs, pd],
                               list(closed_loop.closed_loop(xcl, ca.DM.zeros(nv, 1), t, cd,
                                                            order, phase=(sn, cs))))
    om = cd.exo["r_sin_omega"]
    s0, c0 = ca.sin(om * t), ca.cos(om * t)
    a = om * 0.5 * dt
    a2 = a * a
    # truncation below a^8/8! = 6e-21 relative for |a| <= 0.01: exact in double precision
    # (multiplications by reciprocal constants: CasADi would emit a division for "/ 6.0")
    sh = a * (1.0 - a2 * (1 / 6) * (1.0 - a2 * (1 / 20) * (1.0 - a2 * (1 / 42))))
    ch = 1.0 - a2 * 0.5 * (1.0 - a2 * (1 / 12) * (1.0 - a2 * (1 / 30) * (1.0 - a2 * (1 / 56))))
    s1, c1 = s0 * ch + c0 * sh, c0 * ch - s0 * sh
    s2, c2 = s1 * ch + c1 * sh, c1 * ch - s1 * sh
    stage_phase = {0: (s0, c0), 1: (s1, c1), 2: (s2, c2)}

    pds = (pd, pd, pd) if stage_pd is None else stage_pd

    def f_step(xx, tt, stage):
        ph = stage_phase[stage]
        if held:
            return cl_held(xx, tt, ph[0], ph[1], pds[stage], u_held)
        if memory:
            return cl_mem(xx, tt, ph[0], ph[1], pds[stage], zds[stage])
        return cl_phase(xx, tt, ph[0], ph[1], pds[stage])

    x_next, sig0 = rk4(f_step, xcl, t, dt)
    # common subexpressions (e.g. the planing force of the first stage, used by the dynamics
    # and by the signals) evaluated once
    x_next, sig0 = ca.cse([x_next, sig0])
    if held:
        return ca.Function(name, [xcl, t, dt, pd, u_held], [x_next, sig0],
                           ["x_cl", "t", "dt", "pd", "u"], ["x_next", "signals"])
    if memory and stage_pd is not None:
        return ca.Function(name, [xcl, t, dt, *stage_pd, *zds], [x_next, sig0],
                           ["x_cl", "t", "dt", "pd0", "pd_half", "pd1", "z_delayed0",
                            "z_delayed_half", "z_delayed1"], ["x_next", "signals"])
    if memory:
        return ca.Function(name, [xcl, t, dt, pd, *zds], [x_next, sig0],
                           ["x_cl", "t", "dt", "pd", "z_delayed0", "z_delayed_half",
                            "z_delayed1"], ["x_next", "signals"])
    if stage_pd is not None:
        return ca.Function(name, [xcl, t, dt, *stage_pd], [x_next, sig0],
                           ["x_cl", "t", "dt", "pd0", "pd_half", "pd1"],
                           ["x_next", "signals"])
    return ca.Function(name, [xcl, t, dt, pd], [x_next, sig0],
                       ["x_cl", "t", "dt", "pd"], ["x_next", "signals"])


def rk4(f, x, t, dt):
    """One classical RK4 step of x' = f(x, t, stage) (stage 0: t, 1: t + dt/2, 2: t + dt);
    returns (x_next, the first stage's extras)."""
    k1, extra = f(x, t, 0)
    k2, _ = f(x + 0.5 * dt * k1, t + 0.5 * dt, 1)
    k3, _ = f(x + 0.5 * dt * k2, t + 0.5 * dt, 1)
    k4, _ = f(x + dt * k3, t + dt, 2)
    return x + dt * (1 / 6) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), extra


@lru_cache(maxsize=8)
def build(options: BuildOptions = DEFAULT_OPTIONS) -> dict[str, ca.Function]:
    """All exported Functions, keyed by name (built in milliseconds, cached)."""
    order = options.ladrc_order
    nx, nu = len(layout.PLANT_STATES), len(layout.INPUTS)
    ncl = len(layout.cl_states(order))
    nv = len(layout.CL_INPUTS)
    npd = derived_size(order)
    fns: dict[str, ca.Function] = {}

    p = _sym_p()
    pd_of_p = derive(p, order)
    fns["hssv_derive"] = ca.Function("hssv_derive", [p], [pd_of_p], ["p"], ["pd"])

    x = ca.SX.sym("x", nx)
    u = ca.SX.sym("u", nu)
    c = unpack(pd_of_p, order)
    xdot = vehicle.plant_rhs(x, u, c)
    fns["hssv_plant_rhs"] = ca.Function("hssv_plant_rhs", [x, u, p], [xdot],
                                        ["x", "u", "p"], ["x_dot"])
    fns["hssv_plant_jac"] = ca.Function("hssv_plant_jac", [x, u, p],
                                        [ca.jacobian(xdot, x), ca.jacobian(xdot, u)],
                                        ["x", "u", "p"], ["A", "B"])
    # dx'/dFp of the plant (the planing force's column, for the Lur'e form); not exported to C
    fns["hssv_planing_column"] = ca.Function(
        "hssv_planing_column", [p], [ca.vertcat(0.0, c.planing_per_newton, 0.0)],
        ["p"], ["dxdot_dFp"])
    w = ca.SX.sym("w")
    fns["hssv_planing"] = ca.Function("hssv_planing", [w, p],
                                      [cavity.planing_force(w, c.planing),
                                       cavity.immersion(w, c.planing)],
                                      ["w", "p"], ["Fp", "h"])

    xcl = ca.SX.sym("x_cl", ncl)
    v = ca.SX.sym("v", nv)
    t = ca.SX.sym("t")
    dt = ca.SX.sym("dt")
    pd = ca.SX.sym("pd", npd)
    cd = unpack(pd, order)

    # The closed loop on pd, built once on pure symbols (its exact d(cmd)/dt needs them) and
    # inlined into every RK4 stage; the public form takes p.
    cl_pd = ca.Function("hssv_cl_pd", [xcl, v, t, pd],
                        list(closed_loop.closed_loop(xcl, v, t, cd, order)),
                        ["x_cl", "v", "t", "pd"], ["x_cl_dot", "signals"])
    xdot_cl, sig = cl_pd(xcl, v, t, pd_of_p)
    fns["hssv_cl_rhs"] = ca.Function("hssv_cl_rhs", [xcl, v, t, p], [xdot_cl, sig],
                                     ["x_cl", "v", "t", "p"], ["x_cl_dot", "signals"])
    fns["hssv_cl_jac"] = ca.Function("hssv_cl_jac", [xcl, v, t, p],
                                     [ca.jacobian(xdot_cl, xcl), ca.jacobian(xdot_cl, v)],
                                     ["x_cl", "v", "t", "p"], ["A_cl", "B_cl"])

    step_pd = _rk4_step("hssv_step_pd", xcl, t, dt, pd, cd, order, nv)
    fns["hssv_step_pd"] = step_pd
    # The same step with the servo mode fixed at code generation: the C loop picks the one
    # that matches p (same signature, same results, fewer instructions).
    for mode, (limits_on, lag_on) in STEP_MODES.items():
        fixed = dataclasses.replace(cd, limits_on=limits_on, lag_on=lag_on)
        name = f"hssv_step_pd_{mode}"
        fns[name] = _rk4_step(name, xcl, t, dt, pd, fixed, order, nv)
    # The profile step: coefficients given at the three RK4 stage times (docs/envelope.md §1).
    pd_half, pd1 = ca.SX.sym("pd_half", npd), ca.SX.sym("pd1", npd)
    fns["hssv_step_prof"] = _rk4_step("hssv_step_prof", xcl, t, dt, pd, cd, order, nv,
                                      stage_pd=(pd, pd_half, pd1))
    # The step with the cavity's memory: the cavitator's depth one delay before each stage
    # time is an input (the C loop interpolates its history; docs/envelope.md §5).
    fns["hssv_step_mem"] = _rk4_step("hssv_step_mem", xcl, t, dt, pd, cd, order, nv,
                                     memory=True)
    # ... and both: the memory along a profile (the delay follows the distance travelled)
    fns["hssv_step_prof_mem"] = _rk4_step("hssv_step_prof_mem", xcl, t, dt, pd, cd, order, nv,
                                          stage_pd=(pd, pd_half, pd1), memory=True)
    # The sampled loop (docs/sensors.md §4): the step with the servo command held (and its
    # servo modes), the noise-free measurement of every channel with the reference at a sample,
    # and the generic controller-only Function.
    fns["hssv_step_held"] = _rk4_step("hssv_step_held", xcl, t, dt, pd, cd, order, nv,
                                      held=True)
    for mode, (limits_on, lag_on) in STEP_MODES.items():
        fixed = dataclasses.replace(cd, limits_on=limits_on, lag_on=lag_on)
        name = f"hssv_step_held_{mode}"
        fns[name] = _rk4_step(name, xcl, t, dt, pd, fixed, order, nv, held=True)
    fns["hssv_meas"] = _measurement_function(xcl, t, pd, cd, order, nv)
    fns["hssv_ctrl_linear"] = sampled_law.function()
    xn_p, s_p = step_pd(xcl, t, dt, pd_of_p)
    fns["hssv_step"] = ca.Function("hssv_step", [xcl, t, dt, p], [xn_p, s_p],
                                   ["x_cl", "t", "dt", "p"], ["x_next", "signals"])

    # N steps in one call: accumulate [x_cl; t] and feed dt and pd every step.
    xt = ca.SX.sym("xt", ncl + 1)
    xn, sg = step_pd(xt[:ncl], xt[ncl], dt, pd)
    acc = ca.Function("hssv_sim_step", [xt, dt, pd], [ca.vertcat(xn, xt[ncl] + dt), sg],
                      ["xt", "dt", "pd"], ["xt_next", "signals"])
    n = options.sim_chunk
    chained = acc.mapaccum("hssv_sim_acc", n)
    x0m = ca.MX.sym("x0", ncl)
    t0m = ca.MX.sym("t0")
    dtm = ca.MX.sym("dt")
    pm = ca.MX.sym("p", layout.N_PARAMS)
    pdm = fns["hssv_derive"](pm)
    xts, sigs = chained(ca.vertcat(x0m, t0m), ca.repmat(dtm, 1, n), ca.repmat(pdm, 1, n))
    # Wrapped in an explicitly named Function: mapaccum may rename its result for some N.
    fns["hssv_sim"] = ca.Function("hssv_sim", [x0m, t0m, dtm, pm], [xts[:ncl, :], sigs],
                                  ["x0", "t0", "dt", "p"], ["X", "signals"])
    return fns


def _measurement_function(xcl, t, pd, cd, order, nv) -> ca.Function:
    """``hssv_meas``: (x_cl, t, u, pd, imu_arm) -> (y of every channel of
    :data:`~hssv_casadi.model.sensors.CHANNELS`, r = [r(t), r'(t)]), noise-free, with the
    command u held (x' of the accelerometer with it and the disturbance at t)."""
    u = ca.SX.sym("u", len(layout.INPUTS))
    arm = ca.SX.sym("imu_arm")
    nx = len(layout.PLANT_STATES)
    x_cl_dot, _ = closed_loop.closed_loop(xcl, ca.DM.zeros(nv, 1), t, cd, order, held_cmd=u)
    y = sensors.measurement(sensors.CHANNELS, xcl[:nx], xcl[nx:nx + 2], x_cl_dot[:nx],
                            V=cd.V, g=cd.gravity[0], imu_arm=arm)
    r = closed_loop.reference_derivatives(t, cd, 2)
    return ca.Function("hssv_meas", [xcl, t, u, pd, arm], [y, ca.vertcat(*r)],
                       ["x_cl", "t", "u", "pd", "imu_arm"], ["y", "r"])


def plant_rhs(params) -> ca.Function:
    """``hssv_plant_rhs`` with the numeric parameters of ``params`` embedded.

    The plant's right-hand side (x[4], u[2]) -> x'[4], in
    :data:`~hssv_casadi.base.vectors.PLANT_STATES` / :data:`~hssv_casadi.base.vectors.INPUTS`
    order: x = [z [m], w [m/s], q [rad/s], theta [rad]], u = [delta_c, delta_f] [rad].

    Parameters
    ----------
    params : Params
        The parameters whose numeric vector (:meth:`Params.to_vector`) is embedded.

    Returns
    -------
    casadi.Function
        ``hssv_plant_rhs`` with inputs ``x``, ``u`` and output ``x_dot``
        ([m/s, m/s^2, rad/s^2, rad/s]).

    Examples
    --------
    >>> import hssv_casadi as hc
    >>> f = hc.plant_rhs(hc.Params())
    >>> round(float(f([0.0, 0.0, 0.0, 0.0], [0.0, 0.0])[1]), 12)   # gravity only accelerates w
    9.81
    """
    f = build()["hssv_plant_rhs"]
    x = ca.SX.sym("x", len(layout.PLANT_STATES))
    u = ca.SX.sym("u", len(layout.INPUTS))
    return ca.Function("hssv_plant_rhs", [x, u], [f(x, u, params.to_vector())],
                       ["x", "u"], ["x_dot"])
