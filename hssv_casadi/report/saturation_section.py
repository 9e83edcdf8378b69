"""Tables and figures of the certified regions with the servo limits (docs/saturation.md):
rendered from :mod:`hssv_casadi.studies.saturation_checks` results, never re-run."""

from __future__ import annotations

import math
from pathlib import Path


from ..plotting import figures as plots
from ..studies.saturation_checks import PROTOTYPE, TARGETS, SaturationStudy


def _ic(cert):
    if cert is None:
        return None
    ic = cert.intercepts()
    return ic["z"], ic["w"], math.degrees(ic["theta"])


def _fmt3(t):
    return "—" if t is None else f"{t[0]:.3g} m, {t[1]:.3g} m/s, {t[2]:.3g} deg"


def rows(studies) -> list[dict]:
    """One row a design of the saturation study: certified intercepts, checks, solve times.

    Parameters
    ----------
    studies : sequence of DesignStudy
        The designs' certificates, simulation checks and empirical regions.

    Returns
    -------
    list of dict
        Per design: each certificate's intercepts (SI units, radians), its solve time [s],
        its check (converged, total), the sector's y_max [m/s] and the conservatism ratios.
    """
    out = []
    for s in studies:
        r = {"design": s.name}
        for k in ("slab", "sector", "hull", "sos"):
            c = s.certificates.get(k)
            r[k] = _ic(c)
            r[f"{k}_solve_s"] = None if c is None else c.solve_time_s
            ck = s.checks.get(k)
            r[f"{k}_check"] = None if ck is None else (
                ck.counts()["inside"]["converged"] + ck.counts()["boundary"]["converged"],
                len(ck.inside) + len(ck.boundary))
        r["sector_y_max"] = None if s.certificates.get("sector") is None else \
            s.certificates["sector"].y_max
        r["ratio"] = None if s.empirical is None else s.empirical.ratios()
        r["at_least"] = None if s.empirical is None else \
            {k: v["at_least"] for k, v in s.empirical.axes.items()}
        out.append(r)
    return out


def markdown_table(studies) -> str:
    """The Markdown table of the saturation study, one row a design (see :func:`rows`).

    Parameters
    ----------
    studies : sequence of DesignStudy
        The designs to tabulate.

    Returns
    -------
    str
        The table, hull and SOS columns only when some design has them.
    """
    lines = ["| design | slab: z, w, theta intercepts | sector: z, w, theta (y_max) | "
             "starts converged (slab / sector) | conservatism z, w, theta | LMI solve [s] |",
             "|---|---|---|---|---|---|"]
    rs = rows(studies)
    titles = {"hull": "hull of ellipsoids", "sos": "quartic (SOS)"}
    extra = [k for k in titles if any(r[k] is not None for r in rs)]
    for k in extra:
        lines = [lines[0] + f" {titles[k]}: z, w, theta (starts converged) |", lines[1] + "---|"]
    for r in rs:
        ck = " / ".join("—" if r[f"{k}_check"] is None else f"{r[f'{k}_check'][0]}/"
                        f"{r[f'{k}_check'][1]}" for k in ("slab", "sector"))
        if r["ratio"] is None:
            rat = "—"
        else:
            rat = ", ".join(f"{'>=' if r['at_least'][a] else ''}{r['ratio'][a]:.2f}"
                            for a in ("z", "w", "theta"))
        sec = _fmt3(r["sector"]) + ("" if r["sector_y_max"] is None
                                    else f" ({r['sector_y_max']:.3g} m/s)")
        times = " / ".join("—" if r[f"{k}_solve_s"] is None else f"{r[f'{k}_solve_s']:.3f}"
                           for k in ("slab", "sector"))
        row = f"| {r['design']} | {_fmt3(r['slab'])} | {sec} | {ck} | {rat} | {times} |"
        for k in extra:
            hk = r[f"{k}_check"]
            row += f" {_fmt3(r[k])}" + ("" if hk is None else f" ({hk[0]}/{hk[1]})") + " |"
        lines.append(row)
    return "\n".join(lines)


def text_table(studies) -> str:
    """Plain-text summary for the terminal."""
    out = ["certified intercepts about the trim with the servo limits (slab | sector):"]
    for r in rows(studies):
        out.append(f"  {r['design']:14s} {_fmt3(r['slab'])}  |  {_fmt3(r['sector'])}")
        if r["hull"] is not None:
            out.append(f"    hull of ellipsoids (docs/saturation.md §7): {_fmt3(r['hull'])}")
        if r["sos"] is not None:
            out.append(f"    quartic form, SOS (docs/saturation.md §8): {_fmt3(r['sos'])}")
        for k in ("slab", "sector", "hull", "sos"):
            if r[f"{k}_check"] is not None:
                out.append(f"    {k}: {r[f'{k}_check'][0]} of {r[f'{k}_check'][1]} simulated "
                           f"starts converged")
        if r["ratio"] is not None:
            out.append("    conservatism (empirical / certified): " + ", ".join(
                f"{a} {r['ratio'][a]:.2f}" for a in ("z", "w", "theta")))
    return "\n".join(out)


def markdown(studies, figs: dict | None = None) -> str:
    """The saturation section of the report: title, what the numbers mean, the table, figures.

    Parameters
    ----------
    studies : sequence of DesignStudy
        The designs to tabulate.
    figs : dict, optional
        Figure key -> PNG path, linked by file name.

    Returns
    -------
    str
        The section's Markdown.
    """
    md = ["# Certified regions of attraction with the servo limits", "",
          "About the level trim (delta_ff = trim deflections, x_ref = trim), limited servos "
          "(20 deg, 600 deg/s), full model. Intercepts are the ellipsoid's half-widths along "
          "each axis through x_eq; conservatism = empirical / certified intercept along the "
          "axis (docs/saturation.md).", "", markdown_table(studies), ""]
    for k, p in (figs or {}).items():
        md.append(f"![{k}]({Path(p).name})")
    return "\n".join(md) + "\n"


def write_figures(studies, out_dir) -> dict:
    """Draw each design's certified region with the servo limits into ``out_dir``.

    Parameters
    ----------
    studies : sequence of DesignStudy
        The designs to draw.
    out_dir : str or os.PathLike
        The folder (created when missing) for ``fig_sat_roa_<design>.png``.

    Returns
    -------
    dict
        Figure key (``sat_roa_<design>``) -> the PNG's path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for s in studies:
        tag = "".join(ch if ch.isalnum() else "_" for ch in Path(s.name).stem)
        p = out / f"fig_sat_roa_{tag}.png"
        plots.save(plots.saturation_slice_figure(s, f"Certified region with the servo limits: {s.name}"), p)
        paths[f"sat_roa_{tag}"] = p
    return paths


def saturation_section(st: SaturationStudy, out: Path) -> tuple[str, dict]:
    """The section of `make reproduce` (Markdown, summary), figures written into ``out``."""
    studies, syn, trade = st.studies, st.synthesis, st.tradeoff
    figs = write_figures(studies, out)
    figs["sat_tradeoff"] = Path(out) / "fig_sat_tradeoff.png"
    plots.save(plots.saturation_tradeoff_figure(trade), figs["sat_tradeoff"])

    def f3(ic):
        return f"{ic['z']:.3g} m, {ic['w']:.3g} m/s, {math.degrees(ic['theta']):.3g} deg"
    syn_lines = ["| synthesis at alpha = 2 1/s | region decay [1/s] | certified z, w, theta | "
                 "meets 3 m / 1.5 m/s / 5 deg | beats prototype 2.1 / 1.18 / 3.3 | "
                 "max Re(pole) | LMI solve [s] |", "|---|---|---|---|---|---|---|"]
    for r in syn:
        ic = r["intercepts"]
        meets = all(ic[k] >= TARGETS[k] for k in TARGETS)
        beats = all(ic[k] > PROTOTYPE[k] for k in PROTOTYPE)
        miss = ", ".join(f"{k} {ic[k] / TARGETS[k]:.0%}" for k in TARGETS if ic[k] < TARGETS[k])
        syn_lines.append(f"| {r['case']} | {r['alpha_region']:g} | {f3(ic)} | "
                         f"{'yes' if meets else 'no (' + miss + ' of target)'} | "
                         f"{'yes' if beats else 'no'} | {r['max_real_pole']:.3g} | "
                         f"{r['solve_time_s']:.3f} |")
    hull_lines = ["| hull certificate at alpha = 2 1/s | region decay [1/s] | certified z, w, theta "
                  "| eta (>= 1 meets 3 m / 1.5 m/s / 5 deg) | coupling lam | linear loop: max "
                  "Re(pole), Lyapunov at 2 1/s | starts converged | LMI solves [s] |",
                  "|---|---|---|---|---|---|---|---|"]
    for row in st.hull:
        h, ck = row["result"], row["check"].counts()
        c = h.certificate
        ok = ck["inside"]["converged"] + ck["boundary"]["converged"]
        hull_lines.append(
            f"| {row['case']} | {h.alpha_region:g} | {f3(c.intercepts())} | {c.eta:.4f} "
            f"({'meets' if c.eta >= 1 else 'misses'}) | {c.lam:g} | "
            f"{h.linear['max_real_pole']:.3g}, {'yes' if h.linear['certified'] else 'no'} | "
            f"{ok}/{ck['n_inside'] + ck['n_boundary']} | {c.solve_time_s:.2f} |")
    sos_lines = []
    if st.sos is not None:
        ct = st.sos["contraction"]
        sos_lines = [
            "A quartic certificate (docs/saturation.md §8): {p(x) <= 1}, p a quartic form found "
            "by sum of squares with the same sector conditions, decaying strictly (the gauge "
            "p^(1/4) like e^(-alpha t)), for the strict box law synthesised at that alpha "
            "(sat-lmi at 2 1/s); the sector auxiliaries alternated with the form, each step "
            "certified and re-checked in numpy:", "",
            "| strict, box law at alpha | its start: the axes ellipsoid, eta | quartic eta by "
            "alternation | quartic: certified z, w, theta | eta (>= 1 meets the targets) | "
            "starts converged | solves [s] |", "|---|---|---|---|---|---|---|"]
        for row in st.sos["rows"]:
            q, qk = row["certificate"], row["check"].counts()
            ok = qk["inside"]["converged"] + qk["boundary"]["converged"]
            its = ", ".join(f"{h['eta']:.4f}" for h in q.iterations if "eta" in h)
            sos_lines.append(
                f"| {row['alpha']:g} 1/s | {q.ellipsoid_eta:.4f} | {its} | {f3(q.intercepts())} "
                f"| {q.eta:.4f} ({'meets' if q.eta >= 1 else 'misses'}) | "
                f"{ok}/{qk['n_inside'] + qk['n_boundary']} | {q.solve_time_s:.1f} |")
        sos_lines += [
            "",
            "How large could a strict certificate of the 2 1/s law be (docs/saturation.md §9)? "
            "From eta x each target (both signs), the points x_eq + e^(2 tau) (x(tau) - x_eq) at "
            f"tau = 0 (the starts), {', '.join(f'{t:g}' for t in ct.taus)} s must lie in "
            "any strict region that holds the start, so they must converge (and their own such "
            "points): "
            + ", ".join(f"eta {r['eta']:g}: " + ("passes" if r["passed"] else
                        f"fails ({r['generations'][-1]['not_converged']} of "
                        f"{r['generations'][-1]['points']} points do not converge)")
                        for r in ct.rows)
            + f". No strict region of any shape holds {ct.smallest_failing:g} x the targets "
            f"for this law; nothing found excludes {ct.largest_passing:g} x (necessary, not "
            "sufficient).", ""]
    tr_lines = ["| alpha [1/s] | certified z, w, theta (box objective, strict) |", "|---|---|"]
    for r in trade:
        tr_lines.append(f"| {r['alpha']:g} | "
                        + (f3(r["intercepts"]) if "intercepts" in r else r["error"]) + " |")
    aw = st.anti_windup["result"]
    rec = st.anti_windup["recovery"]
    offs = st.anti_windup["depth_offsets_m"]
    aw_lines = [
        "Anti-windup (ladrc-depth): a static anti-windup on the LESO, z_hat' += E phi (rows: "
        "the input row z_hat_2 and the disturbance estimate z_hat_3; columns: the angle and "
        "rate dead-zones of both servos), synthesised by LMI for the largest certified box "
        "with |E_ij| <= |b| (docs/saturation.md §6). Certified (box scale eta; z, w, theta "
        f"intercepts): without {aw.without.objective_value:.4f}, {_fmt3(_ic(aw.without))}; "
        f"with {aw.with_aw.objective_value:.4f}, {_fmt3(_ic(aw.with_aw))}.", "",
        "Recovery from a depth offset z0 (limited servos, no feed-forward, 10 s; converged = "
        "|z| < 1 mm):", "",
        "| z0 [m] | " + " | ".join(f"{z:g}" for z in offs) + " |",
        "|---|" + "---|" * len(offs)]
    for name, v in rec.items():
        aw_lines.append(f"| {name} | " + " | ".join("yes" if o else "no" for o in v) + " |")
    aw_lines += ["", "In the paper's scenarios (the headline table's ladrc-depth-aw rows) the "
                 "dead-zones are hardly active, so those runs are ladrc-depth's."]
    md = [
        "## Certified regions of attraction with the servo limits (docs/saturation.md)", "",
        "Ellipsoids {(x - x_eq)^T P (x - x_eq) <= 1} over the loop's states (plant, servos, "
        "LESO for the LADRC) from which the **full model with both limits** (20 deg, "
        "600 deg/s) and planing converges to the trim x_eq, by the generalized sector "
        "condition (LMI, Clarabel), each re-checked in numpy and by simulation: 100 starts "
        "inside and 100 on 0.99 x the boundary on the batch engine (10 s), which must all "
        "converge. Slab: kept below the planing onset (Fp = 0 there); sector: planing as a "
        "sector nonlinearity on a wider interval. Intercepts are the half-widths along each "
        "axis through x_eq; conservatism = empirical / certified intercept along the axis "
        "(the largest scanned offset up to which every start converged, steps of 0.25 x the "
        "intercept up to 6 x; '>=' when the scan never failed).", "",
        markdown_table(studies), "",
        "Synthesis (K on [x; delta], LMI in W = P^-1, Y = K W). Strict reading: V' <= "
        "-2 alpha V on the whole certified region. Relaxed reading: the linear loop keeps "
        "the 2 1/s floor (same P), the region decays at the smaller rate given. A row meets "
        "the targets only if all three intercepts do:", "",
        *syn_lines, "",
        "A richer certificate (docs/saturation.md §7): the convex hull of three ellipsoids, one "
        "stretched along each target axis, certified together by a composite quadratic "
        "Lyapunov function with common sector multipliers; the law is the best of three "
        "quadratic box syntheses. Its intercepts are the hull's, checked by simulation as "
        "above (100 inside, 100 on 0.99 x its boundary):", "",
        *hull_lines, "", *sos_lines,
        "Trade-off: the certified region against the decay-rate floor:", "",
        *tr_lines, "", *aw_lines, "",
        *[f"![{k}]({Path(p).name})" for k, p in figs.items()], "",
        f"(study computed in {st.elapsed_s:.1f} s)", ""]
    summary = {"designs": [s.as_dict() for s in studies],
               "synthesis": [{k: v for k, v in r.items() if k != "result"} for r in syn],
               "tradeoff": trade,
               "hull": [{"case": r["case"], "alpha_region": r["result"].alpha_region,
                         "certificate": r["result"].certificate.as_dict(),
                         "law": r["result"].law(), "linear": r["result"].linear,
                         "tried": r["result"].tried, "check": r["check"].counts()}
                        for r in st.hull],
               "sos": None if st.sos is None else {
                   "rows": [{"alpha": r["alpha"], "certificate": r["certificate"].as_dict(),
                             "check": r["check"].counts()} for r in st.sos["rows"]],
                   "contraction": st.sos["contraction"].as_dict()},
               "anti_windup": {"E": aw.aw.tolist(), "eta_without": aw.without.objective_value,
                               "eta_with": aw.with_aw.objective_value,
                               "intercepts_without": aw.without.intercepts(),
                               "intercepts_with": aw.with_aw.intercepts(),
                               "recovery": rec, "depth_offsets_m": list(offs)},
               "elapsed_s": st.elapsed_s}
    return "\n".join(md), summary


__all__ = ["markdown", "markdown_table", "text_table", "write_figures", "rows",
           "saturation_section"]
