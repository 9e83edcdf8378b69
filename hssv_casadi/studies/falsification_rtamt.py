"""The independent check of the worst-case search's robustness: the spec's STL formula
(:meth:`~hssv_casadi.studies.falsification_spec.Spec.formula`) evaluated on one trajectory by
``rtamt``'s discrete-time offline monitor (docs/falsification.md §2). Its own module so that
``hssv`` does not import rtamt (0.8 s) for every command; the tests and benchmarks do."""

from __future__ import annotations

import numpy as np
import rtamt

from ..model.params import Params
from .falsification_spec import W_FLOOR, Spec


def signals(spec: Spec, sim, params: Params) -> dict[str, np.ndarray]:
    """The spec's normalised signals of one trajectory (a :class:`SimResult`), by name."""
    w = np.abs(sim.w)
    out = {"time": np.asarray(sim.time, float),
           "lw": np.log10(np.fmax(w, W_FLOOR) / spec.w_divergence),
           "wn": w / params.vehicle.planing_onset_w,
           "an": np.fmax(np.abs(sim.delta_c), np.abs(sim.delta_f)) / params.actuators.delta_max,
           "rn": np.fmax(np.abs(sim.delta_c_rate), np.abs(sim.delta_f_rate))
                 / params.actuators.rate_max}
    r = float(sim.summary["final_depth_setpoint_m"])
    out["en"] = np.abs(np.asarray(sim.z, float) - r) / spec.settle_tol
    return out


def rtamt_robustness(spec: Spec, sim, params: Params) -> float:
    """The spec's robustness at t = 0 on one trajectory, computed by ``rtamt``'s discrete-time
    offline monitor (the independent check of :func:`robustness`)."""
    sig = signals(spec, sim, params)
    t = sig["time"]
    dt = float(t[1] - t[0])
    mon = rtamt.StlDiscreteTimeOfflineSpecification()
    for name in ("lw", "wn", "an", "rn", "en"):
        mon.declare_var(name, "float")
    mon.set_sampling_period(dt, "s", 0.01)
    mon.spec = spec.formula(float(t[-1] - t[0]))
    mon.parse()
    # rtamt reads the time axis in units of the sampling period: k * dt exactly
    trace = {"time": (np.arange(t.size) * dt).tolist()}
    trace.update({k: v.tolist() for k, v in sig.items() if k != "time"})
    return float(mon.evaluate(trace)[0][1])
