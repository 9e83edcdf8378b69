"""The Python-hosted sampled loop: the plant with its servos over one controller period, and a
short loop calling the controller and that plant in CasADi's VM (docs/flight-code.md §3).

The plant period ``hssv_plant_period`` (x_f[6], u[2], p) -> x_f at the next sample is
``n_sub`` RK4 steps of the project's rigid body with the planing force (``vehicle.plant_rhs``)
and the servos with both limits (``actuators.servo``), the command held over the period; the
same Function generated as C is what the C harness flies (``flight.harness``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model import actuators, vehicle
from ..model.coefficients import derive, unpack
from ..model.functions import rk4
from ..model.params import Params

#: The plant step of the project's loops [s] (RunConfig.dt).
PLANT_DT = 1.0e-4


def substeps(period: float, dt: float = PLANT_DT) -> int:
    """RK4 steps a period; the period must be a multiple of dt (to 1e-9 relative)."""
    n = round(period / dt)
    if n < 1 or abs(n * dt - period) > 1e-9 * period:
        raise ParameterError("period", period, f"a multiple of the plant step dt = {dt:g} s")
    return int(n)


def plant_period_function(period: float, dt: float = PLANT_DT) -> ca.Function:
    """``hssv_plant_period``: (x_f[6], u[2], p) -> x_f after ``period`` s, RK4 at ``dt``."""
    n = substeps(period, dt)
    nf, nu = len(layout.FEEDBACK_STATES), len(layout.INPUTS)
    xf = ca.SX.sym("x_f", nf)
    u = ca.SX.sym("u", nu)
    p = ca.SX.sym("p", layout.N_PARAMS)
    # the coefficients from p once, as the compiled loops derive them once a run
    pd = ca.SX.sym("pd", derive(ca.SX.sym("p0", layout.N_PARAMS), 2).numel())
    c = unpack(pd, 2)
    x, delta = xf[:4], xf[4:]
    _, rate = actuators.servo(delta, u, c)
    applied = actuators.select(c.lag_on, delta, u)
    rhs = ca.Function("rhs", [xf, u, pd], [ca.vertcat(vehicle.plant_rhs(x, applied, c),
                                                      actuators.select(c.lag_on, rate,
                                                                       ca.DM.zeros(nu, 1)))])
    step_x = ca.SX.sym("x", nf)
    one, _ = rk4(lambda xx, tt, stage: (rhs(xx, u, pd), None), step_x, 0.0, dt)
    # one RK4 step generated once and called n times (MX), the coefficients derived once
    step = ca.Function("hssv_plant_rk4", [step_x, u, pd], [one])
    xm, um, pm = ca.MX.sym("x_f", nf), ca.MX.sym("u", nu), ca.MX.sym("p", layout.N_PARAMS)
    derive_fn = ca.Function("hssv_plant_derive", [p], [derive(p, 2)])
    pdm = derive_fn(pm)
    acc = xm
    for _ in range(n):
        acc = step(acc, um, pdm)
    return ca.Function("hssv_plant_period", [xm, um, pm], [acc],
                       ["x_f", "u", "p"], ["x_f_next"])


@dataclass(frozen=True)
class SampledRun:
    """A sampled loop's trajectory: the samples' times [s], states x_f [SI, rad], commands
    u [rad] held from each sample, and the controller states."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    xhat: np.ndarray


def reference(k: int, period: float, step: float, step_time: float) -> np.ndarray:
    """[r, r'] at sample k: a depth step of ``step`` m at ``step_time`` s (r' = 0)."""
    return np.array([step if k * period >= step_time - 1e-12 * period else 0.0, 0.0])


def fly_sampled(design, params: Params, x0, n_periods: int, *, step: float = 0.0,
                step_time: float = 0.0, dt: float = PLANT_DT, xhat0=None) -> SampledRun:
    """The loop in CasADi's VM: at each sample y = h(x_f), u, xhat <- controller, then the
    plant period with u held. The same sequence as the C harness (codegen/flight/harness.c).
    ``xhat0``: the controller's initial state (default the design's, ``design.xhat0``)."""
    plant = plant_period_function(design.period, dt)
    measure = design.measurement()
    p = params.to_vector()
    pc = design.pc
    x = np.asarray(x0, float).copy()
    xh = np.array(design.xhat0 if xhat0 is None else xhat0, float)
    ts, xs, us, xhs = [], [], [], []
    for k in range(n_periods):
        y = np.array(measure(x)).ravel()
        r = reference(k, design.period, step, step_time)
        u, xh_next = design.fn(y, r, xh, pc)
        u = np.array(u).ravel()
        ts.append(k * design.period)
        xs.append(x.copy())
        us.append(u)
        xhs.append(xh.copy())
        x = np.array(plant(x, u, p)).ravel()
        xh = np.array(xh_next).ravel()
    return SampledRun(np.array(ts), np.array(xs), np.array(us), np.array(xhs))
