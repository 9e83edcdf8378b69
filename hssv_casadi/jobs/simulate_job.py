"""``hssv simulate``'s work: one closed-loop run of a scenario, its summary, and with an output
folder the trajectory, the figure and the summary written there."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..base.errors import ParameterError, SimulationDiverged
from ..model.profiles import Profile
from ..control.scheduling import profile_run
from ..base.files import atomic_write_csv
from ..control.mpc.mpc_loop import MpcOptions, simulate_mpc
from ..control.mpc.mpc_scheduled import make_scheduled_controller, simulate_mpc_profile
from ..control.controllers import Controller
from ..control.estimation.output_feedback import compiled, output_feedback
from ..control.estimation.sampled_loop import simulate_sampled
from ..model.sensors import noise_seed_of, parse_sensors_table
from ..runtime import load_compiled
from ..runtime.results import SimResult
from ..runtime.saved_runs import provenance, run_summary, save_run
from ..scenarios.paper_runs import Scenario


@dataclass(frozen=True)
class SimulateRun:
    """What ``simulate_scenario`` did: the run (None if it diverged before its first step),
    its summary, the divergence if any, and the files written into ``out`` (in order)."""
    result: SimResult | None
    summary: dict
    diverged: SimulationDiverged | None = None
    written: list[str] = field(default_factory=list)

    @property
    def text(self) -> str:
        """The summary for people (:func:`human_summary`)."""
        return human_summary(self.summary)


def mpc_command_table(res: SimResult):
    """Header and columns of the held decisions (one row a period) for ``mpc_commands.csv``."""
    t = res.extra["mpc_command_times"]
    c = res.extra["mpc_commands"]
    sec = res.extra["mpc_solve_seconds"]
    return (["t", "v_delta_c", "v_delta_f", "solve_ms"],
            [t, c[:, 0], c[:, 1], sec[:t.size] * 1e3])


def simulate_scenario(sc: Scenario, label: str, gain_info: dict | None, *,
                      mpc: MpcOptions | None = None, record_every: int | None = None,
                      out: str | Path | None = None, cavity_memory: bool = False,
                      locate_switches: bool = False,
                      profile_spec: dict | None = None,
                      sensors_spec: dict | None = None,
                      estimator: str | None = None) -> SimulateRun:
    """Run ``sc`` on the default compiled library (or, with ``mpc``, the MPC's loop over it),
    summarise it under ``label``, and with ``out`` write trajectory.npz/.csv, simulation.png
    (and mpc_commands.csv for the MPC) and summary.json there.

    ``record_every`` None records every step for the metrics and the npz, and the CSV every
    1 ms; given, every K-th step everywhere. ``sc.profile``, ``cavity_memory`` and
    ``locate_switches``: docs/envelope.md (not with the MPC). ``sensors_spec``: a
    ``[sensors]`` table (``{"channels": "depth,pitch,q", "rate_hz": 500, "noise_seed": 1}``,
    checked as the scenario file's) replacing ``sc.sensors``; with sensors the controller's
    state feedback is flown sampled on a steady-state Kalman filter (docs/sensors.md §6).
    ``estimator`` ("kf", "tvkf", "ekf", "leso"; with sensors): the design's sampled
    output-feedback controller of docs/estimation.md instead, the kf in the compiled loop,
    the others (and the LADRC's leso) in the Python-hosted sampled loop.
    """
    if estimator is not None and sensors_spec is None and sc.sensors is None:
        raise ParameterError("--estimator", estimator, "with --sensors (the estimator reads "
                             "the suite)")
    if sensors_spec is not None:
        sc = dataclasses.replace(sc, sensors=parse_sensors_table(sensors_spec, "--sensors"),
                                 noise_seed=noise_seed_of(sensors_spec, "--sensors"))
    if sc.sensors is not None and (mpc is not None or profile_spec is not None):
        raise ParameterError("--sensors", sc.sensors.name, "not with an MPC controller or a "
                             "profile yet (the sampled loop flies constant parameters)")
    if mpc is not None and profile_spec is not None:
        return _mpc_profile_scenario(sc, label, gain_info, mpc, dict(profile_spec),
                                     record_every=record_every, out=out,
                                     cavity_memory=cavity_memory,
                                     locate_switches=locate_switches)
    if profile_spec is not None:
        spec = dict(profile_spec)
        schedule = spec.pop("schedule", "none")
        p0, table, x0 = profile_scenario(label, sc.params, list(sc.x0), schedule=schedule,
                                         **spec)
        how = "scheduled on a (V, sigma) grid" if schedule == "grid" else \
            "designed at its first point"
        sc = dataclasses.replace(sc, params=p0, x0=x0, profile=table,
                                 description=f"{sc.description}, flown along a profile ({how})")
        gain_info = {**(gain_info or {}), "designed_at": how, "description": sc.description}
    params = sc.params
    veh = params.vehicle
    model = load_compiled()
    diverged, mpc_extra = None, {}
    if mpc is not None and (cavity_memory or locate_switches or sc.profile is not None):
        raise ParameterError("--cavity-memory" if cavity_memory else
                             "--locate-switches" if locate_switches else "profile", True,
                             "not with an MPC controller (its loop is its own)")
    if mpc is not None:
        # the MPC's loop over the compiled plant (hssv_casadi.control.mpc.mpc_loop)
        try:
            res = simulate_mpc(sc.params, mpc, sc.run_config(record_every=record_every or 1))
        except SimulationDiverged as exc:
            diverged, res = exc, exc.partial
        mpc_extra = {"mpc": res.extra["mpc"]} if res is not None else {}
        if res is not None:
            params = res.params
    else:
        sampled_opts, sampled_extra = _sampled(sc, label, estimator)
        hosted = sampled_opts.pop("hosted", None)
        try:
            if hosted is not None:
                if cavity_memory or locate_switches:
                    raise ParameterError("--estimator", estimator, "without --cavity-memory "
                                         "and --locate-switches (the Python-hosted loop)")
                res, diverged = _hosted_run(hosted, sc)
            else:
                res = model.simulate(params, sc.run_config(
                    record_every=1 if record_every is None else record_every,
                    cavity_memory=cavity_memory, locate_switches=locate_switches,
                    **sampled_opts))
        except SimulationDiverged as exc:
            diverged, res = exc, exc.partial
        mpc_extra = sampled_extra
    lad = params.ladrc
    extra = {
        "controller": label, "description": sc.description, "K": params.gain.tolist(),
        "ladrc": {"enabled": lad.enabled, "order": lad.order, "b": lad.b,
                  "omega_c": lad.omega_c, "omega_o": lad.omega_o,
                  "output_row": list(lad.output_row), "input_row": list(lad.input_row)},
        "vehicle": {"V": veh.V, "sigma": veh.sigma, "convention": veh.convention},
        "cavity_memory": bool(cavity_memory), "locate_switches": bool(locate_switches),
        **mpc_extra}
    if sc.profile is not None:
        extra["profile"] = sc.profile.describe()
        extra["profile"]["knot_times_s"] = list(sc.profile.times)
    return _finish(res, diverged, model, sc.t_final, label, sc.description, gain_info, extra,
                   out=out, record_every=record_every, mpc_commands=bool(mpc_extra),
                   title=f"HSSV, {label}, {params.actuators.mode} actuators")


def _hosted_run(ctrl, sc: Scenario):
    """(SimResult, SimulationDiverged or None) of the Python-hosted sampled loop."""
    cfg = sc.run_config()
    run = simulate_sampled(ctrl, sc.params, x0=tuple(cfg.x0)[:6] if len(cfg.x0) >= 6
                           else tuple(cfg.x0), t_final=cfg.t_final, dt=cfg.dt,
                           seed=sc.noise_seed)
    res = run.to_result(sc.params, cfg.dt)
    if run.diverged:
        state = dict(zip(res.state_names, (float(v) for v in res.states[-1])))
        return None, SimulationDiverged(float(run.t[-1]), state, "the sampled loop left its "
                                        "bounds", partial=res)
    return res, None


def _estimated(sc: Scenario, label: str, estimator: str) -> tuple[dict, dict]:
    """(run options, summary extra) of the design's sampled output feedback (estimation)."""
    p = sc.params
    ctrl = output_feedback(Controller.of_params(p, label, sc.description), sc.sensors,
                           estimator, p)
    s = sc.sensors
    extra = {"sensors": {"channels": list(s.measurement_names()), "rate_hz": s.rate_hz,
                         "noise_seed": sc.noise_seed, "estimator": ctrl.kind,
                         "controller_function": ctrl.function.name(),
                         "sigma_w_m_s": ctrl.kalman.std("w"),
                         "sources": {c.name: c.source for c in s.channels}}}
    if ctrl.kind == "kf":
        return dict(sensors=s, controller=compiled(ctrl), noise_seed=sc.noise_seed), extra
    return {"hosted": ctrl}, extra


def _sampled(sc: Scenario, label: str = "", estimator: str | None = None) -> tuple[dict, dict]:
    """(run options, summary extra) of the scenario's sensors: the design's sampled output
    feedback (docs/estimation.md) with ``estimator``, by default "kf" (the steady-state
    Kalman filter of control/estimation, the one design of it every path flies); ({}, {})
    without sensors."""
    if sc.sensors is None:
        return {}, {}
    return _estimated(sc, label, "kf" if estimator is None else estimator)


def _finish(res, diverged, model, t_final, label, description, gain_info, extra, *, out,
            record_every, mpc_commands: bool, title: str) -> SimulateRun:
    """The run's summary (metrics, extra, provenance) and, with ``out``, its files."""
    prov = provenance(res, model=model, t_final=t_final, controller=label,
                      description=description, gain=gain_info) if res is not None else None
    summary = run_summary(res, diverged_at_s=diverged.time_s if diverged else None,
                          extra=extra, provenance_info=prov)
    written: list[str] = []
    if out:
        out = Path(out)
        # the CSV: every 1 ms by default (metrics and the npz keep every recorded step);
        # every recorded row when record_every is given
        save_run(out, res, summary, csv_every_rows=1 if record_every is not None else None)
        if res is not None:
            written += ["trajectory.npz", "trajectory.csv"]
            if mpc_commands:
                atomic_write_csv(out / "mpc_commands.csv", *mpc_command_table(res))
                written.append("mpc_commands.csv")
            from ..plotting.figures import overview_figure, save  # deferred: matplotlib

            save(overview_figure(res, title), out / "simulation.png")
            written.append("simulation.png")
        written.append("summary.json")
    return SimulateRun(result=res, summary=summary, diverged=diverged, written=written)


def _mpc_profile_scenario(sc: Scenario, label: str, gain_info, mpc: MpcOptions, spec: dict, *,
                          record_every, out, cavity_memory, locate_switches) -> SimulateRun:
    """The MPC along a profile (mpc/scheduled.py): its prediction model, trim and bounds
    following the profile ("grid") or built at the first point ("none"), written like
    :func:`simulate_scenario`'s runs."""
    if cavity_memory or locate_switches:
        raise ParameterError("--cavity-memory" if cavity_memory else "--locate-switches", True,
                             "not with an MPC controller along a profile (its loop is its own)")
    schedule = spec.pop("schedule", "none")
    profile = Profile(**spec)
    ctl = make_scheduled_controller(sc.params, profile, mpc, schedule=schedule)
    model = load_compiled()
    x0 = np.zeros(len(model.cl_states))
    x0[:4] = np.asarray(sc.x0, float)[:4]
    x0[4:6] = ctl.x_t[4:6]
    how = "scheduled on a (V, sigma) grid" if schedule == "grid" else \
        "built at its first point"
    description = f"{sc.description}, flown along a profile (the MPC {how})"
    diverged = None
    try:
        res = simulate_mpc_profile(ctl, x0=x0, t_final=sc.t_final, dt=sc.dt,
                                   record_every=record_every or 1, model=model)
    except SimulationDiverged as exc:
        diverged, res = exc, exc.partial
    params = res.params if res is not None else sc.params
    veh = params.vehicle
    extra = {"controller": label, "description": description, "K": params.gain.tolist(),
             "vehicle": {"V": veh.V, "sigma": veh.sigma, "convention": veh.convention},
             "cavity_memory": False, "locate_switches": False,
             "profile": {**profile.as_dict(), "schedule": schedule}}
    if res is not None:
        extra["mpc"] = res.extra["mpc"]
    return _finish(res, diverged, model, sc.t_final, label, description,
                   {**(gain_info or {}), "designed_at": how}, extra, out=out,
                   record_every=record_every, mpc_commands=True,
                   title=f"HSSV, {label} along a profile, {params.actuators.mode} actuators")


def profile_scenario(controller: str, params, x0, *, speed=None, sigma=None, depth=None,
                     schedule: str = "none"):
    """(params at the first knot, KnotTable, closed-loop x0) of ``controller`` flying the
    profile given as "T:V,..." tables (docs/envelope.md), for ``hssv simulate``."""
    return profile_run(controller, Profile(speed=speed, sigma=sigma, depth=depth), params,
                       schedule, x0)


def _fmt(value, spec: str, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:{spec}}{unit}"


def human_summary(summary: dict) -> str:
    """The few lines a person reads of a run's summary (``hssv simulate`` without ``--json``):
    the verdict, each servo's peaks against its limits, the planing, the final depth error
    and the settling time. Degrees in the text, as labelled; the summary itself is SI.

    Parameters
    ----------
    summary : dict
        A run's summary (:attr:`SimulateRun.summary`).

    Returns
    -------
    str
        Lines without a trailing newline.
    """
    s = summary
    veh = s.get("vehicle") or {}
    mode = s.get("actuator_mode", "?")
    limits = (f"{mode} servos, limits {s['delta_max_deg']:g} deg and {s['rate_max_deg_s']:g} "
              f"deg/s" if mode == "limited" else f"{mode} servos (no limits flown; metrics "
              f"against {s['delta_max_deg']:g} deg and {s['rate_max_deg_s']:g} deg/s)")
    lines = [f"{s.get('controller', '?')}: V {_fmt(veh.get('V'), 'g', ' m/s')}, sigma "
             f"{_fmt(veh.get('sigma'), 'g')}, {limits}; {s['t_final_s']:g} s at dt "
             f"{s['dt_s']:g} s"]
    if s.get("diverged_at_s") is not None:
        lines.append(f"verdict: DIVERGED at t = {s['diverged_at_s']:g} s")
    else:
        settle = s.get("settling_time_s")
        settled = (f"settled (2 %) at {settle:.3g} s" if settle is not None
                   and not math.isnan(settle) else "not settled by the end of the run")
        lines.append(f"verdict: bounded, {settled}; final depth error "
                     f"{_fmt(s.get('final_depth_error_m'), '.3g', ' m')} (set point "
                     f"{_fmt(s.get('final_depth_setpoint_m'), 'g', ' m')})")
    for key, name in (("delta_c", "cavitator"), ("delta_f", "fin")):
        d = s.get(key) or {}
        lines.append(f"{name}: peak {_fmt(d.get('peak_deg'), '.3g', ' deg')}, peak rate "
                     f"{_fmt(d.get('peak_rate_deg_s'), '.3g', ' deg/s')}; at the angle limit "
                     f"{_fmt(d.get('time_at_angle_limit_s'), '.3g', ' s')}, at the rate "
                     f"limit {_fmt(d.get('time_at_rate_limit_s'), '.3g', ' s')}")
    if s.get("time_in_planing_s"):
        lines.append(f"planing: {s['time_in_planing_s']:.3g} s in contact, peak force "
                     f"{s['peak_planing_force_N']:.4g} N, peak |w| {s['peak_abs_w_m_s']:.3g} m/s")
    else:
        lines.append(f"planing: no contact (peak |w| {_fmt(s.get('peak_abs_w_m_s'), '.3g')} "
                     f"m/s)")
    return "\n".join(lines)

