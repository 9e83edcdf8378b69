"""The flight-envelope section of ``hssv reproduce`` (docs/envelope.md): the profile scenarios
scheduled vs frozen, their Monte Carlo, the rate-bounded stability check and a small
work-precision comparison. Renders from the study functions' data."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import envelope_study as E
from . import plots

#: Monte Carlo size in the report (the study takes any n).
N_MC = 64
#: Speeds at which the rate-bounded LMI is imposed, and the rate bound of the scenarios.
LMI_SPEEDS = np.linspace(50.0, 100.0, 9)
RATE = 10.0


def _lmi_rows():
    from .analysis.lpv_stability import design_params_at, loop_jacobians, max_certified_decay
    from .params import Vehicle
    from .scheduling import DESIGNS, design_grid

    veh = Vehicle()
    prof = E.SCENARIOS["accelerate"][0]
    rows = {}
    for d in DESIGNS:
        grid = design_grid(d, veh, prof)
        for way, at in (("grid", design_params_at(d, veh, grid=grid)),
                        ("frozen75", design_params_at(d, veh, frozen_at=75.0))):
            As = loop_jacobians(at, LMI_SPEEDS)
            rows[(d, way)] = {
                "max_frozen_real_part": float(max(np.linalg.eigvals(A).real.max() for A in As)),
                "decay_pdlf_rate10": max_certified_decay(As, LMI_SPEEDS, RATE, iters=8),
                "decay_common_P": max_certified_decay(As, LMI_SPEEDS, 0.0, iters=8,
                                                      parameter_dependent=False),
            }
    return rows


def _work_precision(out: Path):
    from .runtime import load_compiled
    from .work_precision import cases, compiled_rk4, reference, rel_err, scipy_run

    model = load_compiled()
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
    fig, ax = plots.plt.subplots(figsize=(7, 5))
    for key, v in pts.items():
        e, t = zip(*v)
        ax.loglog(e, np.array(t) * 1e3, "o-", label=key)
    ax.set_xlabel("relative error of z (max over [0, 2] s)")
    ax.set_ylabel("wall time [ms]")
    ax.invert_xaxis()
    ax.legend(fontsize=8)
    plots.save(plots._finish(fig, f"Work-precision: {name}"), out / "envelope_work_precision.png")
    return name, pts


def envelope_section(model, out: Path) -> tuple[str, dict]:
    """(Markdown, summary) of the envelope studies."""
    from .batch import load_batch

    table, runs = E.comparison(model)
    for d in ("pp", "lqr-rate", "ladrc"):
        for sc in E.SCENARIOS:
            plots.save(E.figure(runs, d, sc), out / f"envelope_{d}_{sc}.png")
    mc = E.monte_carlo(load_batch(), n=N_MC)
    lmi = _lmi_rows()
    wp_name, wp = _work_precision(out)
    md = ["## The flight envelope: profiles, scheduling (docs/envelope.md)", "",
          "Scenarios: accelerate 50 -> 100 m/s in 5 s with the depth set point ramped 1 m down, "
          "and the reverse (100 -> 50 m/s, 1 m up); 6 s, limited servos, sigma held at 0.03 "
          "(a ventilated cavity), started at the first point's trim. The LADRC-depth design "
          f"gets its 1 m as a reference step at t = {E.LADRC_STEP_TIME} s (its max depth "
          "error includes the step itself). grid: scheduled on the (V, sigma) grid; first: "
          "designed at the profile's first point and flown unchanged; frozen75: designed at "
          "75 m/s. Every way flies its design's trim feed-forward.", "",
          E.markdown(table, mc), "",
          "![](envelope_pp_decelerate.png) ![](envelope_lqr-rate_accelerate.png)", "",
          "### Rate-bounded stability (parameter-dependent Lyapunov function)", "",
          f"Largest decay rate [1/s] certified for |dV/dt| <= {RATE:g} m/s^2 over 50..100 m/s "
          "with P(V) = P0 + theta(V) P1, and with one P for all speeds (what a rate-free "
          "quadratic test gives); the frozen-point eigenvalues for comparison. Gridded at "
          f"{LMI_SPEEDS.size} speeds, checked by simulation in tests/test_lpv_stability.py.", "",
          "| design | controller | max Re(eig) frozen [1/s] | decay, P(V), rate 10 [1/s] | "
          "decay, one P [1/s] |", "|---|---|---|---|---|"]
    for (d, way), r in lmi.items():
        md.append(f"| {d} | {way} | {r['max_frozen_real_part']:.3f} | "
                  f"{r['decay_pdlf_rate10']:.3f} | {r['decay_common_P']:.3f} |")
    md += ["", f"### Work-precision ({wp_name}; full sweep: benchmarks/bench_work_precision.py)",
           "", "| method | relative error / wall time [ms] |", "|---|---|"]
    for k, v in wp.items():
        md.append(f"| {k} | " + ", ".join(f"{e:.1e} / {t * 1e3:.2f}" for e, t in v) + " |")
    md += ["", "![](envelope_work_precision.png)", ""]
    mem_md, mem = _memory(model)
    md += ["### The cavity's memory on and off (docs/envelope.md §5)", "",
           "The pulse of Figures 16-18 (1.0-1.1 s) scaled over 5..80 m/s^2, and the Monte "
           "Carlo of the sweeps section (same 1000 Latin-hypercube samples) re-run with single "
           "runs, memory off and on. The linear margins about level flight are unchanged (the "
           "memory acts only through the planing force, zero out of contact).", "", mem_md]
    summary = {"comparison": {"/".join(k): v for k, v in table.items()},
               "monte_carlo": {("/".join(k) if isinstance(k, tuple) else k): v
                               for k, v in mc.items()},
               "lmi": {"/".join(k): v for k, v in lmi.items()},
               "work_precision": {k: [list(p) for p in v] for k, v in wp.items()},
               "cavity_memory": mem}
    return "\n".join(md), summary


def _memory(model) -> tuple[str, dict]:
    from . import memory_study as M
    from .sweep_studies import default_controllers

    margins, mc = {}, {}
    for name, p in default_controllers().items():
        margins[name] = M.pulse_margins(model, p)
        mc[name] = M.monte_carlo(model, p)
    return M.markdown(margins, mc), {"pulse": margins, "monte_carlo": mc}
