"""The flight-envelope section of ``hssv reproduce`` (docs/envelope.md): the profile scenarios
scheduled vs frozen, their Monte Carlo, the rate-bounded stability check and a small
work-precision comparison. Renders from the study functions' data."""

from __future__ import annotations

from pathlib import Path

from ..plotting import figures as plots
from ..reproduction.envelope_study import LADRC_STEP_TIME, LMI_SPEEDS, RATE


def envelope_section(data: dict, out: Path) -> tuple[str, dict]:
    """(Markdown, summary) of the envelope studies (``data``: studies.envelope.run_all)."""
    table, mc, lmi = data["table"], data["mc"], data["lmi"]
    wp_name, wp = data["wp"]
    plots.save(plots.work_precision_figure(wp, f"Work-precision: {wp_name}"),
               out / "envelope_work_precision.png")
    for (d, sc), fig in data["figures"].items():
        plots.save(plots.envelope_figure(fig), out / f"envelope_{d}_{sc}.png")
    md = ["## The flight envelope: profiles, scheduling (docs/envelope.md)", "",
          "Scenarios: accelerate 50 -> 100 m/s in 5 s with the depth set point ramped 1 m down, "
          "and the reverse (100 -> 50 m/s, 1 m up); 6 s, limited servos, sigma held at 0.03 "
          "(a ventilated cavity), started at the first point's trim. The LADRC-depth design "
          f"gets its 1 m as a reference step at t = {LADRC_STEP_TIME} s (its max depth "
          "error includes the step itself). grid: scheduled on the (V, sigma) grid; first: "
          "designed at the profile's first point and flown unchanged; frozen75: designed at "
          "75 m/s. Every way flies its design's trim feed-forward. sat-lmi is the saturation-aware "
          "LMI synthesis (docs/saturation.md §3), synthesised at every grid node about that "
          "node's trim. mpc is the pure MPC (RTI, N = 20, Ts = 5 ms; docs/mpc.md): grid = "
          "its prediction model following (V, sigma) at every solve, its trim, terminal "
          "weight and transom bound interpolated on the grid; first = all of them at the "
          "first point, frozen75 = all of them at 75 m/s (its offset-free estimate still on); "
          "not in the Monte Carlo (one run "
          "at a time: docs/envelope.md §3 has a 16-plant one).", "",
          comparison_markdown(table, mc), "",
          "![](envelope_pp_decelerate.png) ![](envelope_lqr-rate_accelerate.png) "
          "![](envelope_sat-lmi_decelerate.png)", "",
          "### Rate-bounded stability (parameter-dependent Lyapunov function)", "",
          f"Largest decay rate [1/s] certified for |dV/dt| <= {RATE:g} m/s^2 over 50..100 m/s "
          "with P(V) = P0 + theta(V) P1, and with one P for all speeds (what a rate-free "
          "quadratic test gives); the frozen-point eigenvalues for comparison. \"gridded\": "
          f"the LMI imposed at {LMI_SPEEDS.size} speeds only (not a proof between them); "
          "\"proved\": the same LMI proved for every speed of the interval (docs/envelope.md "
          "§2: interval bounds of the exact Jacobian's derivatives between grid points, cells "
          "refined until proved).", "",
          lmi_markdown(lmi)]
    md += ["", f"### Work-precision ({wp_name}; full sweep: benchmarks/bench_work_precision.py)",
           "", "| method | relative error / wall time [ms] |", "|---|---|"]
    for k, v in wp.items():
        md.append(f"| {k} | " + ", ".join(f"{e:.1e} / {t * 1e3:.2f}" for e, t in v) + " |")
    md += ["", "![](envelope_work_precision.png)", ""]
    mem = data["memory"]
    mem_md = memory_markdown(mem["pulse"], mem["monte_carlo"])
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


def lmi_markdown(lmi: dict) -> str:
    """The rate-bounded LMI table (studies.envelope.lmi_rows), gridded and proved."""
    lines = ["| design | controller | max Re(eig) frozen [1/s] | decay, P(V), rate 10, gridded "
             "[1/s] | decay, P(V), rate 10, proved [1/s] | proved on [m/s] | cells | "
             "decay, one P, gridded [1/s] |", "|---|---|---|---|---|---|---|---|"]
    for (d, way), r in lmi.items():
        if r["decay_proved_rate10"] > 0 or not r["not_proved_on"]:
            on = f"[{r['proved_on'][0]:g}, {r['proved_on'][1]:g}]"
        else:
            on = "not proved on " + ", ".join(f"[{a:.4g}, {b:.4g}]"
                                              for a, b in r["not_proved_on"])
        lines.append(f"| {d} | {way} | {r['max_frozen_real_part']:.3f} | "
                     f"{r['decay_pdlf_rate10']:.3f} | {r['decay_proved_rate10']:.3f} | {on} | "
                     f"{r['proof_cells']} | {r['decay_common_P']:.3f} |")
    return "\n".join(lines)


def comparison_markdown(table: dict, mc: dict | None = None) -> str:
    """The scheduled-vs-frozen table (and the Monte Carlo's), in Markdown."""
    lines = ["| design | scenario | controller | diverged | max depth error [cm] | "
             "final depth error [cm] | peak delta_f [deg] | peak delta_f rate [deg/s] | "
             "time at limits [s] | planing [s] |", "|" + "---|" * 10]
    for (d, sc, way), m in table.items():
        if m.get("max_depth_error_m") is None:
            lines.append(f"| {d} | {sc} | {way} | at {m['diverged_at_s']:.3g} s | | | | | | |")
            continue
        dv = "no" if m["diverged_at_s"] is None else f"at {m['diverged_at_s']:.3g} s"
        lines.append(f"| {d} | {sc} | {way} | {dv} | {100 * m['max_depth_error_m']:.2f} | "
                     f"{100 * m['final_depth_error_m']:.2f} | {m['peak_delta_f_deg']:.2f} | "
                     f"{m['peak_delta_f_rate_deg_s']:.0f} | {m['time_at_limits_s']:.4f} | "
                     f"{m['time_in_planing_s']:.4f} |")
    if mc:
        lines += ["", f"Monte Carlo: {mc['n']} Latin-hypercube plants (m, L, n, Cx0 +-10 %, "
                      f"sigma +-5 %; {mc['rejected_samples']} samples outside the cavity "
                      f"domain replaced), nominal designs.", "",
                  "| design | scenario | controller | diverged | p95 final depth error [cm] | "
                  "p95 peak delta_f rate [deg/s] | saturating | planing |", "|" + "---|" * 8]
        for key, m in mc.items():
            if not isinstance(key, tuple):
                continue
            d, sc, way = key
            if m.get("n", mc["n"]) != mc["n"]:
                way = f"{way} (n = {m['n']})"
            lines.append(f"| {d} | {sc} | {way} | {100 * m['fraction_diverged']:.1f} % | "
                         f"{100 * m['final_depth_error_p95_m']:.2f} | "
                         f"{m['peak_delta_f_rate_p95_deg_s']:.0f} | "
                         f"{100 * m['fraction_saturating']:.1f} % | "
                         f"{100 * m['fraction_planing']:.1f} % |")
    return "\n".join(lines) + "\n"


def memory_markdown(margins: dict, mc: dict) -> str:
    """The Markdown tables of the cavity-memory study: pulse margins, then the Monte Carlo.

    Parameters
    ----------
    margins : dict
        Controller name -> {"memoryless", "memory"} -> the first contact pulse [m/s^2] and
        its time [s], and the largest pulse survived [m/s^2].
    mc : dict
        Controller name -> the Monte Carlo's counts (runs, diverged and in contact with and
        without memory, saved and lost by it).

    Returns
    -------
    str
        Two Markdown tables, ending with a newline.
    """
    lines = ["| controller | memory | first contact pulse [m/s^2] (at [s]) | largest pulse "
             "survived [m/s^2] |", "|---|---|---|---|"]
    for name, m in margins.items():
        for k in ("memoryless", "memory"):
            v = m[k]
            fc = "none" if v["first_contact_pulse_m_s2"] is None else \
                f"{v['first_contact_pulse_m_s2']:g} ({v['first_contact_time_s']:.4f})"
            lines.append(f"| {name} | {k} | {fc} | {v['largest_pulse_survived_m_s2']} |")
    lines += ["", "| controller | MC runs | diverged memoryless | diverged memory | in contact "
                  "memoryless | in contact memory | saved by memory | lost with memory |",
              "|---|---|---|---|---|---|---|---|"]
    for name, m in mc.items():
        lines.append(f"| {name} | {m['n']} | {m['diverged_memoryless']} | "
                     f"{m['diverged_memory']} | {m['contact_memoryless']} | "
                     f"{m['contact_memory']} | {m['saved_by_memory']} | "
                     f"{m['lost_with_memory']} |")
    return "\n".join(lines) + "\n"
