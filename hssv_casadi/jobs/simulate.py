"""``hssv simulate``'s work: one closed-loop run of a scenario, its summary, and with an output
folder the trajectory, the figure and the summary written there."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import ParameterError, SimulationDiverged
from ..profiles import Profile
from ..scheduling import profile_run
from ..files import atomic_write_csv
from ..mpc.loop import MpcOptions, simulate_mpc
from ..plots import overview_figure, save
from ..runtime import load_compiled
from ..runtime.results import SimResult
from ..runtime.runs import provenance, run_summary, save_run
from ..scenarios import Scenario


@dataclass(frozen=True)
class SimulateRun:
    """What ``simulate_scenario`` did: the run (None if it diverged before its first step),
    its summary, the divergence if any, and the files written into ``out`` (in order)."""
    result: SimResult | None
    summary: dict
    diverged: SimulationDiverged | None = None
    written: list[str] = field(default_factory=list)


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
                      profile_spec: dict | None = None) -> SimulateRun:
    """Run ``sc`` on the default compiled library (or, with ``mpc``, the MPC's loop over it),
    summarise it under ``label``, and with ``out`` write trajectory.npz/.csv, simulation.png
    (and mpc_commands.csv for the MPC) and summary.json there.

    ``record_every`` None records every step for the metrics and the npz, and the CSV every
    1 ms; given, every K-th step everywhere. ``sc.profile``, ``cavity_memory`` and
    ``locate_switches``: docs/envelope.md (not with the MPC).
    """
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
        # the MPC's loop over the compiled plant (hssv_casadi.mpc.loop)
        try:
            res = simulate_mpc(sc.params, mpc, x0=sc.x0, t_final=sc.t_final, dt=sc.dt,
                               record_every=record_every or 1)
        except SimulationDiverged as exc:
            diverged, res = exc, exc.partial
        mpc_extra = {"mpc": res.extra["mpc"]} if res is not None else {}
        if res is not None:
            params = res.params
    else:
        try:
            res = model.simulate(params, x0=sc.x0, t_final=sc.t_final, dt=sc.dt,
                                 record_every=1 if record_every is None else record_every,
                                 profile=sc.profile, cavity_memory=cavity_memory,
                                 locate_switches=locate_switches)
        except SimulationDiverged as exc:
            diverged, res = exc, exc.partial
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
    prov = provenance(res, model=model, t_final=sc.t_final, controller=label,
                      description=sc.description, gain=gain_info) if res is not None else None
    summary = run_summary(res, diverged_at_s=diverged.time_s if diverged else None,
                          extra=extra, provenance_info=prov)
    written: list[str] = []
    if out:
        out = Path(out)
        # the CSV: every 1 ms by default (metrics and the npz keep every recorded step);
        # every recorded row when record_every is given
        save_run(out, res, summary, csv_every_rows=1 if record_every is not None else None)
        if res is not None:
            if mpc_extra:
                atomic_write_csv(out / "mpc_commands.csv", *mpc_command_table(res))
            save(overview_figure(res, f"HSSV, {label}, {params.actuators.mode} actuators"),
                 out / "simulation.png")
            written += ["trajectory.npz", "trajectory.csv", "simulation.png"]
        written.append("summary.json")
    return SimulateRun(result=res, summary=summary, diverged=diverged, written=written)


def profile_scenario(controller: str, params, x0, *, speed=None, sigma=None, depth=None,
                     schedule: str = "none"):
    """(params at the first knot, KnotTable, closed-loop x0) of ``controller`` flying the
    profile given as "T:V,..." tables (docs/envelope.md), for ``hssv simulate``."""
    return profile_run(controller, Profile(speed=speed, sigma=sigma, depth=depth), params,
                       schedule, x0)
