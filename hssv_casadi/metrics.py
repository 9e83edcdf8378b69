"""The numbers every simulation reports (docs/model.md §9).

Per actuator: peak |delta| and |delta'| (applied), and the time spent at each limit, where
"at the angle limit" means the command exceeds delta_max (it is clipped, or would be with
ideal actuators) and "at the rate limit" means the rate demand exceeds rate_max. With ideal
actuators these times say how long the loop asks for more than the nominal limits.
Plus: peak |Fp|, time in planing contact (h' > 0), final depth error z(T) (the depth
reference is 0), and the 2 % settling time of z.
"""

from __future__ import annotations

import math

import numpy as np

from . import layout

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


def summarize(res) -> dict:
    """Metrics of a :class:`~hssv_casadi.runtime.results.SimResult` as a JSON-ready dict (SI, and
    degrees where the key says so)."""
    a = res.params.actuators
    step = res.dt * res.record_every
    out: dict = {"actuator_mode": a.mode, "delta_max_deg": math.degrees(a.delta_max),
                 "rate_max_deg_s": math.degrees(a.rate_max)}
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
    out["final_depth_error_m"] = float(z[-1])
    out["settling_time_s"] = settling_time(res.time, z)
    out["t_final_s"] = float(res.time[-1])
    out["dt_s"] = res.dt
    return out
