"""`hssv reproduce`: the paper's scenarios, figures, tables and a Markdown report.

:func:`reproduce` computes every study first (:func:`hssv_casadi.reproduction.compute.
compute_all`: the scenario runs of :mod:`hssv_casadi.reproduction.paper_scenarios`, the design, ROA
and sweep studies), then renders each section from its result object (the functions here and
in :mod:`.design`, :mod:`.roa`, :mod:`.sweeps`: figures, Markdown, the summary dict; they run
nothing), then writes the files."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib
import numpy as np

from ..plotting import figures as plots
from ..base.errors import HssvError
from ..base.progress import Stages, solver_note_lines
from ..base.files import atomic_write_json, atomic_write_text
from ..base.paper import PAPER_POLES
from ..scenarios.paper_runs import DISTURBANCE, SIN_REFERENCE, STEP_REFERENCE
from ..reproduction.paper_scenarios import (BStudy, HeadlineStudy, LadrcFiguresStudy, LesoStudy,
                                            PolePlacementStudy)
from ..reproduction.compute import SweepsStudy, compute_all
from ..reproduction.sizes import FULL, StudySize
from ..studies.roa_study import RoaStudy
from ..studies.roa_maps import attracted
from .report_data import MC_PEAK_COLUMNS, ReportData
from . import falsification_section as falsification_report
from . import mpc_section as mpc_report
from . import robust_mpc_section as robust_mpc_report
from . import sensor_section as sensor_report
from .design_section import render as design_render
from .envelope_section import envelope_section
from .html_report import write_report
from .roa_section import roa_section
from .saturation_section import saturation_section
from . import robust_section
from .summary_section import summary_markdown
from .sweeps_section import sweeps_section

METRIC_COLUMNS = [
    ("delta_c peak [deg]", lambda s: s["delta_c"]["peak_deg"]),
    ("delta_c rate peak [deg/s]", lambda s: s["delta_c"]["peak_rate_deg_s"]),
    ("delta_f peak [deg]", lambda s: s["delta_f"]["peak_deg"]),
    ("delta_f rate peak [deg/s]", lambda s: s["delta_f"]["peak_rate_deg_s"]),
    ("t at angle limit c/f [s]", lambda s: f'{s["delta_c"]["time_at_angle_limit_s"]:.4f} / '
                                           f'{s["delta_f"]["time_at_angle_limit_s"]:.4f}'),
    ("t at rate limit c/f [s]", lambda s: f'{s["delta_c"]["time_at_rate_limit_s"]:.4f} / '
                                          f'{s["delta_f"]["time_at_rate_limit_s"]:.4f}'),
    ("peak abs Fp [N]", lambda s: s["peak_planing_force_N"]),
    ("t in planing [s]", lambda s: s["time_in_planing_s"]),
    ("final z error [m]", lambda s: s["final_depth_error_m"]),
    ("settling [s]", lambda s: s["settling_time_s"]),
    ("diverged at [s]", lambda s: s.get("diverged_at_s")),
]


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, float) and math.isnan(v):
        return "not settled"
    return f"{v:.4g}"


def metrics_table(rows: list[tuple[str, dict]]) -> str:
    """A Markdown table: one row per run, the metric columns of docs/model.md §9."""
    head = "| run | " + " | ".join(c for c, _ in METRIC_COLUMNS) + " |"
    sep = "|" + "---|" * (len(METRIC_COLUMNS) + 1)
    lines = [head, sep]
    for name, s in rows:
        if not s:
            lines.append(f"| {name} | " + " | ".join("-" for _ in METRIC_COLUMNS) + " |")
            continue
        lines.append(f"| {name} | " + " | ".join(_fmt(f(s)) for _, f in METRIC_COLUMNS) + " |")
    return "\n".join(lines)


def pole_placement_figures(st: PolePlacementStudy, out: Path) -> tuple[str, dict]:
    """Figures 2-4 with ideal and limited actuators; returns (Markdown section, summaries)."""
    by_case = st.by_case
    outcomes = list(by_case.values())
    runs = [(o.scenario.name, o.result) for o in outcomes]
    plots.save(plots.states_figure(runs, "Fig. 2: motion states, pole placement"),
               out / "fig02_states.png")
    plots.save(plots.planing_figure(runs, "Fig. 3: planing force and immersion, pole placement"),
               out / "fig03_planing.png")
    plots.save(plots.actuators_figure(runs, "Fig. 4: actuators, pole placement"),
               out / "fig04_actuators.png")
    summaries = {o.scenario.name: o.summary for o in outcomes}
    robust = by_case[("robust", "ideal")].scenario.params
    K = robust.gain[:, :4]
    K_yt = by_case[("YT", "ideal")].scenario.params.gain[:, :4]
    text = [
        "## Figures 2-4: pole placement alone",
        "",
        f"**pp**: K from the robust pole assignment (minimum kappa_F, docs/design.md) of the "
        f"poles {PAPER_POLES} on the s = +1 model at "
        f"V = {robust.vehicle.V} m/s; **pp-yt**: scipy's YT placement of "
        "the same poles (the gain of docs/model.md's independent check). Rows [delta_c, delta_f], "
        "columns [z, w, q, theta]:",
        "",
        "```",
        "pp:",
        "\n".join("  ".join(f"{v:12.6g}" for v in row) for row in K),
        "pp-yt:",
        "\n".join("  ".join(f"{v:12.6g}" for v in row) for row in K_yt),
        "```",
        "",
        metrics_table(list(summaries.items())),
        "",
        "![states](fig02_states.png)",
        "![planing](fig03_planing.png)",
        "![actuators](fig04_actuators.png)",
        "",
    ]
    return "\n".join(text), summaries


# --- sections ------------------------------------------------------------------------------
def _runs(outcomes):
    return [(o.scenario.name, o.result) for o in outcomes]


def _deg_pair(s, key):
    return f'{s["delta_c"][key]:.3g} / {s["delta_f"][key]:.4g}'


def merged_actuator_rows(rows: list[tuple[str, str, str, str]]) -> list[str]:
    """Table rows ``| design | actuators | disturbance | rest``, where a design's ideal and
    limited runs that read the same to every digit shown (the limits never engaged) are one
    row, "ideal = limited", so the table shows where the limits change something."""
    cells = {(d, a, x): r for d, a, x, r in rows}
    out, done = [], set()
    for d, a, x, r in rows:
        if (d, a, x) in done:
            continue
        other = "limited" if a == "ideal" else "ideal" if a == "limited" else None
        if other is not None and cells.get((d, other, x)) == r:
            done.add((d, other, x))
            out.append(f"| {d} | ideal = limited | {x} | {r}")
        else:
            out.append(f"| {d} | {a} | {x} | {r}")
    return out


def headline_section(st: HeadlineStudy, out: Path, data: ReportData | None = None,
                     mpc=None, falsification=None) -> tuple[str, dict]:
    """The headline: every design, ideal and limited actuators, r = 0 and the disturbance.
    ``data`` keeps each run's decimated time history for the interactive report."""

    outcomes = st.outcomes
    if data is not None:
        for o in outcomes:
            data.add_history(o.scenario.name, o.result)
    summaries = {}
    lines = ["| design | actuators | disturbance | peak angle c / f [deg] | "
             "peak rate c / f [deg/s] | final z error [cm] | settling [s] | "
             "max Re(eig) linearised [1/s] | diverged at [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    rows: list[tuple[str, str, str, str]] = []  # (design, actuators, disturbance, the rest)
    for o in outcomes:
        p = o.scenario.params
        eig = st.max_real_eigenvalue[o.scenario.name]
        s = dict(o.summary)
        s["max_real_eigenvalue"] = eig
        summaries[o.scenario.name] = s
        design, rest = o.scenario.design, p.actuators.mode
        dist = "pulse" if o.scenario.variant == "dist" else "-"
        if o.result is None or "delta_c" not in s:
            rows.append((design, rest, dist, f"- | - | - | - | {eig:.4g} | "
                                             f"{_fmt(s.get('diverged_at_s'))} |"))
            continue
        zf = s["final_depth_error_m"] * 100 if o.diverged is None else float("nan")
        rows.append((design, rest, dist,
                     f"{_deg_pair(s, 'peak_deg')} | {_deg_pair(s, 'peak_rate_deg_s')} | "
                     f"{_fmt(zf) if o.diverged is None else '-'} | "
                     f"{_fmt(s['settling_time_s']) if o.diverged is None else '-'} | "
                     f"{eig:.4g} | {_fmt(s.get('diverged_at_s'))} |"))
    if mpc is not None:
        # the MPC's rows (report.mpc, from studies.mpc): same columns, the same scenarios
        rows += mpc_report.headline_rows(mpc)
        summaries.update(mpc.headline)
    lines += merged_actuator_rows(rows)
    pick = [o for o in outcomes if o.scenario.name in
            ("pp_ideal", "ladrc-depth_ideal", "pp-slow_ideal", "lqr-rate_ideal")]
    plots.save(plots.design_comparison_figure(_runs(pick), "Designs, r = 0, ideal actuators"),
               out / "designs_ideal.png")
    pick = [o for o in outcomes if o.scenario.variant == "dist"
            and o.scenario.params.actuators.mode == "limited"
            and o.scenario.design not in ("ladrc-paper", "ladrc-paper-model-b")]
    # a diverging run (z to -11 m) would flatten the others: it is named, not drawn (it is
    # on its own axes in report.html)
    gone = [o.scenario.name for o in pick if o.diverged is not None]
    plots.save(plots.design_comparison_figure(
        _runs([o for o in pick if o.diverged is None]),
        "Designs, pulse disturbance, limited actuators"
        + (f" (diverging, not drawn: {', '.join(gone)})" if gone else "")),
        out / "designs_dist_limited.png")
    robust_md, robust = _robustness(st.robustness, st.speeds, mpc, falsification)
    summaries["robustness"] = robust
    d = DISTURBANCE
    text = [
        "## Headline: pole placement vs pole placement + LADRC, and the alternatives",
        "",
        "Designs: **pp** = robust pole placement (minimum kappa_F) of the paper's poles "
        "(Figs. 2-4); "
        "**ladrc-depth** = this project's default LADRC (inner rate-penalised LQR with a tiny "
        "depth weight + LADRC on Y = z acting on the fin, docs/ladrc.md); **pp-slow** = pole "
        "placement of slower poles; **lqr-rate** = LQR on [x; delta] with a rate penalty; "
        "**ladrc-paper** = the paper's wiring (Y = 3 K_c x, u on the cavitator) with b = 10; "
        "**ladrc-paper-model-b** = the same with the model-derived b; **sat-lmi** = the "
        "state feedback synthesised by LMI for the largest region certified with the servo "
        "limits at decay rate 2 1/s, flown about the level trim with its feed-forward "
        "(docs/saturation.md; the others have none); **ladrc-depth-aw** = ladrc-depth with "
        "the LMI static anti-windup on its LESO (docs/saturation.md §6). Limits: 20 deg, "
        f"600 deg/s. Pulse: {d.amplitude:g} m/s^2 on w' during [{d.start:g}, "
        f"{d.start + d.width:g}) s. Linearised eigenvalues: exact Jacobian of the whole loop "
        "(plant, servos, LESO) at the origin.",
        "",
        *lines,
        "",
        _verdict(summaries),
        "",
        robust_md,
        "",
        "Full metrics:",
        "",
        metrics_table([(k, v) for k, v in summaries.items() if k != "robustness"]),
        "",
        "![designs](designs_ideal.png)",
        "![designs, disturbance](designs_dist_limited.png)",
        "",
    ]
    return "\n".join(text), summaries


def _robustness(rows, speeds, mpc=None, falsification=None) -> tuple[str, dict]:
    """Largest pulse survived (limited servos) and the designs at off-design speeds, from the
    computed :class:`~hssv_casadi.reproduction.paper_scenarios.RobustnessRow` s; with the
    worst-case search's study, its worst vehicle and Monte Carlo fraction a design."""

    out = {}
    lines = ["Robustness (limited servos): the largest pulse on w' (grid of 5 m/s^2, same "
             "start and width) the loop survives, and each design, as designed at 75 m/s, "
             "flown at 60 and 90 m/s (r = 0):", "",
             "| design | largest pulse survived [m/s^2] | "
             + " | ".join(f"V = {v:g} m/s: peak fin angle / rate, final z error" for v in speeds)
             + " |", "|---|---|" + "---|" * len(speeds)]
    for c in rows:
        amp = c.largest_pulse_m_s2
        row = {"largest_pulse_m_s2": amp}
        cells = []
        for V in speeds:
            o = c.off_design[V]
            row[f"V{V:g}"] = o.summary
            if o.diverged is not None:
                cells.append(f"diverges at {o.diverged.time_s:.3f} s")
            else:
                s = o.summary
                cells.append(f'{s["delta_f"]["peak_deg"]:.3g} deg / '
                             f'{s["delta_f"]["peak_rate_deg_s"]:.4g} deg/s, '
                             f'{100 * s["final_depth_error_m"]:.3g} cm')
        out[c.name] = row
        lines.append(f"| {c.name} | {_fmt(amp) if amp is not None else 'none (< 5)'} | "
                     + " | ".join(cells) + " |")
    if mpc is not None:
        lines += mpc_report.robustness_rows(mpc)
        out.update(mpc.robustness)
    if falsification is not None:
        lines = falsification_report.with_columns(lines, falsification)
    return "\n".join(lines), out


def _verdict(summaries: dict) -> str:
    """Which design wins on which metric (computed from the runs, limited servos + pulse)."""
    names = ("pp", "ladrc-depth", "pp-slow", "lqr-rate", "mpc", "mpc-cascade")
    metrics = {
        "lowest peak rate (max over both actuators) [deg/s]":
            lambda s: max(s["delta_c"]["peak_rate_deg_s"], s["delta_f"]["peak_rate_deg_s"]),
        "lowest peak angle [deg]":
            lambda s: max(s["delta_c"]["peak_deg"], s["delta_f"]["peak_deg"]),
        "smallest final depth error [cm]": lambda s: 100 * abs(s["final_depth_error_m"]),
        "shortest settling (r = 0 run) [s]": None,
    }
    lines = ["Winners (limited servos, with the pulse unless noted; a diverging design "
             "cannot win):", ""]
    for label, f in metrics.items():
        vals = {}
        for n in names:
            key = f"{n}_limited" if f is None else f"{n}_dist_limited"
            s = summaries.get(key, {})
            if not s or s.get("diverged_at_s") is not None:
                continue
            v = s["settling_time_s"] if f is None else f(s)
            if v is not None and not (isinstance(v, float) and math.isnan(v)):
                vals[n] = v
        if vals:
            best = min(vals, key=vals.get)
            lines.append(f"- {label}: **{best}** ({_fmt(vals[best])}; others: "
                         + ", ".join(f"{k} {_fmt(v)}" for k, v in vals.items() if k != best)
                         + ")")
    return "\n".join(lines)


def b_study_section(st: BStudy, out: Path) -> tuple[str, dict]:
    """The paper's wiring around the YT gain: eigenvalues for b = 10 and the model's b."""

    study, runs = st.study, st.runs
    ev_pk, pk_run = st.paper_k_eigenvalues, st.paper_k_run
    lines = ["| case | b | max Re(eig) [1/s] | leading eigenvalues [1/s] | peak angle c / f [deg] "
             "| peak rate c / f [deg/s] | diverged at [s] |", "|---|---|---|---|---|---|---|"]
    summary = {}
    for name, st in study.items():
        ev = st["eigenvalues"][:3]
        o = runs[name]
        s = o.summary
        ok = o.diverged is None
        lines.append(f"| {name} | {_fmt(st['b'])} | {st['max_real_part']:.6g} | "
                     + ", ".join(f"{complex(e).real:.4g}{complex(e).imag:+.4g}j" for e in ev)
                     + f" | {_deg_pair(s, 'peak_deg') if ok else '-'} | "
                     f"{_deg_pair(s, 'peak_rate_deg_s') if ok else '-'} | "
                     f"{_fmt(s.get('diverged_at_s'))} |")
        summary[name] = {"b": st["b"], "max_real_part": st["max_real_part"],
                         "eigenvalues_real": [complex(e).real for e in st["eigenvalues"]],
                         "eigenvalues_imag": [complex(e).imag for e in st["eigenvalues"]],
                         "run": s}

    summary["paper_k"] = {"eigenvalues_real": ev_pk.real.tolist(),
                          "eigenvalues_imag": ev_pk.imag.tolist()}
    summary["paper_k"]["run"] = pk_run.summary
    text = [
        "## The paper's wiring and the gain b (docs/model.md §6)",
        "",
        "K from scipy YT placement of the paper's poles, ideal 300/(s+300) servos, "
        "Y = 3 K_c x, u added to the cavitator command, p = 2, omega_c = 6, omega_o = 8. "
        "Model-derived b = 3 * 300 * K_c B_c (relative degree 2 through the servo lag).",
        "",
        *lines,
        "",
        "The paper's printed K (Eq. 32) on this model (A + B K, no servos): eigenvalues "
        + ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" for e in ev_pk)
        + " [1/s]; simulated with ideal servos it "
        + (f"diverges at {pk_run.diverged.time_s:.3f} s." if pk_run.diverged else
           "does not diverge in 2 s."),
        "",
    ]
    return "\n".join(text), summary


def leso_section(st: LesoStudy, out: Path) -> tuple[str, dict]:
    """Figures 10-12: the default LADRC's LESO with r = 0, a step and a sinusoid."""

    summaries, text = {}, ["## Figures 10-12: the LESO of the default LADRC (Y = z [m])", ""]
    for case in st.cases:
        fig, label, ref, outs = case.fig, case.label, case.reference, case.outcomes
        plots.save(plots.leso_figure(_runs(outs), f"{fig}: Y, dY/dt vs LESO states ({label})",
                                     reference=ref is not None), out / f"{fig}_leso.png")
        for o in outs:
            summaries[o.scenario.name] = case.summaries[o.scenario.name]
        text += [f"### {fig}: {label}", "", metrics_table([(o.scenario.name, summaries[
            o.scenario.name]) for o in outs]), "",
                 "| run | max abs(Y - z_hat_1), t >= 0.5 s [m] | max abs(Y - r), t >= 0.5 s [m] |",
                 "|---|---|---|"]
        text += [f"| {o.scenario.name} | "
                 f"{_fmt(summaries[o.scenario.name].get('leso_max_abs_error_y_after_0.5s'))} | "
                 f"{_fmt(summaries[o.scenario.name].get('tracking_max_abs_error_after_0.5s'))} |"
                 for o in outs]
        text += ["", f"![{fig}]({fig}_leso.png)", ""]
    ref = STEP_REFERENCE, SIN_REFERENCE
    text.append(f"Step: {ref[0].step:g} m at t = {ref[0].step_time:g} s; sinusoid: "
                f"{ref[1].sin_amp:g} m at {ref[1].sin_omega:g} rad/s.")
    return "\n".join(text) + "\n", summaries


def ladrc_figures_section(st: LadrcFiguresStudy, out: Path) -> tuple[str, dict]:
    """Figures 13-15 (r = 0) and 16-18 (pulse disturbance): default LADRC vs pole placement."""

    summaries, text = {}, []
    for case in st.cases:
        figs, label, outs = case.figs, case.label, case.outcomes
        runs = _runs(outs)
        a, b_, c_ = (f"fig{n:02d}" for n in figs)
        plots.save(plots.states_figure(runs, f"Fig. {figs[0]}: motion states, LADRC ({label})"),
                   out / f"{a}_states.png")
        plots.save(plots.actuators_figure(runs, f"Fig. {figs[1]}: actuators, LADRC ({label})"),
                   out / f"{b_}_actuators.png")
        plots.save(plots.planing_figure(runs, f"Fig. {figs[2]}: planing, LADRC ({label})"),
                   out / f"{c_}_planing.png")
        for o in outs:
            summaries[o.scenario.name] = o.summary
        text += [f"## Figures {figs[0]}-{figs[2]}: K + LADRC, {label}", "",
                 metrics_table([(o.scenario.name, o.summary) for o in outs]), "",
                 f"![states]({a}_states.png)", f"![actuators]({b_}_actuators.png)",
                 f"![planing]({c_}_planing.png)", ""]
    return "\n".join(text), summaries


CHOICES = """## Choices made where the paper is silent

- **Disturbance (Figs. 16-18)**: a rectangular pulse of {amp:g} m/s^2 (about 1 g) on w',
  during [{start:g}, {end:g}) s. Alone it adds {dw:g} m/s to w, about 60 % of the planing
  onset (1.64 m/s): large enough to need the actuators, small enough that the
  pole-placement loop with ideal servos still stays inside the angle limit.
- **Reference (Figs. 11-12)**: the default LADRC's output is the depth z [m]; the paper's
  "unit step" is in the units of its own Y (3 K_c x), so here the step is {step:g} m at
  t = {step_t:g} s and the sinusoid {sin_a:g} m at {sin_w:g} rad/s (a third of omega_c).
- **b**: for the paper's wiring, b = 10 (paper) and b = 3 * 300 * K_c B_c (model); for the
  default depth LADRC, b = -Re(G(j omega_c)) omega_c^2 with G the transfer from u to z of the
  linearised inner loop (docs/ladrc.md).
- **Gain**: the independent numbers (b study) use scipy's YT placement explicitly; the other
  runs use `controllers.pole_placement_gain`, the robust (minimum kappa_F) design; Figs. 2-4
  show both.
- **LESO initial state**: zero (as the paper); the observer converges from the 5 cm error.
- **Limits**: 20 deg and 600 deg/s (docs/model.md §5).
"""


def choices_section() -> str:
    """The report's section on the choices made where the paper is silent (pulse, references)."""
    d, s1, s2 = DISTURBANCE, STEP_REFERENCE, SIN_REFERENCE
    return CHOICES.format(amp=d.amplitude, start=d.start, end=d.start + d.width,
                          dw=d.amplitude * d.width, step=s1.step, step_t=s1.step_time,
                          sin_a=s2.sin_amp, sin_w=s2.sin_omega)


def _design_section(st, out: Path) -> tuple[str, dict]:
    return design_render(st, out)


def _roa_section(st: RoaStudy, out: Path, data: ReportData | None = None) -> tuple[str, dict]:
    return roa_section(st, out, data)


def _saturation_section(st, out: Path) -> tuple[str, dict]:
    return saturation_section(st, out)


def _sweeps_section(st: SweepsStudy, out: Path, data: ReportData | None = None
                    ) -> tuple[str, dict]:
    """The batch studies (ROA maps, Monte Carlo), with the cut through the Riccati estimate
    of the pole-placement loop drawn over its ideal-servo map."""
    if data is not None:
        _keep_sweeps(st.studies, data)
    return sweeps_section(st.studies, st.folder, ellipses=st.ellipses)


def _keep_sweeps(studies, data: ReportData) -> None:
    """The ROA maps and Monte Carlo samples of the shipped studies, for report.html."""
    for s in studies.studies:
        res = s.roa
        code = np.where(attracted(res, s.x_ref), 2,
                        np.where(res.columns["diverged"].astype(bool), 0, 1))
        data.add_map(s.name, res.names, res.values, code)
        mc = s.mc
        div = mc.columns["diverged"].astype(bool)
        peaks = np.column_stack([np.where(div, np.nan, mc.columns[c]) for c in MC_PEAK_COLUMNS])
        data.add_monte_carlo(s.name, mc.names, mc.values, div, peaks)


#: The sections, in the paper's order after the headline, claims and choices: (key, render).
#: Each renders the result object that studies.reproduction.STUDIES computes under its key.
SECTIONS = [
    ("design", _design_section),
    ("pole_placement", pole_placement_figures),
    ("roa", _roa_section),
    ("saturation", _saturation_section),
    ("robust", robust_section.section),
    ("b_study", b_study_section),
    ("leso", leso_section),
    ("ladrc_figures", ladrc_figures_section),
    ("sweeps", _sweeps_section),
    ("envelope", envelope_section),
    ("mpc", mpc_report.section),
    ("robust_mpc", robust_mpc_report.section),
    ("falsification", falsification_report.falsification_section),
    ("sensors", sensor_report.section),
]


#: Sections that also keep arrays for the interactive report (called with ``data``).
_KEEPS_DATA = ("roa", "sweeps")


def reproduce(out: str | Path, model=None, progress: bool | None = None,
              size: StudySize = FULL) -> Path:
    """Compute every study, then render every section of the paper report from its result.

    The studies (studies/, reproduction/) run first, then the sections (report/) render from
    their result objects; written: the figures, ``summary.json``, ``report_data.npz``,
    ``report.md`` and the interactive ``report.html`` (rendered from the two data files
    alone).

    Parameters
    ----------
    out : str or pathlib.Path
        The report's folder (created when missing).
    model : CompiledModel, optional
        The library every study runs on (the sweeps on its batch library); default the
        one :func:`hssv_casadi.load_compiled` finds.
    progress : bool, optional
        Say each step on stderr as it runs (default True): a bar on a terminal, one line a
        step with the elapsed time and an estimate otherwise (a log); then, once, the
        solver warnings that the numpy checks made harmless.
    size : StudySize, optional
        The studies' size (:data:`hssv_casadi.reproduction.sizes.FULL`, the report's, or
        ``QUICK``), recorded as ``summary["study_size"]``.

    Returns
    -------
    pathlib.Path
        The path of ``report.md`` in ``out``.

    Raises
    ------
    LibraryError
        No valid compiled library.
    HssvError
        A section of the report has no computed study.
    """
    matplotlib.use("Agg")  # an entry point: files only, never a window
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    shown = True if progress is None else bool(progress)  # a bar on a terminal, else lines
    studies = compute_all(out, model, progress=shown, size=size)  # every simulation, before rendering
    missing = [key for key, _ in SECTIONS if key not in studies]
    if missing:
        raise HssvError(f"report sections {missing} have no computed study: add their compute "
                        f"step to hssv_casadi.reproduction.compute.STUDIES")
    data = ReportData()
    summary = {}
    stages = Stages("reproduce: render", 2 + len(SECTIONS), show=shown)
    stages.start("headline")
    head_md, summary["headline"] = headline_section(studies["headline"], out, data,
                                                    mpc=studies.get("mpc"),
                                                    falsification=studies.get("falsification"))
    stages.end("headline")
    bodies = []
    for key, section in SECTIONS:
        stages.start(key)
        st = studies[key]
        md, s = section(st, out, data) if key in _KEEPS_DATA else section(st, out)
        bodies.append(md)
        summary[key] = s
        stages.end(key)
    stages.start("report files")
    summary["study_size"] = size.name
    quick = [] if size.name == "full" else [
        f"**Study size: {size.name}.** Every study ran on a few cases, starts and samples "
        f"(`hssv reproduce --size {size.name}`): the numbers below check the code, they are "
        f"not the report's (`make reproduce`).", ""]
    report = "\n".join([
        "# hssv_casadi: the paper's simulations (Bai & Song 2022)",
        "",
        *quick,
        "An interactive version of this report, with zoomable time histories, is "
        "[report.html](report.html) (one self-contained file).",
        "",
        summary_markdown(summary),
        "Start from rest, actuators at zero, no trim feed-forward, x0 = [0.05 m, 0, 0, 0], "
        "t in [0, 2] s, RK4 at dt = 1e-4 s in the compiled library. Limits: 20 deg and "
        "600 deg/s (docs/model.md §5). Times at a limit: command beyond the angle limit, or "
        "rate demand beyond the rate limit (with ideal actuators: how long the loop asks for "
        "more than the limits).",
        "",
        head_md,
        choices_section(),
        *bodies,
    ])
    atomic_write_json(out / "summary.json", summary)
    data.write(out / "report_data.npz")
    atomic_write_text(out / "report.md", report + "\n")
    write_report(out)
    stages.end("report files")
    stages.close()
    if shown:
        for line in solver_note_lines():
            print(f"reproduce: note: {line}", file=sys.stderr, flush=True)
    return out / "report.md"
