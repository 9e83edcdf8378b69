"""The worst-case search section of the report (docs/falsification.md): per design the worst
vehicle CMA-ES finds in the +-10 % box, its robustness, and the Monte Carlo failure fraction
with its 95 % interval; and the columns the headline's robustness table gains from it."""

from __future__ import annotations

import html

import numpy as np
import plotly.graph_objects as go

from ..base.files import jsonable
from ..reproduction.falsification_study import FalsificationStudy

#: The headline's design names of the searched designs (the robustness table's rows).
HEADLINE_NAMES = {"ladrc": "ladrc-depth", "ladrc-aw": "ladrc-depth-aw"}


def _pct(x: float) -> str:
    return f"{100 * x:.3g} %"


def _ci(ci) -> str:
    return f"[{100 * ci[0]:.2g}, {100 * ci[1]:.3g}] %"


def worst_cell(row) -> str:
    """The worst vehicle found: its deviations [%] and robustness, as one table cell."""
    s = row.search
    dev = ", ".join(f"{k.split('.')[-1]} {v:+.0f}" for k, v in
                    s.space.deviations(s.worst_values).items())
    runs = f"{s.first_failure_run} run{'s' if s.first_failure_run != 1 else ''}"
    t_div = s.worst_summary.get("diverged_at_s")
    how = f"diverges at {t_div:.3g} s, " if t_div is not None else ""
    verdict = (f"fails ({how}robustness {s.worst_robustness:.3g}; first failure after {runs})"
               if s.falsified else f"none fails (least robustness {s.worst_robustness:.3g})")
    return f"{verdict}; {dev} %"


def mc_cell(row) -> str:
    """The Monte Carlo's diverged fraction with its 95 % interval, as one table cell."""
    return f"{row.mc_diverged}/{row.mc_n} = {_pct(row.mc_diverged / row.mc_n)} {_ci(row.mc_diverged_ci)}"


def robustness_columns(st: FalsificationStudy) -> dict[str, tuple[str, str]]:
    """headline design name -> (worst vehicle found, Monte Carlo fraction [95 % CI]): the
    cells the headline's robustness table gains."""
    return {HEADLINE_NAMES.get(r.design, r.design): (worst_cell(r), mc_cell(r))
            for r in st.designs}


def falsification_section(st: FalsificationStudy, out=None) -> tuple[str, dict]:
    """The section's Markdown and its summary (one entry a design)."""
    parts = " and ".join(st.spec.parts)
    md = ["## Worst-case search over the +-10 % box (docs/falsification.md)", "",
          f"For each design (designed at the nominal vehicle, limited servos, z0 = 5 cm, 2 s): "
          f"CMA-ES over the +-10 % box of (m, L, n, V, sigma, Cx0) minimising the robustness of "
          f"the spec *{parts}* (`{st.spec.formula(2.0)}`; < 0: violated), each generation one "
          f"call of the batch engine, {st.budget} runs a design ({st.mpc_budget} for the MPC, "
          f"one simulate_mpc a run); beside it the Monte Carlo of the same box (Latin "
          f"hypercube) with its Clopper-Pearson 95 % interval. A fraction of 0 of n is not 0: "
          f"its interval says how much the sample can miss.", "",
          "| design | worst vehicle found (deviations of m, L, n, V, sigma, Cx0) | "
          "Monte Carlo diverged [95 % CI] | Monte Carlo violating the spec [95 % CI] |",
          "|---|---|---|---|"]
    summary = {}
    for r in st.designs:
        md.append(f"| {r.design} | {worst_cell(r)} | {mc_cell(r)} | "
                  f"{r.mc_violated}/{r.mc_n} = {_pct(r.mc_violated / r.mc_n)} "
                  f"{_ci(r.mc_violated_ci)} |")
        summary[r.design] = jsonable({
            "search": r.search.to_json(),
            "monte_carlo": {"n": r.mc_n, "diverged": r.mc_diverged,
                            "diverged_ci95": list(r.mc_diverged_ci),
                            "violated": r.mc_violated,
                            "violated_ci95": list(r.mc_violated_ci)}})
    found = [r.design for r in st.designs if r.search.falsified and r.mc_violated == 0]
    if found:
        md += ["", f"The search finds a failing vehicle where the Monte Carlo sample saw none "
               f"fail: {', '.join(found)}."]
    md.append("")
    return "\n".join(md), summary


def with_columns(lines: list[str], st: FalsificationStudy) -> list[str]:
    """The headline's robustness table (``lines``: a text line, a blank, the header, the
    separator, the rows) with the two columns of :func:`robustness_columns`; a design the
    search did not fly gets "-"."""
    cols = robustness_columns(st)
    out = list(lines)
    head = next(i for i, ln in enumerate(out) if ln.startswith("| design |"))
    out[head] += " worst vehicle found (+-10 % box, docs/falsification.md) | Monte Carlo diverged [95 % CI] |"
    out[head + 1] += "---|---|"
    for i in range(head + 2, len(out)):
        if not out[i].startswith("| "):
            break
        name = out[i].split("|")[1].strip()
        worst, mc = cols.get(name, ("-", "-"))
        out[i] += f" {worst} | {mc} |"
    return out


def falsification_table_html(fz: dict) -> str:
    """The section's table for report.html, from ``summary["falsification"]``."""
    rows = []
    for design, d in fz.items():
        w, mc = d["search"]["worst"], d["monte_carlo"]
        dev = ", ".join(f"{k.split('.')[-1]} {v:+.0f}" for k, v in w["deviation_percent"].items())
        t_div = w["run"].get("diverged_at_s")
        verdict = (("fails" + (f" (diverges at {t_div:.3g} s)" if t_div is not None else "")
                    + f", first after {d['search']['first_failure_run']} runs")
                   if d["search"]["falsified"] else "none fails")
        lo, hi = mc["diverged_ci95"]
        rows.append(f"<tr><td><b>{html.escape(design)}</b></td><td>{html.escape(verdict)}</td>"
                    f"<td>{w['robustness']:.3g}</td><td>{html.escape(dev)} %</td>"
                    f"<td>{mc['diverged']}/{mc['n']} [{100 * lo:.2g}, {100 * hi:.3g}] %</td></tr>")
    return ("<p class=note>CMA-ES over the +-10 % box of (m, L, n, V, sigma, Cx0), each "
            "generation one batch call, minimising the robustness of no divergence and no "
            "planing contact (&lt; 0: violated; docs/falsification.md); the Monte Carlo of the "
            "same box with its Clopper-Pearson 95 % interval.</p>"
            "<table><tr><th>design</th><th>worst vehicle</th><th>robustness</th>"
            "<th>deviations m, L, n, V, sigma, Cx0</th><th>Monte Carlo diverged [95 % CI]</th>"
            "</tr>" + "".join(rows) + "</table>")


def falsification_figure(fz: dict):
    """The least robustness so far against the runs made, one line a design, on
    asinh(robustness) (a diverged run's is in the thousands, a safe one's below 4).

    Parameters
    ----------
    fz : dict
        ``summary["falsification"]``.

    Returns
    -------
    plotly.graph_objects.Figure
        The lines, the failure threshold (0) dashed.
    """
    fig = go.Figure()
    for design, d in fz.items():
        h = d["search"]["history"]
        r = np.array([p["robustness"] for p in h])
        fig.add_scatter(x=[p["runs"] for p in h], y=np.arcsinh(r), mode="lines+markers",
                        name=design, customdata=r,
                        hovertemplate="%{x} runs: robustness %{customdata:.4g}")
    fig.add_hline(y=0.0, line_dash="dash")
    fig.update_layout(title="Worst-case search: least robustness so far (below 0: a failing "
                            "vehicle found)", xaxis_title="runs", xaxis_type="log",
                      yaxis_title="asinh(least robustness)", height=440)
    return fig
