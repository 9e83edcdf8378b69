"""The interactive report ``report.html``: one self-contained file rendered from data only.

Inputs: ``summary.json`` (the summary dict of ``hssv reproduce``) and ``report_data.npz``
(:mod:`hssv_casadi.report.report_data`: decimated time histories, ROA starts, sweep maps, Monte
Carlo samples). Nothing here simulates. The page carries one inlined copy of plotly.js and
loads nothing at view time (no CDN, no fonts, no MathJax).

Sections: the one-screen summary (verdict per design, the paper's claims beside the measured
values), zoomable time histories of the working runs with the angle and rate limit bands,
the diverging runs each on their own axes, ROA slices with the simulated starts, the
empirical ROA maps, the Monte Carlo scatter and histograms, and MPC solve-time histograms when
the summary has an ``mpc`` entry (see :func:`mpc_timings`). Degrees in every plot, labelled.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from ..base.files import atomic_write_text
from . import report_data
from .falsification_section import falsification_figure, falsification_table_html
from .summary_section import claims_rows, design_verdicts

DEG = 180.0 / math.pi
#: What the page may add to plotly.js [bytes]: the data of the full reproduce report is about
#: 1.5 MB (24 runs x 8 columns x 2001 float32 samples, base64) plus the sweeps.
DATA_BUDGET_BYTES = 3_500_000
#: One colour a design, the same in every figure (plotly's qualitative palette).
COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#7f7f7f", "#bcbd22", "#17becf")
OUTCOME_STYLE = {0: ("diverged", "#d62728", "x"), 1: ("bounded, not converged", "#ffbf00",
                                                      "square"),
                 2: ("converged / attracted", "#2ca02c", "circle")}
PLOT_CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": False}
#: Panels of the time-history figures: (column, scale, axis label, limit key or None).
HISTORY_PANELS = (("z", 1.0, "z [m]", None), ("theta", DEG, "theta [deg]", None),
                  ("delta_c", DEG, "delta_c [deg]", "delta_max_deg"),
                  ("delta_f", DEG, "delta_f [deg]", "delta_max_deg"),
                  ("delta_c_rate", DEG, "delta_c rate [deg/s]", "rate_max_deg_s"),
                  ("delta_f_rate", DEG, "delta_f rate [deg/s]", "rate_max_deg_s"))
STATE_SCALE = {"z": (1.0, "z [m]"), "w": (1.0, "w [m/s]"), "q": (DEG, "q [deg/s]"),
               "theta": (DEG, "theta [deg]"), "delta_c": (DEG, "delta_c [deg]"),
               "delta_f": (DEG, "delta_f [deg]")}


def plotly_js() -> str:
    """The plotly.js bundle shipped with the pinned plotly package."""
    return get_plotlyjs()


# --- figures ----------------------------------------------------------------------------------
def _design_of(run: str) -> tuple[str, bool, str]:
    """(design, with the pulse, actuator mode) of a headline run name."""
    design, mode = run.rsplit("_", 1)
    dist = design.endswith("_dist")
    return design.removesuffix("_dist"), dist, mode


def _colour(design: str, order: list[str]) -> str:
    if design not in order:
        order.append(design)
    return COLOURS[order.index(design) % len(COLOURS)]


def _limits(summary: dict) -> dict:
    for s in summary.get("headline", {}).values():
        if isinstance(s, dict) and "delta_max_deg" in s:
            return {"delta_max_deg": s["delta_max_deg"], "rate_max_deg_s": s["rate_max_deg_s"]}
    return {"delta_max_deg": 20.0, "rate_max_deg_s": 600.0}


def _limit_band(fig, lim: float, row: int, col: int) -> None:
    """The allowed band, shaded."""
    fig.add_hrect(y0=-lim, y1=lim, fillcolor="#2ca02c", opacity=0.07, line_width=0,
                  row=row, col=col)


def history_figure(runs: dict, summary: dict, title: str, order: list[str]):
    """The working runs on shared axes: depth, pitch, both actuators' angles and rates with
    the limit bands; one legend entry a run toggles it in every panel."""
    fig = make_subplots(rows=3, cols=2, shared_xaxes=True, vertical_spacing=0.06,
                        horizontal_spacing=0.09)
    lim = _limits(summary)
    for k, (col, scale, label, lim_key) in enumerate(HISTORY_PANELS):
        r, c = k // 2 + 1, k % 2 + 1
        if lim_key:
            _limit_band(fig, lim[lim_key], r, c)
            t_end = max(h["t"][-1] for h in runs.values())
            v = lim[lim_key]
            # the limits as a trace too: they set the axis range (headroom visible), and a
            # click on "limits" in the legend hides them and zooms onto the runs
            fig.add_scatter(x=[0.0, t_end, None, 0.0, t_end], y=[v, v, None, -v, -v],
                            mode="lines", name="limits", legendgroup="limits",
                            showlegend=k == 2, hoverinfo="skip",
                            line={"color": "#555", "dash": "dash", "width": 1}, row=r, col=c)
        for name, h in runs.items():
            design, _, mode = _design_of(name)
            fig.add_scatter(
                x0=h["t0"], dx=h["dt"], y=(h[col] * scale).astype(np.float32), mode="lines",
                name=name, legendgroup=name, showlegend=k == 0,
                line={"color": _colour(design, order), "width": 1.6,
                      "dash": "dot" if mode == "ideal" else "solid"},
                hovertemplate=f"{name}<br>t = %{{x:.4f}} s<br>{label} = %{{y:.4g}}"
                              "<extra></extra>", row=r, col=c)
        fig.update_yaxes(title_text=label, row=r, col=c)
    for c in (1, 2):
        fig.update_xaxes(title_text="t [s]", row=3, col=c)
    fig.update_layout(title=title, height=820, legend={"groupclick": "togglegroup"})
    return fig


def diverging_figure(runs: dict, order: list[str]):
    """Each diverging run on its own row of axes (depth, fin angle, fin rate), so its scale
    does not flatten the others."""
    names = list(runs)
    panels = (("z", 1.0, "z [m]"), ("delta_f", DEG, "delta_f [deg]"),
              ("delta_f_rate", DEG, "delta_f rate [deg/s]"))
    titles = [f"{n}: {p[2]}" for n in names for p in panels]
    fig = make_subplots(rows=len(names), cols=3, subplot_titles=titles,
                        vertical_spacing=min(0.08, 0.5 / max(len(names), 1)),
                        horizontal_spacing=0.07)
    for i, name in enumerate(names):
        h = runs[name]
        design, _, mode = _design_of(name)
        for j, (col, scale, label) in enumerate(panels):
            fig.add_scatter(x0=h["t0"], dx=h["dt"], y=(h[col] * scale).astype(np.float32),
                            mode="lines", name=name, legendgroup=name, showlegend=j == 0,
                            line={"color": _colour(design, order), "width": 1.4,
                                  "dash": "dot" if mode == "ideal" else "solid"},
                            row=i + 1, col=j + 1)
            fig.update_yaxes(title_text=label, row=i + 1, col=j + 1)
        fig.update_xaxes(title_text="t [s]", row=i + 1, col=1)
    fig.update_layout(title="Runs that diverge (each on its own axes; a run ends at its last "
                            "sample inside the bounds)",
                      height=max(320, 230 * len(names)), legend={"groupclick": "togglegroup"})
    return fig


def _ellipse(e: np.ndarray, n: int = 240) -> np.ndarray | None:
    """Boundary points (2, n) of {u : (u - c)^T P (u - c) <= level}, None if empty."""
    P = np.array([[e[0], e[1]], [e[1], e[2]]])
    level, centre = float(e[3]), e[4:6]
    if level <= 0.0:
        return None
    t = np.linspace(0.0, 2.0 * math.pi, n)
    L = np.linalg.cholesky(P / level)
    return np.linalg.solve(L.T, np.vstack([np.cos(t), np.sin(t)])) + centre[:, None]


def roa_figure(planes: dict):
    """Each plane of the Riccati estimate: its cut and the simulated starts by outcome."""
    names = list(planes)
    cols = 2 if len(names) > 1 else 1
    rows = math.ceil(len(names) / cols)
    fig = make_subplots(rows=rows, cols=cols, subplot_titles=names, vertical_spacing=0.14,
                        horizontal_spacing=0.1)
    shown = set()
    for k, plane in enumerate(names):
        p = planes[plane]
        r, c = k // cols + 1, k % cols + 1
        a, b = (str(v) for v in p["names"])
        (sa, la), (sb, lb) = STATE_SCALE.get(a, (1.0, a)), STATE_SCALE.get(b, (1.0, b))
        for code, (label, colour, symbol) in OUTCOME_STYLE.items():
            m = p["outcome"] == code
            if not m.any():
                continue
            fig.add_scatter(x=p["x"][m, 0] * sa, y=p["x"][m, 1] * sb, mode="markers",
                            name=label, legendgroup=label, showlegend=label not in shown,
                            marker={"color": colour, "symbol": symbol, "size": 5},
                            row=r, col=c)
            shown.add(label)
        pts = _ellipse(p["ellipse"])
        if pts is not None:
            fig.add_scatter(x=pts[0] * sa, y=pts[1] * sb, mode="lines",
                            name="Riccati estimate (cut)", legendgroup="estimate",
                            showlegend="estimate" not in shown, line={"color": "black"},
                            row=r, col=c)
            shown.add("estimate")
        fig.update_xaxes(title_text=la, row=r, col=c)
        fig.update_yaxes(title_text=lb, row=r, col=c)
    fig.update_layout(title="Region of attraction: the estimate's cut through each plane and "
                            "the simulated starts", height=430 * rows)
    return fig


def map_figure(maps: dict):
    """The empirical ROA maps of the sweeps: attracted / bounded / diverged over the grid."""
    names = list(maps)
    fig = make_subplots(rows=1, cols=len(names), subplot_titles=names,
                        horizontal_spacing=0.08)
    scale = [[0.0, "#d62728"], [0.333, "#d62728"], [0.333, "#ffbf00"], [0.667, "#ffbf00"],
             [0.667, "#2ca02c"], [1.0, "#2ca02c"]]
    for k, name in enumerate(names):
        m = maps[name]
        ax = [str(v) for v in m["names"]]
        xs, ys = np.unique(m["x"][:, 0]), np.unique(m["x"][:, 1])
        grid = np.full((ys.size, xs.size), np.nan)
        grid[np.searchsorted(ys, m["x"][:, 1]), np.searchsorted(xs, m["x"][:, 0])] = \
            m["outcome"]
        st = [a.removeprefix("x0.") for a in ax]
        (sa, la), (sb, lb) = (STATE_SCALE.get(s, (1.0, s)) for s in st)
        fig.add_heatmap(x=xs * sa, y=ys * sb, z=grid, zmin=-0.5, zmax=2.5, colorscale=scale,
                        showscale=k == 0, name=name,
                        colorbar={"tickvals": [0, 1, 2], "ticktext": [
                            "diverged", "bounded", "attracted"], "len": 0.8},
                        hovertemplate=f"{la} = %{{x:.4g}}<br>{lb} = %{{y:.4g}}<br>"
                                      "outcome %{z}<extra></extra>", row=1, col=k + 1)
        fig.update_xaxes(title_text=f"initial {la}", row=1, col=k + 1)
        fig.update_yaxes(title_text=f"initial {lb}", row=1, col=k + 1)
    fig.update_layout(title="Empirical region of attraction (sweeps; 0 diverged, 1 bounded "
                            "but elsewhere or not settled, 2 attracted)", height=430)
    return fig


def monte_carlo_figures(mcs: dict, summary: dict):
    """Scatter of peak fin angle against peak fin rate, and histograms of the four peaks."""
    lim = _limits(summary)
    cols = list(report_data.MC_PEAK_COLUMNS)
    scatter = go.Figure()
    for k, (name, m) in enumerate(mcs.items()):
        ok = ~m["diverged"]
        pk = m["peaks"]
        scatter.add_scatter(x=pk[ok, cols.index("delta_f_peak_deg")],
                            y=pk[ok, cols.index("delta_f_peak_rate_deg_s")], mode="markers",
                            name=f"{name} ({int((~ok).sum())} of {ok.size} diverged, "
                                 "not shown)",
                            marker={"color": COLOURS[k % len(COLOURS)], "size": 4,
                                    "opacity": 0.6})
    scatter.add_vline(x=lim["delta_max_deg"], line_dash="dash", line_color="#555")
    scatter.add_hline(y=lim["rate_max_deg_s"], line_dash="dash", line_color="#555")
    scatter.update_layout(title="Monte Carlo: peak fin angle and rate of each bounded run "
                                "(dashed: the limits)",
                          xaxis_title="peak |delta_f| [deg]",
                          yaxis_title="peak |delta_f rate| [deg/s]", height=480)
    labels = {"delta_c_peak_deg": "peak |delta_c| [deg]",
              "delta_c_peak_rate_deg_s": "peak |delta_c rate| [deg/s]",
              "delta_f_peak_deg": "peak |delta_f| [deg]",
              "delta_f_peak_rate_deg_s": "peak |delta_f rate| [deg/s]"}
    hist = make_subplots(rows=2, cols=2, subplot_titles=[labels[c] for c in cols])
    for k, (name, m) in enumerate(mcs.items()):
        ok = ~m["diverged"]
        for j, c in enumerate(cols):
            hist.add_histogram(x=m["peaks"][ok, j], name=name, legendgroup=name,
                               showlegend=j == 0, opacity=0.6, nbinsx=40,
                               marker={"color": COLOURS[k % len(COLOURS)]},
                               row=j // 2 + 1, col=j % 2 + 1)
            hist.update_xaxes(title_text=labels[c], row=j // 2 + 1, col=j % 2 + 1)
            hist.update_yaxes(title_text="runs", row=j // 2 + 1, col=j % 2 + 1)
    for j, c in enumerate(cols):
        key = "rate_max_deg_s" if "rate" in c else "delta_max_deg"
        hist.add_vline(x=lim[key], line_dash="dash", line_color="#555",
                       row=j // 2 + 1, col=j % 2 + 1)
    hist.update_layout(title="Monte Carlo: distribution of the peaks (bounded runs)",
                       barmode="overlay", height=640, legend={"groupclick": "togglegroup"})
    return scatter, hist


def _time_samples(obj, path=()) -> dict[str, np.ndarray]:
    """Lists of numbers under keys that name a time (``solve_time_s``, ``times_ms``, ...) in
    an MPC summary, as seconds (``_ms``/``_us`` keys scaled)."""
    out = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            key = str(k)
            if isinstance(v, list) and v and all(isinstance(x, (int, float)) and
                                                 not isinstance(x, bool) for x in v) \
                    and "time" in key:
                scale = 1e-3 if key.endswith("_ms") else 1e-6 if key.endswith("_us") else 1.0
                out[" / ".join(path + (key,))] = np.asarray(v, float) * scale
            elif isinstance(v, dict):
                out.update(_time_samples(v, path + (key,)))
    return out


def mpc_timings(summary: dict, arrays: dict) -> dict[str, np.ndarray]:
    """Solve-time samples [s] of the MPC: ``report_data`` arrays ``mpc_times:<name>`` and any
    list of numbers under a key with "time" in ``summary["mpc"]`` (empty without MPC)."""
    out = {k[len("mpc_times:"):]: np.asarray(v, float) for k, v in arrays.items()
           if k.startswith("mpc_times:")}
    if isinstance(summary.get("mpc"), dict):
        out.update(_time_samples(summary["mpc"]))
    return {k: v[np.isfinite(v)] for k, v in out.items() if np.isfinite(v).any()}


def mpc_figure(timings: dict):
    """Histograms of the MPC solve times [ms], one a solver, with their percentiles.

    Parameters
    ----------
    timings : dict of str to numpy.ndarray
        Solver name -> solve times [s].

    Returns
    -------
    plotly.graph_objects.Figure
        The overlaid histograms (p50, p95, p99 and the maximum in the legend).
    """
    fig = go.Figure()
    for k, (name, t) in enumerate(timings.items()):
        p50, p95, p99 = np.percentile(t * 1e3, [50, 95, 99])
        fig.add_histogram(x=t * 1e3, name=f"{name}: p50 {p50:.3g}, p95 {p95:.3g}, p99 "
                                          f"{p99:.3g}, max {t.max() * 1e3:.3g} ms",
                          opacity=0.6, nbinsx=60, marker={"color": COLOURS[k % len(COLOURS)]})
    fig.update_layout(title="MPC solve times", barmode="overlay", xaxis_title="solve time [ms]",
                      yaxis_title="solves", height=420)
    return fig


# --- page -------------------------------------------------------------------------------------
CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:0 auto;
max-width:1400px;padding:0 1.2em 3em;color:#222;line-height:1.35}
h1{font-size:1.45em;margin:.6em 0 .2em}h2{font-size:1.2em;margin:1.4em 0 .3em;
border-bottom:1px solid #ddd}table{border-collapse:collapse;font-size:.86em;margin:.4em 0}
td,th{border:1px solid #ddd;padding:3px 7px;vertical-align:top;text-align:left}
th{background:#f4f4f4}.v-works{background:#d9f2d9}.v-works-saturating{background:#fff2c2}
.v-diverges{background:#f8d0d0}.v-incomplete{background:#eee}nav a{margin-right:1em}
.note{color:#555;font-size:.88em}.fig{margin:.3em 0 1em}
"""


def _e(v) -> str:
    return html.escape(str(v))


def _num(v, spec=".4g") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, spec)


def summary_html(summary: dict) -> str:
    """The one-screen summary: verdict per design, then the paper's claims."""
    rows = []
    for v in design_verdicts(summary):
        cls = "v-" + v["verdict"].replace(", ", "-").replace(" ", "-")
        pulse = ((_num(v["largest_pulse_m_s2"], "g") if v["largest_pulse_m_s2"] is not None
                  else "none (&lt; 5)") if v["pulse_measured"] else "-")
        rows.append(f"<tr><td><b>{_e(v['design'])}</b><br><span class=note>"
                    f"{_e(v['description'])}</span></td><td class='{cls}'>{_e(v['verdict'])}"
                    f"</td><td>{_e(v['r0_limited'])}</td><td>{_e(v['pulse_limited'])}</td>"
                    f"<td>{_num(v['ideal_peak_rate_deg_s'])}</td><td>{pulse}</td></tr>")
    claims = "".join(f"<tr><td>{_e(a)}</td><td>{_e(b)}</td><td>{_e(c)}</td></tr>"
                     for a, b, c in claims_rows(summary))
    lim = _limits(summary)
    return (
        f"<p class=note>Limited servos: {lim['delta_max_deg']:g} deg, "
        f"{lim['rate_max_deg_s']:g} deg/s; from rest at z0 = 5 cm, r = 0, and with the pulse "
        "disturbance on w'.</p>"
        "<table><tr><th>design</th><th>verdict (limited servos)</th><th>r = 0</th>"
        "<th>pulse</th><th>peak rate asked of ideal servos [deg/s]</th>"
        "<th>largest pulse survived [m/s^2]</th></tr>" + "".join(rows) + "</table>"
        "<h3>The paper's claims beside the measured values</h3>"
        "<table><tr><th>paper</th><th>measured here</th><th>verdict</th></tr>" + claims +
        "</table>")


def robust_mpc_html(summary: dict) -> str:
    """The robust MPC's table (summary["robust_mpc"], report/robust_mpc_section.py): the
    onset's certified bounds and, per vehicle of the manoeuvre and variant, its planing
    contact; "" without that section."""
    r = summary.get("robust_mpc")
    if not isinstance(r, dict) or not r.get("runs"):
        return ""
    names = list(r["runs"])
    rows = []
    for i, row in enumerate(r["runs"][names[0]]):
        cells = []
        for k in names:
            x = r["runs"][k][i]
            if x.get("first_contact_s") is None:
                cells.append(f"<td>none (|w| {_num(x.get('peak_abs_w'), '.3g')} m/s)</td>")
            else:
                d = x.get("diverged_at_s")
                cells.append(f"<td class=v-diverges>contact from "
                             f"{_num(x['first_contact_s'], '.3f')} s"
                             + (f", diverges at {_num(d, '.3f')} s" if d is not None else "")
                             + "</td>")
        rows.append(f"<tr><td>{_e(row['label'])}</td><td>{_num(row.get('onset'), '.3f')}</td>"
                    + "".join(cells) + "</tr>")
    t = r.get("solve_time_ms", {})
    times = "; ".join(f"{_e(k)} p50 {_num(t.get(k, {}).get('p50'), '.3g')} ms, p95 "
                      f"{_num(t.get(k, {}).get('p95'), '.3g')} ms" for k in names)
    return (f"<p>The planing onset over the +-10 % box, proved by interval arithmetic: "
            f"<b>{_num(r.get('onset_lower'))} to {_num(r.get('onset_upper'))} m/s</b>. "
            "Transom bounds: " + ", ".join(f"{_e(k)} {_num(v)} m/s" for k, v in
                                           r.get("transom_w_max", {}).items()) +
            ". A 0.2 m depth change on the vehicles of the onset's worst corner, every MPC "
            "predicting with the nominal vehicle:</p><table><tr><th>vehicle</th>"
            "<th>onset [m/s]</th>" + "".join(f"<th>{_e(k)}</th>" for k in names) + "</tr>"
            + "".join(rows) + f"</table><p class=note>Solve times: {times}.</p>")


def _fig_html(fig, div_id: str) -> str:
    fig.update_layout(template="plotly_white", margin={"l": 60, "r": 20, "t": 70, "b": 50})
    return "<div class=fig>" + fig.to_html(full_html=False, include_plotlyjs=False,
                                           include_mathjax=False, div_id=div_id,
                                           config=PLOT_CONFIG) + "</div>"


def render(summary: dict, arrays: dict, title: str = "hssv_casadi: the paper's simulations "
                                                      "(Bai & Song 2022)") -> str:
    """The whole page as a string, from the summary dict and the report_data arrays."""
    sections: list[tuple[str, str, str]] = [("summary", "Summary", summary_html(summary))]
    hist = report_data.histories(arrays)
    headline = summary.get("headline", {})
    order: list[str] = []
    working = {k: h for k, h in hist.items()
               if headline.get(k, {}).get("diverged_at_s") is None}
    diverging = {k: h for k, h in hist.items() if k not in working}
    figs = []
    for dist, label in ((False, "r = 0"), (True, "pulse disturbance")):
        runs = {k: h for k, h in working.items() if _design_of(k)[1] == dist}
        if runs:
            figs.append(_fig_html(history_figure(
                runs, summary, f"Time histories, {label}: the runs that stay bounded "
                               "(dotted: ideal servos; shaded: inside the limits)", order),
                f"hist-{'pulse' if dist else 'r0'}"))
    if diverging:
        figs.append(_fig_html(diverging_figure(diverging, order), "hist-diverging"))
    if figs:
        sections.append(("histories", "Time histories and the design comparison",
                         "<p class=note>Drag to zoom, double-click to reset, click a legend "
                         "entry to hide a run. Samples every "
                         f"{report_data.HISTORY_STEP_S * 1e3:g} ms; the peaks in the tables "
                         "are from every RK4 step.</p>" + "".join(figs)))
    planes = report_data.grouped(arrays, "roa")
    maps = report_data.grouped(arrays, "map")
    roa = []
    if planes:
        roa.append(_fig_html(roa_figure(planes), "roa-slices"))
    if maps:
        roa.append(_fig_html(map_figure(maps), "roa-maps"))
    if roa:
        sections.append(("roa", "Region of attraction", "".join(roa)))
    mcs = report_data.grouped(arrays, "mc")
    if mcs:
        sc, hi = monte_carlo_figures(mcs, summary)
        sections.append(("monte-carlo", "Monte Carlo",
                         _fig_html(sc, "mc-scatter") + _fig_html(hi, "mc-hist")))
    timings = mpc_timings(summary, arrays)
    if timings:
        sections.append(("mpc", "MPC solve times", _fig_html(mpc_figure(timings), "mpc-times")))
    robust = robust_mpc_html(summary)
    if robust:
        sections.append(("robust-mpc", "Robust MPC", robust))
    if summary.get("falsification"):
        sections.append(("falsification", "Worst-case search",
                         falsification_table_html(summary["falsification"])
                         + _fig_html(falsification_figure(summary["falsification"]),
                                     "falsification-history")))
    nav = "".join(f"<a href='#{sid}'>{_e(t)}</a>" for sid, t, _ in sections)
    body = "".join(f"<section id='{sid}'><h2>{_e(t)}</h2>{content}</section>"
                   for sid, t, content in sections)
    return ("<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
            f"<title>{_e(title)}</title><meta name=viewport content='width=device-width'>"
            f"<style>{CSS}</style><script>{plotly_js()}</script></head><body>"
            f"<h1>{_e(title)}</h1><nav>{nav}</nav>{body}"
            "<p class=note>Rendered from summary.json and report_data.npz; the Markdown "
            "report.md has every table.</p></body></html>\n")


def write_report(folder, out: str | Path | None = None) -> Path:
    """Render ``folder/summary.json`` and ``folder/report_data.npz`` into ``report.html``
    (atomically; ``out`` overrides the path)."""
    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    arrays = report_data.read(folder / "report_data.npz")
    path = Path(out) if out is not None else folder / "report.html"
    return atomic_write_text(path, render(summary, arrays))
