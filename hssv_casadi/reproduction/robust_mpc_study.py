"""The robust MPC's study for ``make reproduce`` (docs/mpc.md, "Robust MPC"): the planing
onset's certified bounds over the +-10 % box, and a depth change flown on the vehicles of the
onset's worst corner by the nominal, the tightened and the multi-stage MPC (all predicting
with the nominal vehicle), with their planing contacts and solve times in the same run.

The manoeuvre: a 0.2 m depth change (x0 = [0.2 m, 0, 0, 0] to z = 0; the governor clips the
error the OCP sees at 0.1 m, so any larger change is the same manoeuvre for its first
0.4 s): the MPC pitches to climb and the body-normal velocity w of the vehicles at the corner
(L +10 %, V -10 %, sigma +10 %: onset 0.27 m/s against the nominal 1.64 m/s) passes the
onset while the nominal MPC's bound (0.9 x 1.64 = 1.48 m/s) does not act.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..analysis.lpv.onset_bound import OnsetBound
from ..base.errors import SimulationDiverged
from ..control.mpc.mpc_loop import MpcOptions, make_controller, simulate_mpc
from ..control.mpc.mpc_robust import certified_onset, default_scenarios
from ..control.mpc.mpc_solvers import cpu_and_clock, timing_stats
from ..model.params import Params, Vehicle
from .mpc_study import mc_samples

#: The manoeuvre's start (plant states [z, w, q, theta]): a 0.2 m depth change to z = 0.
MANOEUVRE_X0 = (0.2, 0.0, 0.0, 0.0)
#: Its length [s] (the nominal MPC's contacts and divergences happen before 0.35 s).
MANOEUVRE_T = 1.0
#: The relative half-width of the box.
REL = 0.10
#: The variants compared: name -> MpcOptions (all predicting with the nominal vehicle).
VARIANTS = {"nominal": MpcOptions(), "tighten": MpcOptions(robust="tighten"),
            "multistage": MpcOptions(robust="multistage")}
#: Vehicles of the manoeuvre at the full size: the worst corner with m, n, Cx0 nominal, its
#: 8 vertices in (m, n, Cx0), and the nominal vehicle.
N_VEHICLES = 10


def worst_corner(base: Vehicle, rel: float = REL) -> Vehicle:
    """``base`` at the vertex of the smallest planing onset (L, V, sigma; proved monotone),
    m, n and Cx0 kept: a vehicle of the worst corner that is none of the multi-stage MPC's
    scenarios."""
    return certified_onset(base, rel).vehicle(base, "min")


def manoeuvre_vehicles(base: Vehicle, rel: float = REL, n: int = N_VEHICLES) -> list:
    """(label, Vehicle): the worst corner (m, n, Cx0 nominal), its 8 vertices in (m, n, Cx0),
    the nominal vehicle; the first ``n``."""
    corner = worst_corner(base, rel)
    out = [("corner, m n Cx0 nominal", corner)]
    for sm, sn, sc in itertools.product((-1, 1), repeat=3):
        out.append((f"corner, m{'+-'[sm < 0]} n{'+-'[sn < 0]} Cx0{'+-'[sc < 0]}",
                    dataclasses.replace(corner, m=base.m * (1 + sm * rel),
                                        n=base.n * (1 + sn * rel),
                                        Cx0=base.Cx0 * (1 + sc * rel))))
    out.append(("nominal", base))
    return out[:n]


def _run(ctl, vehicle: Vehicle, model, t_final: float) -> dict:
    plant = Params(vehicle=vehicle)
    c = dataclasses.replace(ctl, loop_params=dataclasses.replace(ctl.loop_params,
                                                                 vehicle=vehicle))
    try:
        res = simulate_mpc(plant, model=model, controller=c, x0=MANOEUVRE_X0, t_final=t_final)
        diverged = None
    except SimulationDiverged as exc:
        res, diverged = exc.partial, exc.time_s
    s = res.summary if res is not None else {}
    w = res.states[:, 1] if res is not None else np.array([math.nan])
    times = res.extra["mpc_solve_seconds"] if res is not None else np.array([])
    onset = vehicle.planing_onset_w
    over = np.flatnonzero(np.abs(w) > onset)
    first = float(res.time[over[0]]) if res is not None and over.size else None
    before = w[:over[0]] if over.size else w
    return {"time_in_planing_s": float(s.get("time_in_planing_s", math.nan)),
            "diverged_at_s": diverged, "peak_abs_w": float(np.max(np.abs(w))),
            "first_contact_s": first,
            "peak_abs_w_before_contact": float(np.max(np.abs(before))) if before.size
            else 0.0,
            "onset": float(vehicle.planing_onset_w),
            "failed_solves": int(res.extra["mpc"]["failed_solves"]) if res is not None else 0,
            "_solve_s": np.asarray(times, float)}


@dataclass(frozen=True)
class RobustMpcStudy:
    """What the report shows of the robust MPC (JSON-ready but for ``bound``)."""

    bound: OnsetBound
    lhs_onsets: tuple          # (min, max) of the onset on 16 Latin-hypercube vehicles
    transom_w_max: dict        # variant -> its soft bound [m/s]
    scenarios: tuple           # the multi-stage MPC's scenario vehicles, as dicts
    runs: dict                 # variant -> [{label, ...}]
    timing: dict               # variant -> timing_stats [ms] over every solve of its runs
    t_final: float
    machine: dict


def robust_mpc_study(model, n_vehicles: int = N_VEHICLES, t_final: float = MANOEUVRE_T,
                     rel: float = REL) -> RobustMpcStudy:
    """The onset's bounds and the manoeuvre on ``n_vehicles`` vehicles, ``t_final`` [s] each,
    every variant in turn on the same vehicles (their solve times in the same run)."""
    base = Vehicle()
    bound = certified_onset(base, rel)
    lhs = [p.vehicle.planing_onset_w for p in mc_samples(16)]
    ctls = {k: make_controller(Params(), dataclasses.replace(o, robust_rel=rel)
                               if o.robust else o) for k, o in VARIANTS.items()}
    vehicles = manoeuvre_vehicles(base, rel, n_vehicles)
    runs, timing = {}, {}
    for k, ctl in ctls.items():
        rows, secs = [], []
        for label, v in vehicles:
            r = _run(ctl, v, model, t_final)
            secs.append(r.pop("_solve_s"))
            rows.append({"label": label, **r})
        runs[k] = rows
        timing[k] = timing_stats(np.concatenate(secs), ctl.options.period)
    scen = tuple({f: getattr(v, f) for f in ("m", "L", "n", "V", "sigma", "Cx0")}
                 for v in default_scenarios(base, rel))
    return RobustMpcStudy(bound=bound, lhs_onsets=(float(min(lhs)), float(max(lhs))),
                          transom_w_max={k: float(c.ocp.w_soft) for k, c in ctls.items()},
                          scenarios=scen, runs=runs, timing=timing, t_final=t_final,
                          machine=cpu_and_clock())


__all__ = ["MANOEUVRE_X0", "MANOEUVRE_T", "N_VEHICLES", "VARIANTS", "RobustMpcStudy",
           "robust_mpc_study", "worst_corner", "manoeuvre_vehicles"]
