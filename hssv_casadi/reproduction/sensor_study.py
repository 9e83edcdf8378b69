"""The sensor-suite study of ``make reproduce`` (docs/estimation.md §7): which suite and rate
each design needs.

Grid: suites (depth; + pitch; + gyro; + accelerometer) x controller rates (100, 200, 500,
1000 Hz) x noise levels (multiples of the default noise densities of docs/sensors.md §2), for
each design with its steady-state Kalman filter (the LADRC with its LESO): the linear analysis
(stable or not, fin-rate and fin-angle RMS from the discrete Lyapunov equation, the estimate's
sigma of w). On a subset (noise level 1) the nonlinear sampled runs with both servo limits and
planing, from the paper's 5 cm offset, 2 s: stable, RMS and peak fin rate, time at the rate
limit, final depth error, planing contacts (the compiled loop for the affine filters, the
Python-hosted loop for the LADRC, whose 9 states the compiled law does not hold). And the
certified region's shrinkage: the sampled output-feedback certificate's depth intercept over
the full-state continuous certificate's (docs/saturation.md §4), where the solver gives a
checked one.

"Needs": the first (suite, rate) in the order of the grid (fewer sensors first, then lower
rate) whose nonlinear run is stable without planing contact, spends under
:data:`RATE_LIMIT_SHARE` of the run at the rate limit, and whose linear fin-rate RMS is below a
third of the rate limit (the noise alone leaves 3 sigma of authority).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis.sampled.loop_analysis import loop_noise
from ..analysis.sampled.sampled_certificate import certify_sampled
from ..analysis.saturation.saturated_loop import saturated_loop
from ..analysis.saturation.saturation_lmi import certify
from ..base.errors import CertificateError, HssvError, SimulationDiverged
from ..control import controllers
from ..control.estimation.output_feedback import compiled, output_feedback
from ..control.estimation.sampled_loop import simulate_sampled
from ..model import sensors
from ..model.params import Params

SUITES = ("depth", "depth+pitch", "depth+pitch+q", "depth+pitch+q+accel")
RATES = (100.0, 200.0, 500.0, 1000.0)
NOISE_LEVELS = (0.5, 1.0, 2.0)
DESIGNS = ("pp", "pp-slow", "lqr-rate", "paper-k", "sat-lmi", "ladrc")
#: Share of a run at the rate limit above which a suite does not suffice.
RATE_LIMIT_SHARE = 0.05
X0 = (0.05, 0.0, 0.0, 0.0)
T_FINAL = 2.0
#: Cases of the certified region's shrinkage (design, suite, rate).
CERT_CASES = (("pp-slow", "depth+pitch+q", 200.0), ("pp-slow", "depth", 1000.0),
              ("lqr-rate", "depth+pitch+q", 1000.0), ("sat-lmi", "depth+pitch+q", 1000.0))


@dataclass(frozen=True)
class SensorStudy:
    """The study's results.

    Attributes
    ----------
    linear : dict
        (design, suite, rate, level) -> {"stable", "fin_rate_rms_deg_s", "fin_angle_rms_deg",
        "sigma_w_m_s"}.
    runs : dict
        (design, suite, rate) -> the nonlinear run's metrics (or {"diverged_at_s": t}).
    certificates : dict
        (design, suite, rate) -> {"z_sampled_m", "z_full_state_m", "shrinkage"} or
        {"failure": message}.
    needs : dict
        design -> (suite, rate) or None (no suite of the grid suffices).
    rates, suites, levels, designs : tuple
        The grid.
    """

    linear: dict
    runs: dict
    certificates: dict
    needs: dict
    rates: tuple = RATES
    suites: tuple = SUITES
    levels: tuple = NOISE_LEVELS
    designs: tuple = DESIGNS
    rate_max_deg_s: float = field(default=600.0)


def scaled_suite(name: str, rate: float, level: float) -> sensors.SensorSuite:
    """The default suite ``name`` at ``rate`` with every noise density times ``level``."""
    base = sensors.suite(name, rate_hz=rate)
    over = {c.name: {"noise_density": c.noise_density * level} for c in base.channels}
    return sensors.suite(name, rate_hz=rate, **over)


def _metrics(t, rate, demand, planing, z, rate_max, dt) -> dict:
    rate_deg = np.degrees(rate)
    return {"fin_rate_rms_deg_s": float(np.sqrt(np.mean(rate_deg ** 2))),
            "fin_rate_peak_deg_s": float(np.max(np.abs(rate_deg))),
            "time_at_rate_limit_s": float(np.sum(np.abs(demand) > rate_max) * dt),
            "final_depth_error_m": float(z[-1]),
            "planing_time_s": float(np.sum(planing != 0.0) * dt),
            "t_final_s": float(t)}


def _run(model, ctrl, params) -> dict:
    rmax = params.actuators.rate_max
    dt = 1e-4
    if ctrl.linear is not None and ctrl.linear.nxc <= 8:
        try:
            r = model.simulate(params, x0=list(X0), t_final=T_FINAL, dt=dt, sensors=ctrl.suite,
                               controller=compiled(ctrl), noise_seed=1, noise_run=0)
        except SimulationDiverged as exc:
            return {"diverged_at_s": float(exc.time_s)}
        return _metrics(r.time[-1], r.signal("delta_f_rate"), r.signal("delta_f_rate_demand"),
                        r.signal("planing_force"), r.state("z"), rmax, dt)
    run = simulate_sampled(ctrl, params, x0=X0, t_final=T_FINAL, dt=dt, seed=1, run=0)
    if run.diverged:
        return {"diverged_at_s": float(run.t[-1])}
    return _metrics(run.t[-1], run.signal("delta_f_rate"), run.signal("delta_f_rate_demand"),
                    run.signal("planing_force"), run.x[:, 0], rmax, dt)


def sensor_study(model, *, designs=DESIGNS, suites=SUITES, rates=RATES, levels=NOISE_LEVELS,
                 run_cases=None, cert_cases=CERT_CASES) -> SensorStudy:
    """Compute the study (module docstring). ``run_cases``: the (design, suite, rate) of the
    nonlinear runs (default all of the grid at noise level 1)."""
    params = Params()
    a = params.actuators
    ctrls = {d: controllers.by_name(d, params.vehicle) for d in designs}
    linear = {}
    for d in designs:
        for s in suites:
            for rate in rates:
                for lv in levels:
                    c = output_feedback(ctrls[d], scaled_suite(s, rate, lv), "kf", params)
                    ln = loop_noise(c.plant, c.linear, a.omega)
                    linear[(d, s, rate, lv)] = {
                        "stable": bool(ln.spectral_radius < 1.0),
                        "fin_rate_rms_deg_s": math.degrees(ln.fin_rate_rms),
                        "fin_angle_rms_deg": math.degrees(ln.fin_angle_rms),
                        "sigma_w_m_s": c.kalman.std("w")}
    cases = run_cases if run_cases is not None else [(d, s, r) for d in designs for s in suites
                                                     for r in rates]
    runs = {}
    for d, s, rate in cases:
        c = output_feedback(ctrls[d], scaled_suite(s, rate, 1.0), "kf", params)
        runs[(d, s, rate)] = _run(model, c, ctrls[d].params(params))
    certs = {}
    for d, s, rate in cert_cases:
        if d not in ctrls:
            continue
        c = output_feedback(ctrls[d], scaled_suite(s, rate, 1.0), "kf", params)
        try:
            full = certify(saturated_loop(ctrls[d].params(params), name=d), planing="slab",
                           objective="logdet").intercepts()["z"]
            cert = certify_sampled(c.plant, c.linear, omega=a.omega, delta_max=a.delta_max,
                                   rate_max=a.rate_max, w_onset=params.vehicle.planing_onset_w)
            z = cert.intercepts()["z"]
            certs[(d, s, rate)] = {"z_sampled_m": z, "z_full_state_m": full,
                                   "shrinkage": z / full}
        except (CertificateError, HssvError) as exc:
            certs[(d, s, rate)] = {"failure": f"{type(exc).__name__}: {exc}"[:160]}
    needs = {}
    rmax = math.degrees(a.rate_max)
    for d in designs:
        needs[d] = None
        for s in suites:
            for rate in rates:
                run = runs.get((d, s, rate))
                lin = linear.get((d, s, rate, 1.0))
                if run is None or lin is None or "diverged_at_s" in run:
                    continue
                ok = lin["stable"] and lin["fin_rate_rms_deg_s"] < rmax / 3 \
                    and run["planing_time_s"] == 0.0 \
                    and run["time_at_rate_limit_s"] < RATE_LIMIT_SHARE * run["t_final_s"]
                if ok and needs[d] is None:
                    needs[d] = (s, rate)
    return SensorStudy(linear, runs, certs, needs, tuple(rates), tuple(suites), tuple(levels),
                       tuple(designs), rmax)
