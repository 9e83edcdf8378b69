"""The flight-envelope section of ``hssv reproduce`` (docs/envelope.md): the profile scenarios
scheduled vs frozen, their Monte Carlo, the rate-bounded stability check and a small
work-precision comparison. Renders from the study functions' data."""

from __future__ import annotations

from pathlib import Path

from .. import plots
from ..runtime.batch import load_batch
from ..studies import envelope as E
from ..studies import memory as M


def envelope_section(model, out: Path) -> tuple[str, dict]:
    """(Markdown, summary) of the envelope studies."""
    data = E.run_all(model, load_batch(model.directory))
    table, runs, mc, lmi = data["table"], data["runs"], data["mc"], data["lmi"]
    wp_name, wp = data["wp"]
    plots.save(plots.work_precision_figure(wp, f"Work-precision: {wp_name}"),
               out / "envelope_work_precision.png")
    for d in ("pp", "lqr-rate", "ladrc"):
        for sc in E.SCENARIOS:
            plots.save(plots.envelope_figure(E.figure_data(runs, d, sc)),
                       out / f"envelope_{d}_{sc}.png")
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
          f"Largest decay rate [1/s] certified for |dV/dt| <= {E.RATE:g} m/s^2 over 50..100 m/s "
          "with P(V) = P0 + theta(V) P1, and with one P for all speeds (what a rate-free "
          "quadratic test gives); the frozen-point eigenvalues for comparison. Gridded at "
          f"{E.LMI_SPEEDS.size} speeds, checked by simulation in tests/test_lpv_stability.py.", "",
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
    mem = data["memory"]
    mem_md = M.markdown(mem["pulse"], mem["monte_carlo"])
    md += ["### The cavity's memory on and off (docs/envelope.md §5)", "",
           "The pulse of Figures 16-18 (1.0-1.1 s) scaled over 5..80 m/s^2, and the Monte "
           "Carlo of the sweeps section (same 1000 Latin-hypercube samples) re-run on the batch "
           "engine, memory off and on. The linear margins about level flight are unchanged (the "
           "memory acts only through the planing force, zero out of contact).", "", mem_md]
    summary = {"comparison": {"/".join(k): v for k, v in table.items()},
               "monte_carlo": {("/".join(k) if isinstance(k, tuple) else k): v
                               for k, v in mc.items()},
               "lmi": {"/".join(k): v for k, v in lmi.items()},
               "work_precision": {k: [list(p) for p in v] for k, v in wp.items()},
               "cavity_memory": mem}
    return "\n".join(md), summary


