"""The MPC's studies for ``make reproduce``: the scenarios beside the shipped designs, the
largest pulse survived, off-design speeds, and a +-10 % Monte Carlo (docs/mpc.md).

Studies run simulations and return JSON-ready summaries; :mod:`hssv_casadi.reproduce` renders.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import math
import os
from dataclasses import dataclass

import numpy as np

from ..control import controllers as C
from ..scenarios import paper_runs as scenarios
from .paper_scenarios import OFF_DESIGN_SPEEDS
from ..base.errors import ParameterError, SimulationDiverged
from ..control.mpc.mpc_loop import MpcOptions, make_controller, simulate_mpc
from ..control.mpc.mpc_solvers import cpu_and_clock, timing_stats
from ..model.params import Actuators, Disturbance, Params, Vehicle
from ..flight import mpc_c_loop
from ..runtime import load_compiled
from ..sweeps.editing import apply_sample
from ..studies.monte_carlo import MC_PARAMETERS, monte_carlo_sweep

#: The MPC variants of the report: name -> options.
VARIANTS = {"mpc": MpcOptions(), "mpc-cascade": MpcOptions(cascade=True)}
#: The scenarios (limited servos, t in [0, 2] s): name -> (plant Params, x0).
SCENARIOS = {
    "offset 5 cm": (Params(), (0.05, 0.0, 0.0, 0.0)),
    "pulse": (Params(disturbance=scenarios.DISTURBANCE), (0.05, 0.0, 0.0, 0.0)),
    "depth change 1 m": (Params(), (1.0, 0.0, 0.0, 0.0)),
    "V = 60 m/s (model 75)": (Params(vehicle=Vehicle(V=60.0)), (0.05, 0.0, 0.0, 0.0)),
    "V = 90 m/s (model 75)": (Params(vehicle=Vehicle(V=90.0)), (0.05, 0.0, 0.0, 0.0)),
}
MC_RUNS = 200
MC_REL = 0.10


def shipped_designs():
    """The shipped state-feedback/LADRC designs (designed at the nominal vehicle)."""
    return [C.pole_placement(), C.ladrc(), C.pole_placement_slow(), C.lqr_rate()]


def _summary_of(run) -> dict:
    """Summary of a callable returning a SimResult; a divergence is reported, not raised."""
    try:
        res = run()
    except SimulationDiverged as exc:
        s = dict(exc.partial.summary) if exc.partial is not None else {}
        s["diverged_at_s"] = exc.time_s
        if exc.partial is not None and "mpc" in exc.partial.extra:
            s["mpc"] = exc.partial.extra["mpc"]
        return s
    s = dict(res.summary)
    s["diverged_at_s"] = None
    if "mpc" in res.extra:
        s["mpc"] = res.extra["mpc"]
    return s


#: Runs already done in this process: the report asks for the same run in several tables.
_RUNS: dict = {}


def run_mpc(variant: str, plant: Params, x0, model) -> dict:
    """Summary of one MPC run (the MPC predicting with the nominal vehicle when the plant's
    is another); remembered for the life of the process (the same run in several tables)."""
    key = (variant, repr(plant), tuple(x0), str(getattr(model, "directory", "")))
    if key not in _RUNS:
        opts = VARIANTS[variant]
        if plant.vehicle != Vehicle():   # off-design: the MPC keeps the nominal model
            opts = dataclasses.replace(opts, model=Params())
        _RUNS[key] = _summary_of(lambda: simulate_mpc(plant, opts, model=model, x0=x0))
    return _RUNS[key]


def run_design(ctrl, plant: Params, x0, model) -> dict:
    """The summary of a state-feedback design flown on ``plant`` for 2 s (dt = 1e-4 s).

    Parameters
    ----------
    ctrl : Controller
        The design (its K and LADRC are flown).
    plant : Params
        The plant (vehicle, servos, disturbance) flown.
    x0 : sequence of float
        The initial state (SI units, radians).
    model : CompiledModel
        The library to run on.

    Returns
    -------
    dict
        The run's metrics, with ``diverged_at_s`` [s] when it diverged (not raised).
    """
    params = dataclasses.replace(plant, K=ctrl.K, ladrc=ctrl.ladrc)
    return _summary_of(lambda: model.simulate(params, x0=x0, t_final=2.0, dt=1e-4))


def scenario_table(model) -> dict:
    """summary[scenario][design] for the shipped designs and the MPC variants."""
    out = {}
    designs = shipped_designs()
    for name, (plant, x0) in SCENARIOS.items():
        row = {c.name: run_design(c, plant, x0, model) for c in designs}
        for v in VARIANTS:
            row[v] = run_mpc(v, plant, x0, model)
        out[name] = row
    return out


def _ok(s: dict) -> bool:
    return bool(s) and s.get("diverged_at_s") is None


def time_at_limits(s: dict) -> float:
    """The total time [s] the two servos spent at their angle and rate limits in a summary."""
    return sum(s[u][f"time_at_{k}_limit_s"] for u in ("delta_c", "delta_f")
               for k in ("angle", "rate"))


def comparison(table: dict) -> dict:
    """Per scenario: the MPC's |final depth error| and settling against the best shipped
    design's (best among those that do not diverge), with the differences."""
    shipped = [c.name for c in shipped_designs()]
    out = {}
    for sc, row in table.items():
        ok = {n: row[n] for n in shipped if _ok(row[n])}
        best_e = min(ok, key=lambda n: abs(row[n]["final_depth_error_m"])) if ok else None
        settled = {n: s for n, s in ok.items() if not math.isnan(s["settling_time_s"])}
        best_t = min(settled, key=lambda n: settled[n]["settling_time_s"]) if settled else None
        out[sc] = {"best_final_error": best_e, "best_settling": best_t, "mpc": {}}
        for v in VARIANTS:
            s = row[v]
            out[sc]["mpc"][v] = {
                "diverged": not _ok(s),
                "final_error_m": abs(s["final_depth_error_m"]) if _ok(s) else None,
                "best_final_error_m": abs(row[best_e]["final_depth_error_m"]) if best_e else None,
                "settling_s": s["settling_time_s"] if _ok(s) else None,
                "best_settling_s": row[best_t]["settling_time_s"] if best_t else None,
                "time_at_limits_s": time_at_limits(s) if "delta_c" in s else None,
            }
    return out


def largest_pulse(variant: str, model, grid=scenarios.PULSE_GRID):
    """As :func:`hssv_casadi.scenarios.paper_runs.largest_pulse_survived` for the MPC (limited servos)."""
    best = None
    for amp in grid:
        dist = dataclasses.replace(scenarios.DISTURBANCE, amplitude=float(amp))
        s = run_mpc(variant, Params(disturbance=dist), scenarios.X0, model)
        if not _ok(s):
            break
        best = float(amp)
    return best


# --- Monte Carlo ----------------------------------------------------------------------------
def mc_samples(n: int | None = None, rel: float = MC_REL, seed: int = 0) -> list[Params]:
    """Latin-hypercube samples of the Monte Carlo parameters of
    :mod:`hssv_casadi.sweep_studies` (+-rel), limited servos."""
    base = Params(actuators=Actuators(mode="limited"))
    sw = monte_carlo_sweep(base, rel=rel, n=n or MC_RUNS, seed=seed, lhs=True)
    vals = sw.sample_values()
    x = np.zeros(9)
    return [apply_sample(base, x, MC_PARAMETERS, row)[0] for row in vals]


_WORKER: dict = {}


def _mc_chunk(args) -> list[dict]:
    variant, plants = args
    if "model" not in _WORKER:
        _WORKER["model"] = load_compiled()
    if variant not in _WORKER:
        _WORKER[variant] = make_controller(Params(), VARIANTS[variant])
    model, ctl = _WORKER["model"], _WORKER[variant]
    out = []
    for plant in plants:
        ctl_p = dataclasses.replace(ctl, loop_params=dataclasses.replace(
            ctl.loop_params, vehicle=plant.vehicle))
        s = _summary_of(lambda: simulate_mpc(plant, model=model, controller=ctl_p))
        times = s.get("mpc", {})
        s["_solve_ms"] = times.get("solve_time_ms", {})
        out.append(s)
    return out


def mc_stats(runs: list[dict]) -> dict:
    """Distribution of a design's Monte Carlo runs (the same keys for every design)."""
    ok = [s for s in runs if _ok(s)]
    out = {"n": len(runs), "fraction_diverged": 1.0 - len(ok) / len(runs),
           "fraction_at_a_limit": (sum(time_at_limits(s) > 0 for s in ok) / len(ok)) if ok
           else math.nan}

    def pct(vals):
        v = np.asarray(vals, float)
        v = v[np.isfinite(v)]
        if not v.size:
            return {"median": math.nan, "p95": math.nan, "max": math.nan}
        return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)),
                "max": float(v.max())}

    out["abs_final_depth_error_m"] = pct([abs(s["final_depth_error_m"]) for s in ok])
    out["settling_time_s"] = pct([s["settling_time_s"] for s in ok])
    out["fraction_not_settled"] = (sum(math.isnan(s["settling_time_s"]) for s in ok) / len(ok)
                                   if ok else math.nan)
    out["peak_rate_deg_s"] = pct([max(s["delta_c"]["peak_rate_deg_s"],
                                      s["delta_f"]["peak_rate_deg_s"]) for s in ok])
    out["peak_angle_deg"] = pct([max(s["delta_c"]["peak_deg"], s["delta_f"]["peak_deg"])
                                 for s in ok])
    if runs and "mpc" in runs[0]:
        out["failed_solves"] = int(sum(s["mpc"]["failed_solves"] for s in runs if "mpc" in s))
        out["solves"] = int(sum(s["mpc"]["solves"] for s in runs if "mpc" in s))
        out["worst_run_p95_solve_ms"] = float(max(s["mpc"]["solve_time_ms"]["p95"]
                                                  for s in runs if "mpc" in s))
        out["deadline_misses"] = int(sum(s["mpc"]["deadline_misses"] for s in runs
                                         if "mpc" in s))
    return out


#: The Monte Carlo's MPC engines: "c" the flight MPC in C on threads (the exported RTI with
#: qrqp, hssv_casadi.flight.mpc_c_loop; bitwise the Python RTI with qrqp), "python" the
#: Python loop (RTI with PIQP, in processes): the reference.
MC_ENGINES = ("c", "python")
#: Runs a call of the C engine (its recorded rows are held for one call: ~3.7 MB a run).
MC_C_CHUNK = 25


def _summary_of_result(r) -> dict:
    """_summary_of for a SimResult or the SimulationDiverged a run gave."""
    if isinstance(r, SimulationDiverged):
        s = dict(r.partial.summary) if r.partial is not None else {}
        s["diverged_at_s"] = r.time_s
        if r.partial is not None:
            s["mpc"] = r.partial.extra["mpc"]
    else:
        s = dict(r.summary)
        s["diverged_at_s"] = None
        s["mpc"] = r.extra["mpc"]
    s["_solve_ms"] = s.get("mpc", {}).get("solve_time_ms", {})
    return s


def mc_runs_c(plants, model, threads: int = 2, variant: str = "mpc") -> list[dict]:
    """The MPC's Monte Carlo runs in C (the run summaries of :func:`_mc_chunk`'s, in the order
    of ``plants``): the nominal-model MPC flown on each plant, many runs a call."""
    if variant != "mpc":
        raise ParameterError("variant", variant, "'mpc' (the C engine flies the pure MPC)")
    opts = dataclasses.replace(VARIANTS[variant], model=Params())
    out = []
    for i in range(0, len(plants), MC_C_CHUNK):
        ch = [dataclasses.replace(Params(), vehicle=p.vehicle) for p in plants[i:i + MC_C_CHUNK]]
        res = mpc_c_loop.run_many(ch, [(0.05, 0.0, 0.0, 0.0)] * len(ch), opts, threads=threads,
                                  model=model, t_final=2.0, dt=1e-4)
        out += [_summary_of_result(r) for r in res]
    return out


def monte_carlo(model, n: int | None = None, workers: int | None = None,
                variant: str = "mpc", engine: str = "c"):
    """The MPC and the shipped designs on the same ``n`` perturbed vehicles (the MPC's model
    and the designs' gains stay nominal). ``engine``: the MPC's runs in C on ``workers``
    threads ("c", pure MPC) or in the Python loop in ``workers`` processes ("python").
    Returns {design: mc_stats}."""
    if engine not in MC_ENGINES:
        raise ParameterError("engine", engine, f"one of {MC_ENGINES}")
    plants = mc_samples(n)
    out = {}
    for c in shipped_designs():
        out[c.name] = mc_stats([run_design(c, p, (0.05, 0.0, 0.0, 0.0), model)
                                for p in plants])
    workers = workers or min(2, os.cpu_count() or 1)
    if engine == "c" and variant == "mpc":
        out[variant] = mc_stats(mc_runs_c(plants, model, workers, variant))
        return out
    chunks = [ch for ch in (plants[i::workers * 4] for i in range(workers * 4)) if ch]
    runs: list[dict] = []
    if workers > 1:
        with cf.ProcessPoolExecutor(workers) as ex:
            for r in ex.map(_mc_chunk, [(variant, ch) for ch in chunks]):
                runs += r
    else:
        for ch in chunks:
            runs += _mc_chunk((variant, ch))
    out[variant] = mc_stats(runs)
    return out


def timing_summary(table: dict) -> dict:
    """Solve-time statistics pooled over the scenario runs of each MPC variant."""
    out = {}
    for v in VARIANTS:
        rows = [row[v]["mpc"] for row in table.values() if "mpc" in row[v]]
        out[v] = {"runs": len(rows), "p50_ms_median_over_runs":
                  float(np.median([r["solve_time_ms"]["p50"] for r in rows])),
                  "p95_ms_max_over_runs": float(max(r["solve_time_ms"]["p95"] for r in rows)),
                  "p99_ms_max_over_runs": float(max(r["solve_time_ms"]["p99"] for r in rows)),
                  "max_ms": float(max(r["solve_time_ms"]["max"] for r in rows)),
                  "deadline_misses": int(sum(r["deadline_misses"] for r in rows)),
                  "solves": int(sum(r["solves"] for r in rows)),
                  "failed_solves": int(sum(r["failed_solves"] for r in rows)),
                  **cpu_and_clock()}
    return out


def headline_runs(model) -> dict:
    """{name: summary} of the MPC variants with ideal/limited servos, r = 0 and the pulse
    (names as the headline's: ``mpc_limited``, ``mpc_dist_ideal``, ...). The MPC's command
    never asks beyond a limit, so the two servo models give the same run (both are run)."""
    out = {}
    for name, (v, mode, dist) in HEADLINE_CASES.items():
        plant = Params(actuators=Actuators(mode=mode),
                       **({"disturbance": scenarios.DISTURBANCE} if dist == "pulse" else {}))
        out[name] = run_mpc(v, plant, scenarios.X0, model)
    return out


#: {run name: (variant, servo mode, "pulse" or "-")} of :func:`headline_runs`, so that the
#: report reads each run's case instead of parsing its name.
HEADLINE_CASES: dict[str, tuple[str, str, str]] = {
    f"{v}{'_dist' if dist == 'pulse' else ''}_{mode}": (v, mode, dist)
    for v in VARIANTS for dist in ("-", "pulse") for mode in ("ideal", "limited")}


def robustness_runs(model, speeds=OFF_DESIGN_SPEEDS, pulse_grid=scenarios.PULSE_GRID) -> dict:
    """{variant: {"largest_pulse_m_s2", "V60": summary, "V90": summary}}; the pulses tried in
    the order of ``pulse_grid`` [m/s^2]."""
    out = {}
    for v in VARIANTS:
        row = {"largest_pulse_m_s2": largest_pulse(v, model, pulse_grid)}
        for V in speeds:
            plant, x0 = SCENARIOS[f"V = {V:g} m/s (model 75)"]
            row[f"V{V:g}"] = run_mpc(v, plant, x0, model)
        out[v] = row
    return out


@dataclass(frozen=True)
class MpcStudy:
    """Everything the report shows of the MPC (all JSON-ready summaries)."""

    headline: dict        # headline_runs
    robustness: dict      # robustness_runs
    speeds: tuple
    scenarios: dict       # scenario_table
    comparison: dict      # comparison
    monte_carlo: dict     # {design: mc_stats}
    timing: dict          # timing_summary
    shipped: tuple        # names of the shipped designs, in the tables' order
    variants: tuple


def mpc_study(model, speeds=OFF_DESIGN_SPEEDS, mc_runs: int = MC_RUNS,
              pulse_grid=scenarios.PULSE_GRID) -> MpcStudy:
    """Every MPC study of the report; ``mc_runs`` plants in its Monte Carlo, the robustness
    runs at ``speeds`` [m/s] and the pulses of ``pulse_grid`` [m/s^2]."""
    table = scenario_table(model)
    return MpcStudy(headline=headline_runs(model),
                    robustness=robustness_runs(model, speeds, pulse_grid),
                    speeds=tuple(speeds), scenarios=table, comparison=comparison(table),
                    monte_carlo=monte_carlo(model, n=mc_runs), timing=timing_summary(table),
                    shipped=tuple(c.name for c in shipped_designs()),
                    variants=tuple(VARIANTS))


__all__ = ["VARIANTS", "SCENARIOS", "MpcStudy", "mpc_study", "scenario_table", "comparison",
           "largest_pulse", "monte_carlo", "mc_stats", "timing_summary", "timing_stats",
           "headline_runs", "robustness_runs", "Disturbance"]
