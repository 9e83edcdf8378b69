"""The shipped sweeps rendered: ROA maps and Monte Carlo histograms, Markdown tables and the
summary dict, from :class:`~hssv_casadi.reproduction.shipped_sweeps.ShippedStudies` (computed before)."""

from __future__ import annotations

from pathlib import Path

import matplotlib.colors
import matplotlib.lines
import matplotlib.patches
import matplotlib.pyplot as plt
import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model.params import Params
from ..plotting.figures import save
from ..sweeps.collect import SweepResult
from ..studies.monte_carlo import MC_FAILURES_SHOWN, MC_PARAMETERS
from ..studies.roa_maps import (ATTRACTED_W_M_S, ATTRACTED_Z_M, attracted, attracted_interval,
                                interval_text, varying_names)
from ..reproduction.shipped_sweeps import ShippedStudies


_OUTCOME_COLOURS = ("#d62728", "#ffbf00", "#2ca02c")
_OUTCOME_LABELS = ("diverged", "bounded, elsewhere or not settled", "attracted")


def _axis_label(name: str) -> str:
    units = dict(zip(layout.PLANT_STATES + layout.INPUTS,
                     layout.PLANT_STATE_UNITS + layout.INPUT_UNITS))
    if name.startswith("x0."):
        return f"initial {name[3:]} [{units.get(name[3:], '-')}]"
    return name


def roa_line_figure(res: SweepResult, x_ref=None, title: str = "Empirical region of attraction"):
    """The one-axis map: each sample's outcome along the axis the sweep varies, the attracted
    interval around the equilibrium shaded, and the settling time of z below."""
    (name,) = varying_names(res)
    v = res.value(name)
    code = np.where(attracted(res, x_ref), 2,
                    np.where(res.columns["diverged"].astype(bool), 0, 1))
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(7, 4.8), sharex=True,
                                  gridspec_kw={"height_ratios": (1, 1.6)})
    iv = attracted_interval(res, x_ref)
    if iv is not None and iv["low"] is not None:
        for a in (ax, ax2):
            a.axvspan(iv["low"], iv["high"], color=_OUTCOME_COLOURS[2], alpha=0.12, lw=0)
    for k in range(3):
        m = code == k
        ax.scatter(v[m], np.full(m.sum(), k), s=18, color=_OUTCOME_COLOURS[k],
                   label=f"{_OUTCOME_LABELS[k]} ({m.sum()})")
    ax.set_yticks([0, 1, 2], ["diverged", "elsewhere", "attracted"])
    ax.set_ylim(-0.6, 2.6)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=3, fontsize=7, frameon=False)
    ts = res.columns["settling_time_s"]
    ax2.plot(v[np.isfinite(ts)], ts[np.isfinite(ts)], ".", color="k", ms=4)
    ax2.set_ylabel("z settling time (2 %) [s]")
    ax2.set_xlabel(_axis_label(name))
    for a in (ax, ax2):
        a.grid(True, alpha=0.3)
    fig.suptitle(title + (f"\n{interval_text(iv, short=True)}" if iv is not None else ""),
                 fontsize=9)
    fig.tight_layout()
    return fig


def roa_figure(res: SweepResult, x_ref=None, title: str = "Empirical region of attraction",
               ellipse: tuple | None = None):
    """Map of attracted / diverged / not settled over the two grid axes (one axis, or a second
    of one value: the line of :func:`roa_line_figure`). ``x_ref``: the steady state the runs
    must reach (default: the sweep's base run, ``res.x_ref``).

    ``ellipse``: optional ``(P, level)`` or ``(P, level, centre)`` over the two axes (SI),
    drawn as the curve (x - centre)^T P (x - centre) = level (for instance a cut through the
    Riccati estimate, :meth:`hssv_casadi.analysis.lure.riccati_roa.RoaEstimate.slice`).
    """
    if len(varying_names(res)) == 1:
        return roa_line_figure(res, x_ref, title)
    names = varying_names(res)
    xs, ys = (np.unique(res.value(n)) for n in names) if len(names) == 2 else ((), ())
    if len(names) != 2 or len(xs) * len(ys) != len(res):
        raise ParameterError("ROA map axes", names, "one or two varying axes of a full grid")
    nx, ny = names
    code = np.where(attracted(res, x_ref), 2, np.where(res.columns["diverged"].astype(bool), 0, 1))
    grid = code.reshape(xs.size, ys.size).T
    fig, ax = plt.subplots(figsize=(6, 4.5))
    cmap = matplotlib.colors.ListedColormap(list(_OUTCOME_COLOURS))
    ax.pcolormesh(xs, ys, grid, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
    handles = [matplotlib.patches.Patch(color=c, label=lab) for c, lab in
               zip(cmap.colors, _OUTCOME_LABELS)]
    if ellipse is not None:
        P, level = np.asarray(ellipse[0], dtype=float), float(ellipse[1])
        cx, cy = (np.asarray(ellipse[2], float) if len(ellipse) > 2 else np.zeros(2))
        X, Y = np.meshgrid(np.linspace(xs[0], xs[-1], 300), np.linspace(ys[0], ys[-1], 300))
        X, Y = X - cx, Y - cy
        V = P[0, 0] * X**2 + (P[0, 1] + P[1, 0]) * X * Y + P[1, 1] * Y**2
        X, Y = X + cx, Y + cy
        ax.contour(X, Y, V, levels=[level], colors="k", linewidths=1.5)
        handles.append(matplotlib.lines.Line2D([], [], color="k", label="Riccati estimate (cut)"))
    ax.set_xlabel(_axis_label(nx))
    ax.set_ylabel(_axis_label(ny))
    ax.set_title(title)
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def mc_failures_markdown(failures: list[dict], base: Params) -> str:
    """Markdown table of :func:`mc_failures`, with the nominal clearance in its caption."""
    if not failures:
        return ""
    names = list(failures[0]["deviation_percent"])
    nominal_mm = 1e3 * (base.vehicle.cavity_radius - base.vehicle.R)
    lines = [f"| sample | {' | '.join(n.split('.', 1)[1] + ' [%]' for n in names)} | "
             f"Rc - R [mm] (nominal {nominal_mm:.1f}) | in planing [s] | diverged at [s] |",
             "|---" * (len(names) + 4) + "|"]
    for f in failures:
        devs = " | ".join(f"{f['deviation_percent'][n]:+.1f}" for n in names)
        lines.append(f"| {f['sample']} | {devs} | {1e3 * f['clearance_m']:.1f} | "
                     f"{f['time_in_planing_s']:.3f} | {f['diverged_at_s']:.3f} |")
    return "\n".join(lines) + "\n"


def mc_markdown(summaries: dict[str, dict]) -> str:
    """Markdown table: one row per controller (``summaries[name] = mc_summary(...)``)."""
    lines = ["| controller | runs | diverged | saturating | delta_c peak median / p95 [deg] | "
             "delta_c rate p95 [deg/s] | delta_f peak median / p95 [deg] | "
             "delta_f rate p95 [deg/s] | divergence time min / median [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, s in summaries.items():
        lines.append(
            f"| {name} | {s['n']} | {100 * s['fraction_diverged']:.1f} % | "
            f"{100 * s['fraction_saturating']:.1f} % | "
            f"{s['delta_c_peak_deg']['median']:.2f} / {s['delta_c_peak_deg']['p95']:.2f} | "
            f"{s['delta_c_peak_rate_deg_s']['p95']:.0f} | "
            f"{s['delta_f_peak_deg']['median']:.2f} / {s['delta_f_peak_deg']['p95']:.2f} | "
            f"{s['delta_f_peak_rate_deg_s']['p95']:.0f} | "
            + (f"{s['diverged_at_s']['min']:.3f} / {s['diverged_at_s']['median']:.3f} |"
               if s.get("diverged_at_s") else "- |"))
    return "\n".join(lines) + "\n"


def mc_figure(res: SweepResult, title: str = "Monte Carlo, +-10 % parameters"):
    """Histograms of the peak angle and rate of both actuators (runs that did not diverge)."""
    c = res.columns
    ok = ~c["diverged"].astype(bool)
    fig, axs = plt.subplots(2, 2, figsize=(8, 5.5))
    for i, u in enumerate(("delta_c", "delta_f")):
        axs[0, i].hist(c[f"{u}_peak_deg"][ok], bins=40)
        axs[0, i].set_xlabel(f"peak |{u}| [deg]")
        axs[1, i].hist(c[f"{u}_peak_rate_deg_s"][ok], bins=40)
        axs[1, i].set_xlabel(f"peak |{u}'| [deg/s]")
    for a in axs.ravel():
        a.set_ylabel("runs")
    fig.suptitle(f"{title} ({ok.sum()} of {len(res)} runs bounded)")
    fig.tight_layout()
    return fig


def sweeps_section(data: ShippedStudies, out, ellipses: dict | None = None) -> tuple[str, dict]:
    """Figures into ``out`` (``roa_<slug>.png``, ``mc_<slug>.png``), the Markdown section and
    the JSON-ready summary. ``ellipses[name]`` = (P, level[, centre]) draws an estimate over
    that controller's map."""
    out = Path(out)
    summary: dict = {"roa": {}, "monte_carlo": {}}
    for s in data.studies:
        summary["roa"][s.name] = s.roa_summary
        save(roa_figure(s.roa, s.x_ref, title=f"Empirical ROA, {s.name}",
                        ellipse=(ellipses or {}).get(s.name)), out / f"roa_{s.slug}.png")
        summary["monte_carlo"][s.name] = dict(s.mc_summary)
        save(mc_figure(s.mc, title=f"Monte Carlo +-10 %, {s.name}"), out / f"mc_{s.slug}.png")
    grid, n_mc = data.grid, data.n_mc
    md = ["## Sweeps: region of attraction and Monte Carlo", ""]
    md.append(f"Empirical region of attraction over (z0, w0) on a {grid}x{grid} grid, "
              f"q0 = theta0 = 0, 2 s, dt = 1e-4 s; attracted = bounded, settled, and within "
              f"{ATTRACTED_Z_M * 1e3:g} mm / {ATTRACTED_W_M_S:g} m/s of the steady state.")
    md.append("")
    md.append("| controller | grid | attracted | diverged |")
    md.append("|---|---|---|---|")
    for name, s in summary["roa"].items():
        ax = s["axes"]
        md.append(f"| {name} | z0 in [{ax['x0.z'][0]:g}, {ax['x0.z'][1]:g}] m, w0 in "
                  f"[{ax['x0.w'][0]:g}, {ax['x0.w'][1]:g}] m/s | "
                  f"{100 * s['fraction_attracted']:.1f} % | {100 * s['fraction_diverged']:.1f} % |")
    # the figures, by their path from the report beside this folder
    md += [""] + [f"![ROA map, {st.name}]({out.name}/roa_{st.slug}.png)" for st in data.studies]
    md += ["", f"Monte Carlo: {n_mc} Latin-hypercube samples of {', '.join(MC_PARAMETERS)} "
               f"within +-10 %, the gain designed for the nominal vehicle, z0 = 5 cm. "
               f"Saturating = some actuator demand beyond 20 deg or 600 deg/s at some time "
               f"(with ideal servos: what limited servos would clip).", "",
           mc_markdown(summary["monte_carlo"])]
    md += [f"![Monte Carlo, {st.name}]({out.name}/mc_{st.slug}.png)"
           for st in data.studies] + [""]
    for s in data.studies:
        n_div = round(s.mc_summary["fraction_diverged"] * n_mc)
        if 0 < n_div <= MC_FAILURES_SHOWN:
            md += [f"The {n_div} diverged run(s) of {s.name}, as deviations from the nominal "
                   f"parameters, with the cavity's clearance over the body at the transom:",
                   "", mc_failures_markdown(s.mc_failures, s.params)]
        summary["monte_carlo"][s.name]["diverged_runs"] = s.mc_failures
    return "\n".join(md) + "\n", summary
