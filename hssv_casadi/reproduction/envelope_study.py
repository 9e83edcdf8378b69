"""The profile scenarios and the scheduled-vs-frozen study (docs/envelope.md §3).

Scenarios: ``accelerate`` (V 50 -> 100 m/s in 5 s, the depth set point ramped 0 -> 1 m over the
same 5 s, z positive down) and its reverse ``decelerate`` (V 100 -> 50 m/s, set point 0 -> -1 m),
6 s, limited servos, started at the first point's trim. The LADRC-depth design takes its depth
change as its own reference, a 1 m step at t = 2.5 s (V = 75 m/s): its reference has no ramp,
and a 1 m step at 50 m/s diverges even at constant speed (docs/envelope.md §3).

Each design of :data:`hssv_casadi.control.scheduling.DESIGNS` (pp, lqr-rate, ladrc, sat-lmi) flies each
scenario three ways:
``grid`` (scheduled), ``first`` (designed at the profile's first point, flown unchanged: the
CLI's ``--schedule none``) and ``frozen75`` (designed at 75 m/s). A Monte Carlo perturbs the
plant (m, L, n, Cx0 by +-10 %, sigma by +-5 % along the profile) around every run; the designs
stay the nominal ones.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..analysis.lpv.lpv_stability import loop_jacobians, max_certified_decay
from ..analysis.lpv.lpv_proof import loop_family, max_proved_decay
from ..base.errors import ParameterError, SimulationDiverged
from ..control.mpc.mpc_scheduled import make_scheduled_controller, simulate_mpc_profile
from ..model.params import Actuators, Params, Reference, Vehicle
from ..model.profiles import KnotTable, Profile
from ..control.scheduling import DESIGNS, design_grid, design_params_at, schedule_table, trim_x0
from . import memory_study as M
from .shipped_sweeps import default_controllers
from .work_precision import cases, compiled_rk4, reference, rel_err, scipy_run

T_FINAL = 6.0
DT = 1.0e-4
LADRC_STEP_TIME = 2.5
SCENARIOS = {
    "accelerate": (Profile(speed="0:50,5:100", depth="0:0,5:1"), 1.0),
    "decelerate": (Profile(speed="0:100,5:50", depth="0:0,5:-1"), -1.0),
}
WAYS = ("grid", "first", "frozen75")
#: The speed of the frozen designs [m/s] (the paper's operating point).
FROZEN_V = 75.0
MC_FIELDS = ("m", "L", "n", "Cx0")
MC_REL = 0.10
MC_SIGMA_REL = 0.05


def scenario_table(design: str, scenario: str, way: str, base: Params | None = None
                   ) -> KnotTable:
    """The knot table of ``design`` flying ``scenario`` the ``way`` (one of :data:`WAYS`)."""
    if scenario not in SCENARIOS:
        raise ParameterError("scenario", scenario, f"one of {tuple(SCENARIOS)}")
    if way not in WAYS:
        raise ParameterError("way", way, f"one of {WAYS}")
    prof, dz = SCENARIOS[scenario]
    base = base or Params(actuators=Actuators(mode="limited"))
    if design == "ladrc":
        prof = Profile(speed=prof.speed, sigma=prof.sigma)
        base = dataclasses.replace(base, reference=Reference(step=dz,
                                                             step_time=LADRC_STEP_TIME))
    if way == "grid":
        return schedule_table(design, prof, base, schedule="grid")
    at = None if way == "first" else dataclasses.replace(base.vehicle, V=FROZEN_V)
    return schedule_table(design, prof, base, schedule="none", frozen_at=at)


def depth_target(scenario: str, design: str, t: np.ndarray) -> np.ndarray:
    """The depth the loop is asked to hold at t [m]."""
    prof, dz = SCENARIOS[scenario]
    if design == "ladrc":
        return np.where(t >= LADRC_STEP_TIME, dz, 0.0)
    return np.array([prof.depth_at(float(x), 0.0) for x in np.atleast_1d(t)])


def run_one(model, design: str, scenario: str, way: str, record_every: int = 10):
    """(SimResult or the partial one, metrics dict) of one run."""
    table = scenario_table(design, scenario, way)
    x0 = trim_x0(table, order=model.options.ladrc_order)
    div = None
    try:
        res = model.simulate(table.params[0], x0=x0, t_final=T_FINAL, dt=DT,
                             record_every=record_every, profile=table)
    except SimulationDiverged as exc:
        res, div = exc.partial, exc.time_s
    return res, _metrics(res, design, scenario, div)


def _metrics(res, design: str, scenario: str, diverged_at) -> dict:
    out = {"diverged_at_s": diverged_at}
    if res is None:
        return out
    err = res.z - depth_target(scenario, design, res.time)
    s = res.summary
    out.update({
        "max_depth_error_m": float(np.max(np.abs(err))),
        "final_depth_error_m": float(err[-1]),
        "peak_delta_c_deg": s["delta_c"]["peak_deg"], "peak_delta_f_deg": s["delta_f"]["peak_deg"],
        "peak_delta_f_rate_deg_s": s["delta_f"]["peak_rate_deg_s"],
        "time_at_limits_s": sum(s[u][f"time_at_{k}_limit_s"] for u in ("delta_c", "delta_f")
                                for k in ("angle", "rate")),
        "time_in_planing_s": s["time_in_planing_s"],
    })
    return out


def comparison(model, designs=DESIGNS, record_every: int = 10):
    """{(design, scenario, way): metrics} and {(design, scenario, way): SimResult}."""
    table, runs = {}, {}
    for d in designs:
        for sc in SCENARIOS:
            for way in WAYS:
                res, met = run_one(model, d, sc, way, record_every)
                table[(d, sc, way)] = met
                runs[(d, sc, way)] = res
    return table, runs


#: The MPC's ways: its OCP following the profile, the first point's flown unchanged, or the
#: one of 75 m/s flown unchanged (as the state feedbacks' frozen75).
MPC_WAYS = ("grid", "first", "frozen75")


def mpc_controller(prof, way: str):
    """The scheduled MPC that flies profile ``prof`` one of the :data:`MPC_WAYS`, limited servos.

    Parameters
    ----------
    prof : Profile
        The speed, sigma and depth profile flown.
    way : {"grid", "first", "frozen75"}
        "grid": the OCP follows the profile; "first": the first point's OCP flown
        unchanged; "frozen75": the one of :data:`FROZEN_V` (75 m/s) flown unchanged.

    Returns
    -------
    ScheduledMpc
        The controller, ready for a run.
    """
    return make_scheduled_controller(Params(actuators=Actuators(mode="limited")), prof,
                                     schedule="grid" if way == "grid" else "none",
                                     frozen_at=FROZEN_V if way == "frozen75" else None)


def mpc_run(model, scenario: str, way: str, record_every: int = 10):
    """(SimResult or the partial one, metrics) of the pure MPC (default MpcOptions: RTI,
    N = 20, Ts = 5 ms) flying ``scenario``: ``way`` "grid" (prediction model, trim, terminal
    weight and transom bound following (V, sigma), mpc/scheduled.py), "first" (all of them
    at the profile's first point) or "frozen75" (all of them at 75 m/s); each tracks the
    profile's depth set point."""
    if scenario not in SCENARIOS:
        raise ParameterError("scenario", scenario, f"one of {tuple(SCENARIOS)}")
    if way not in MPC_WAYS:
        raise ParameterError("way", way, f"one of {MPC_WAYS}")
    prof, _ = SCENARIOS[scenario]
    ctl = mpc_controller(prof, way)
    div = None
    try:
        res = simulate_mpc_profile(ctl, t_final=T_FINAL, dt=DT, record_every=record_every,
                                   model=model)
    except SimulationDiverged as exc:
        res, div = exc.partial, exc.time_s
    met = _metrics(res, "mpc", scenario, div)
    if res is not None:
        m = res.extra["mpc"]
        met.update({"failed_solves": m["failed_solves"],
                    "solve_time_p95_ms": m["solve_time_ms"]["p95"],
                    "final_disturbance_estimate": m["final_disturbance_estimate"]})
    return res, met


def mpc_comparison(model, record_every: int = 10) -> dict:
    """{("mpc", scenario, way): metrics} for both scenarios and :data:`MPC_WAYS`."""
    return {("mpc", sc, way): mpc_run(model, sc, way, record_every)[1]
            for sc in SCENARIOS for way in MPC_WAYS}


def perturbed_table(table: KnotTable, factors: dict, sigma_factor: float) -> KnotTable:
    """``table`` with every knot's vehicle perturbed: fields scaled by ``factors``, sigma too.

    Parameters
    ----------
    table : KnotTable
        The scheduled controller's knots (times [s], Params).
    factors : dict of str to float
        Vehicle field name -> the factor it is multiplied by.
    sigma_factor : float
        The factor on the cavitation number.

    Returns
    -------
    KnotTable
        The same times, profile and schedule, with the perturbed vehicles.
    """
    rows = []
    for p in table.params:
        v = p.vehicle
        vehicle = dataclasses.replace(v, sigma=v.sigma * sigma_factor,
                                      **{k: getattr(v, k) * f for k, f in factors.items()})
        rows.append(dataclasses.replace(p, vehicle=vehicle))
    return KnotTable(table.times, tuple(rows), table.profile, table.schedule)


def mc_samples(n: int, seed: int = 0, base: Vehicle | None = None):
    """n plant perturbations inside the model's domain at every point of both scenarios
    (Latin hypercube; a sample with no real cavity around the body is replaced, counted)."""
    rng = np.random.default_rng(seed)
    base = base or Vehicle()
    out, rejected = [], 0
    while len(out) < n:
        m = n - len(out)
        cols = []
        for _ in range(len(MC_FIELDS) + 1):
            cols.append((rng.permutation(m) + rng.uniform(size=m)) / m)
        for i in range(m):
            f = {k: 1.0 + MC_REL * (2.0 * cols[j][i] - 1.0) for j, k in enumerate(MC_FIELDS)}
            fs = 1.0 + MC_SIGMA_REL * (2.0 * cols[-1][i] - 1.0)
            try:
                Vehicle(**{**{k: getattr(base, k) for k in MC_FIELDS},
                           "sigma": base.sigma * fs,
                           **{k: getattr(base, k) * f[k] for k in MC_FIELDS}})
            except ParameterError:
                rejected += 1
                continue
            out.append((f, fs))
    return out, rejected


def monte_carlo(batch, n: int = 200, seed: int = 0, designs=DESIGNS, threads: int = 2) -> dict:
    """{(design, scenario, way): summary} of the Monte Carlo on the batch engine."""
    samples, rejected = mc_samples(n, seed)
    out = {"n": n, "rejected_samples": rejected}
    for d in designs:
        for sc in SCENARIOS:
            for way in WAYS:
                nominal = scenario_table(d, sc, way)
                tables = [perturbed_table(nominal, f, fs) for f, fs in samples]
                x0 = np.array([trim_x0(t) for t in tables])
                res = batch.run([t.params[0] for t in tables], x0=x0, t_final=T_FINAL, dt=DT,
                                profile=tables, threads=threads, settling=False)
                div = res.diverged
                zf = res.metric("z_final")[~div] - depth_target(sc, d, np.array([T_FINAL]))[0]
                c = res.columns()
                sat = np.zeros(len(res), bool)
                for u in ("delta_c", "delta_f"):
                    for k in ("angle", "rate"):
                        sat |= c[f"{u}_time_at_{k}_limit_s"] > 0
                out[(d, sc, way)] = {
                    "n": n,
                    "fraction_diverged": float(div.mean()),
                    "final_depth_error_p95_m": float(np.percentile(np.abs(zf), 95))
                    if zf.size else math.nan,
                    "peak_delta_f_rate_p95_deg_s": float(np.percentile(
                        c["delta_f_peak_rate_deg_s"][~div], 95)) if zf.size else math.nan,
                    "fraction_saturating": float(sat.mean()),
                    "fraction_planing": float((c["time_in_planing_s"] > 0).mean()),
                }
    return out


def figure_data(runs: dict, design: str, scenario: str) -> dict:
    """What :func:`hssv_casadi.plotting.figures.envelope_figure` draws for one design and scenario:
    {way: (t, depth error [m], delta_f [rad])} and the speed profile (t, V)."""
    series = {}
    for way in WAYS:
        r = runs.get((design, scenario, way))
        if r is None:
            continue
        series[way] = (r.time, r.z - depth_target(scenario, design, r.time), r.delta_f)
    prof = SCENARIOS[scenario][0]
    t = np.linspace(0.0, T_FINAL, 200)
    return {"series": series, "speed": (t, np.array([prof.speed_at(x, 75.0) for x in t])),
            "title": f"{design}, {scenario}: scheduled (grid) vs frozen"}


# --- what make reproduce shows (report/envelope.py renders it) ------------------------------
#: Monte Carlo size in the report (the study takes any n).
N_MC = 64
#: The sat-lmi rows' Monte Carlo size in the report (its own Latin hypercube, same seed):
#: fewer, to keep make reproduce's time (docs/envelope.md §3).
N_MC_SAT_LMI = 32
#: Speeds at which the rate-bounded LMI is imposed, and the rate bound of the scenarios.
LMI_SPEEDS = np.linspace(50.0, 100.0, 9)
RATE = 10.0
#: The proof's bisection: its resolution above the gridded decay [1/s] and its cell cap.
PROOF_STEP = 0.08
PROOF_MAX_CELLS = 512


#: The bisections' steps of the LMI rows: the gridded decays' and the proof's.
LMI_ITERATIONS = (8, 6)


def lmi_rows(designs=DESIGNS, iterations=LMI_ITERATIONS) -> dict:
    """The rate-bounded LMI per design (of ``designs``), scheduled and frozen at 75 m/s; the
    gridded decays bisected in ``iterations[0]`` steps, the proved one in ``iterations[1]``."""
    veh = Vehicle()
    prof = SCENARIOS["accelerate"][0]
    rows = {}
    it_grid, it_proof = iterations
    for d in designs:
        grid = design_grid(d, veh, prof)
        for way, at in (("grid", design_params_at(d, veh, grid=grid)),
                        ("frozen75", design_params_at(d, veh, frozen_at=FROZEN_V))):
            As = loop_jacobians(at, LMI_SPEEDS)
            gridded = max_certified_decay(As, LMI_SPEEDS, RATE, iters=it_grid)
            rows[(d, way)] = {
                "max_frozen_real_part": float(max(np.linalg.eigvals(A).real.max() for A in As)),
                "decay_pdlf_rate10": gridded,
                "decay_common_P": max_certified_decay(As, LMI_SPEEDS, 0.0, iters=it_grid,
                                                      parameter_dependent=False),
                **proved_row(at, grid.V_nodes if way == "grid" else LMI_SPEEDS[[0, -1]],
                             gridded, iters=it_proof),
            }
    return rows


def proved_row(at, breaks, gridded: float, iters: int = LMI_ITERATIONS[1]) -> dict:
    """The decay proved on the whole interval for |V'| <= RATE (analysis/lpv/lpv_proof.py's
    proof), bisected below the gridded one (a proof imposes the gridded LMI and more)."""
    r = max_proved_decay(loop_family(at, breaks), RATE, hi=gridded + PROOF_STEP, iters=iters,
                         speeds=LMI_SPEEDS, max_cells=PROOF_MAX_CELLS)
    v = r["verdict"]
    return {"decay_proved_rate10": r["decay"], "proved_on": list(v["interval"]),
            "not_proved_on": v["not_proved"], "proof_cells": v["n_cells"],
            "proof_tightest": v.get("tightest")}


def work_precision_small(model) -> tuple[str, dict]:
    """A small work-precision comparison on the planing case (the report's)."""
    name = "pp in planing (ideal, w0 = 2.2 m/s)"
    params, x0 = cases()[name]
    zref = reference(params, x0)
    pts = {"compiled RK4": [], "compiled RK4 located": [], "scipy DOP853": [],
           "scipy LSODA": []}
    for dt in (1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5):
        for key, loc in (("compiled RK4", False), ("compiled RK4 located", True)):
            t, z = compiled_rk4(model, params, x0, dt, 3, located=loc)
            pts[key].append((rel_err(z, zref), t))
    for m in ("DOP853", "LSODA"):
        for tol in (1e-4, 1e-6, 1e-8, 1e-10):
            t, z = scipy_run(params, x0, m, tol, 1)
            if z is not None:
                pts[f"scipy {m}"].append((rel_err(z, zref), t))
    return name, pts


def memory_rows(model, batch, n_mc: int = 1000) -> dict:
    """The cavity memory on and off for the shipped controllers (studies.memory)."""
    margins, mc = {}, {}
    for name, p in default_controllers().items():
        margins[name] = M.pulse_margins(model, p)
        mc[name] = M.monte_carlo(batch, p, n=n_mc)
    return {"pulse": margins, "monte_carlo": mc}


def run_all(model, batch, *, n_mc: int = N_MC, n_mc_sat_lmi: int = N_MC_SAT_LMI,
            n_memory_mc: int = 1000, lmi_designs=DESIGNS,
            lmi_iterations=LMI_ITERATIONS) -> dict:
    """Every envelope study of the report: comparison (and its runs; the MPC's rows too),
    Monte Carlo (``n_mc`` plants, ``n_mc_sat_lmi`` for sat-lmi), LMI, work-precision, cavity
    memory (its Monte Carlo ``n_memory_mc`` plants)."""
    table, runs = comparison(model)
    table.update(mpc_comparison(model))
    figures = {(d, sc): figure_data(runs, d, sc) for d in DESIGNS for sc in SCENARIOS}
    mc = monte_carlo(batch, n=n_mc, designs=tuple(d for d in DESIGNS if d != "sat-lmi"))
    sat = monte_carlo(batch, n=n_mc_sat_lmi, designs=("sat-lmi",))
    mc.update({k: v for k, v in sat.items() if isinstance(k, tuple)})
    mc["rejected_samples"] += sat["rejected_samples"]
    return {"table": table, "figures": figures, "mc": mc,
            "lmi": lmi_rows(lmi_designs, lmi_iterations), "wp": work_precision_small(model),
            "memory": memory_rows(model, batch, n_mc=n_memory_mc)}
