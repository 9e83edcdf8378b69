"""The numbers every simulation reports (docs/model.md §9).

Per actuator: peak |delta| and |delta'| (applied), and the time spent at each limit, where
"at the angle limit" means the command exceeds delta_max (it is clipped, or would be with
ideal actuators) and "at the rate limit" means the rate demand exceeds rate_max. With ideal
actuators these times say how long the loop asks for more than the nominal limits.
Plus: peak |Fp|, time in planing contact (h' > 0), the final depth z(T) and the final depth
error z(T) - z_set(T) against the depth set point (:func:`depth_setpoint`; NaN where the loop
has none), and the 2 % settling time of z.
"""

from __future__ import annotations

import math

import numpy as np

from ..base import vectors as layout

SETTLING_FRACTION = 0.02
SETTLING_FLOOR_M = 1.0e-3


def _time_where(mask: np.ndarray, step: float) -> float:
    return float(np.count_nonzero(mask[:-1]) * step) if mask.size > 1 else 0.0


def settling_time(time: np.ndarray, z: np.ndarray, final: float | None = None) -> float:
    """Last time |z - z_final| is outside max(2 % of |z0 - z_final|, 1 mm); NaN if z is
    still outside in the last 5 % of the run (not settled)."""
    zf = z[-1] if final is None else final
    band = max(SETTLING_FRACTION * abs(z[0] - zf), SETTLING_FLOOR_M)
    outside = np.nonzero(np.abs(z - zf) > band)[0]
    if outside.size == 0:
        return 0.0
    t_last = float(time[min(outside[-1] + 1, time.size - 1)])
    if t_last > time[0] + 0.95 * (time[-1] - time[0]):
        return math.nan
    return t_last


def depth_setpoint(p, t: float, knots=None) -> float:
    """The depth the loop of raw parameter vector ``p`` regulates to at time ``t`` [m]
    (docs/model.md §9): the state feedback's x_ref[z] (interpolated over the knot table
    ``knots`` = (times, vectors) along a profile); with the LADRC on and its output the depth
    alone (Y = c z), its reference r(t) / c (the LESO drives Y to r); NaN for a LADRC on
    another output with a non-zero reference or set point (the depth is then not set)."""
    names = layout.param_names()
    ix = {k: names.index(k) for k in ("x_ref[z]", "ladrc_on", "r_step", "r_step_time",
                                      "r_sin_amp", "r_sin_omega")}
    if knots is not None:
        times, vecs = knots
        times = np.asarray(times, float)
        vecs = np.atleast_2d(np.asarray(vecs, float))
        p = vecs[max(int(np.searchsorted(times, t, side="right")) - 1, 0)]
        z_ref = float(np.interp(t, times, vecs[:, ix["x_ref[z]"]]))
    else:
        z_ref = float(p[ix["x_ref[z]"]])
    if p[ix["ladrc_on"]] <= 0.5:
        return z_ref
    r = (p[ix["r_step"]] if t >= p[ix["r_step_time"]] else 0.0) \
        + p[ix["r_sin_amp"]] * math.sin(p[ix["r_sin_omega"]] * t)
    cy = np.array([p[names.index(f"c_y[{s}]")] for s in layout.FEEDBACK_STATES])
    if cy[0] != 0.0 and not np.any(cy[1:]):
        return float(r / cy[0])
    no_reference = p[ix["r_step"]] == 0.0 and p[ix["r_sin_amp"]] == 0.0
    return 0.0 if no_reference and z_ref == 0.0 else math.nan


def summarize(res) -> dict:
    """Metrics of a :class:`~hssv_casadi.runtime.results.SimResult` as a JSON-ready dict (SI, and
    degrees where the key says so)."""
    a = res.params.actuators
    step = res.dt * res.record_every
    out: dict = {"actuator_mode": a.mode, "delta_max_deg": math.degrees(a.delta_max),
                 "rate_max_deg_s": math.degrees(a.rate_max), "servo_omega_rad_s": a.omega}
    for name in layout.INPUTS:
        ang = res.signal(name)
        rate = res.signal(f"{name}_rate")
        cmd = res.signal(f"{name}_cmd")
        demand = res.signal(f"{name}_rate_demand")
        out[name] = {
            "peak_deg": math.degrees(float(np.max(np.abs(ang)))),
            "peak_rate_deg_s": math.degrees(float(np.max(np.abs(rate)))),
            "time_at_angle_limit_s": _time_where(np.abs(cmd) > a.delta_max, step),
            "time_at_rate_limit_s": _time_where(np.abs(demand) > a.rate_max, step),
        }
    h = res.signal("immersion")
    z = res.state("z")
    out["peak_planing_force_N"] = float(np.max(np.abs(res.signal("planing_force"))))
    out["time_in_planing_s"] = _time_where(h > 0.0, step)
    out["peak_abs_w_m_s"] = float(np.max(np.abs(res.state("w"))))
    table = (res.extra or {}).get("knot_table")
    knots = None if table is None else (table.times, table.vectors())
    out["final_depth_m"] = float(z[-1])
    out["final_depth_setpoint_m"] = depth_setpoint(res.params.to_vector(), float(res.time[-1]),
                                                   knots)
    out["final_depth_error_m"] = float(z[-1]) - out["final_depth_setpoint_m"]
    out["settling_time_s"] = settling_time(res.time, z)
    out["t_final_s"] = float(res.time[-1])
    out["dt_s"] = res.dt
    return out
