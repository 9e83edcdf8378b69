"""The sensor-suite section of ``make reproduce``, rendered from the computed
:class:`~hssv_casadi.reproduction.sensor_study.SensorStudy` (nothing runs here)."""

from __future__ import annotations

from pathlib import Path

from ..plotting import figures as plots
from ..plotting.sensor_figures import fin_rate_figure
from ..reproduction.sensor_study import RATE_LIMIT_SHARE, SensorStudy

FIGURE = "sensor_fin_rate.png"


def _f(v, spec=".3g") -> str:
    return "-" if v is None else format(v, spec)


def section(st: SensorStudy, out) -> tuple[str, dict]:
    """(Markdown, summary) of the sensor study."""
    plots.save(fin_rate_figure(st), Path(out) / FIGURE)
    lines = ["## Sensors, sampling and estimators: which suite and rate each design needs", "",
             "Each design flies its sampled output feedback: a steady-state Kalman filter on "
             "the exact ZOH of the plant and servos (the depth LADRC: its LESO discretised "
             "exactly, the filter for its inner feedback), default sensors of docs/sensors.md "
             "(docs/estimation.md). Linear analysis over the grid (discrete Lyapunov); "
             f"nonlinear sampled runs (both limits, planing, 5 cm offset, 2 s, noise) on the "
             f"noise level 1. A (suite, rate) suffices when the run is stable without planing "
             f"contact, under {100 * RATE_LIMIT_SHARE:g} % of it at the rate limit, and the "
             f"linear fin-rate RMS below a third of the {st.rate_max_deg_s:g} deg/s limit.", "",
             "| design | needs (fewest sensors, then lowest rate) |", "|---|---|"]
    summary = {"needs": {}, "runs": {}, "certificates": {}}
    for d in st.designs:
        need = st.needs[d]
        lines.append(f"| {d} | {'no suite of the grid' if need is None else f'{need[0]} at {need[1]:g} Hz'} |")
        summary["needs"][d] = None if need is None else [need[0], need[1]]
    lines += ["", f"![fin-rate RMS]({FIGURE})", "",
              "Nonlinear runs (noise level 1): fin-rate RMS / peak [deg/s], time at the rate "
              "limit [s], final depth error [cm], time in planing [s]:", "",
              "| design | suite | rate [Hz] | linear RMS | RMS / peak | at rate limit | "
              "final z error | planing |", "|---|---|---|---|---|---|---|---|"]
    for (d, s, r), run in st.runs.items():
        lin = st.linear.get((d, s, r, 1.0), {})
        lrms = _f(lin.get("fin_rate_rms_deg_s"), ".0f") if lin.get("stable") else "unstable"
        if "diverged_at_s" in run:
            lines.append(f"| {d} | {s} | {r:g} | {lrms} | diverged at {run['diverged_at_s']:.3g} s"
                         f" | - | - | - |")
        else:
            lines.append(f"| {d} | {s} | {r:g} | {lrms} | {run['fin_rate_rms_deg_s']:.0f} / "
                         f"{run['fin_rate_peak_deg_s']:.0f} | {run['time_at_rate_limit_s']:.3g} "
                         f"| {100 * run['final_depth_error_m']:.2f} | {run['planing_time_s']:.3g} |")
        summary["runs"][f"{d}|{s}|{r:g}"] = run
    lines += ["", "Noise level (x the default densities) against the fin-rate RMS [deg/s] "
              "and the estimate's sigma_w [m/s], 1 kHz:", "",
              "| design | suite | " + " | ".join(f"x{lv:g}" for lv in st.levels) + " |",
              "|---|---|" + "---|" * len(st.levels)]
    top = max(st.rates)
    for d in st.designs:
        for s in st.suites:
            cells = []
            for lv in st.levels:
                lin = st.linear.get((d, s, top, lv))
                cells.append("-" if lin is None else (
                    f"{lin['fin_rate_rms_deg_s']:.0f} ({lin['sigma_w_m_s']:.3f})"
                    if lin["stable"] else "unstable"))
            lines.append(f"| {d} | {s} | " + " | ".join(cells) + " |")
    lines += ["", "Certified region with both limits, sampled output feedback against full "
              "state (depth intercept, perfect estimate):", "",
              "| design | suite | rate [Hz] | sampled z [m] | full state z [m] | ratio |",
              "|---|---|---|---|---|---|"]
    for (d, s, r), c in st.certificates.items():
        if "failure" in c:
            lines.append(f"| {d} | {s} | {r:g} | {c['failure']} | - | - |")
        else:
            lines.append(f"| {d} | {s} | {r:g} | {c['z_sampled_m']:.3g} | "
                         f"{c['z_full_state_m']:.3g} | {c['shrinkage']:.2f} |")
        summary["certificates"][f"{d}|{s}|{r:g}"] = c
    lines += ["", "The MPC fed by the estimate (its transom bound tightened by the estimate's "
              "covariance) is not part of this study yet (docs/estimation.md §8).", ""]
    return "\n".join(lines), summary
