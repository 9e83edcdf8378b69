"""Tables and figures of the certified regions with the servo limits (docs/saturation.md):
rendered from :class:`hssv_casadi.saturation_checks.DesignStudy` objects, never re-run."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

DEG = 180.0 / math.pi
_UNITS = {"z": (1.0, "z - z_eq [m]"), "w": (1.0, "w - w_eq [m/s]"),
          "theta": (DEG, "theta - theta_eq [deg]")}


def _ic(cert):
    if cert is None:
        return None
    ic = cert.intercepts()
    return ic["z"], ic["w"], math.degrees(ic["theta"])


def _fmt3(t):
    return "—" if t is None else f"{t[0]:.3g} m, {t[1]:.3g} m/s, {t[2]:.3g} deg"


def rows(studies) -> list[dict]:
    out = []
    for s in studies:
        r = {"design": s.name}
        for k in ("slab", "sector"):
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
    lines = ["| design | slab: z, w, theta intercepts | sector: z, w, theta (y_max) | "
             "starts converged (slab / sector) | conservatism z, w, theta | LMI solve [s] |",
             "|---|---|---|---|---|---|"]
    for r in rows(studies):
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
        lines.append(f"| {r['design']} | {_fmt3(r['slab'])} | {sec} | {ck} | {rat} | {times} |")
    return "\n".join(lines)


def text_table(studies) -> str:
    """Plain-text summary for the terminal."""
    out = ["certified intercepts about the trim with the servo limits (slab | sector):"]
    for r in rows(studies):
        out.append(f"  {r['design']:14s} {_fmt3(r['slab'])}  |  {_fmt3(r['sector'])}")
        for k in ("slab", "sector"):
            if r[f"{k}_check"] is not None:
                out.append(f"    {k}: {r[f'{k}_check'][0]} of {r[f'{k}_check'][1]} simulated "
                           f"starts converged")
        if r["ratio"] is not None:
            out.append("    conservatism (empirical / certified): " + ", ".join(
                f"{a} {r['ratio'][a]:.2f}" for a in ("z", "w", "theta")))
    return "\n".join(out)


def markdown(studies, figs: dict | None = None) -> str:
    md = ["# Certified regions of attraction with the servo limits", "",
          "About the level trim (delta_ff = trim deflections, x_ref = trim), limited servos "
          "(20 deg, 600 deg/s), full model. Intercepts are the ellipsoid's half-widths along "
          "each axis through x_eq; conservatism = empirical / certified intercept along the "
          "axis (docs/saturation.md).", "", markdown_table(studies), ""]
    for k, p in (figs or {}).items():
        md.append(f"![{k}]({Path(p).name})")
    return "\n".join(md) + "\n"


def _ellipse(P2, level, centre, n=300):
    t = np.linspace(0, 2 * np.pi, n)
    if level <= 0:
        return None
    L = np.linalg.cholesky(P2 / level)
    u = np.vstack([np.cos(t), np.sin(t)])
    return (np.linalg.solve(L.T, u).T + centre).T


def slice_figure(study, title: str):
    """Certified ellipse slices (slab and sector), the empirical region's grid and the
    simulated starts (projected), on the z-w and z-theta planes."""
    from . import plots
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    names = list(study.loop.state_names)
    for ax, (a, b) in zip(axes, (("z", "w"), ("z", "theta"))):
        sa, la = _UNITS[a]
        sb, lb = _UNITS[b]
        ia, ib = names.index(a), names.index(b)
        xe = study.loop.x_eq
        if study.empirical is not None:
            ga, gb, out = study.empirical.slices[f"{a}-{b}"]
            A, B = np.meshgrid(ga - xe[ia], gb - xe[ib], indexing="ij")
            ok = out == "converged"
            ax.scatter((A[ok] * sa), (B[ok] * sb), s=7, c="tab:green", marker="s", alpha=0.35,
                       label="grid: converged")
            ax.scatter((A[~ok] * sa), (B[~ok] * sb), s=7, c="tab:red", marker="x", alpha=0.6,
                       label="grid: not converged")
        for key, col in (("slab", "k"), ("sector", "tab:blue")):
            c = study.certificates.get(key)
            if c is None:
                continue
            P2, lev, cen = c.slice((a, b))
            pts = _ellipse(P2, lev, cen - xe[[ia, ib]])
            if pts is not None:
                ax.plot(pts[0] * sa, pts[1] * sb, color=col, lw=1.8,
                        label=f"certified ({key})")
            ck = study.checks.get(key)
            if ck is not None:
                x = np.vstack([ck.inside, ck.boundary])
                ax.scatter((x[:, ia] - xe[ia]) * sa, (x[:, ib] - xe[ib]) * sb, s=4, c=col,
                           alpha=0.4, label=f"simulated starts ({key}, projected)")
        ax.set_xlabel(la)
        ax.set_ylabel(lb)
    axes[0].legend(fontsize=7, loc="upper right")
    return plots._finish(fig, title)


def write_figures(studies, out_dir) -> dict:
    from . import plots

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for s in studies:
        tag = "".join(ch if ch.isalnum() else "_" for ch in Path(s.name).stem)
        p = out / f"fig_sat_roa_{tag}.png"
        plots.save(slice_figure(s, f"Certified region with the servo limits: {s.name}"), p)
        paths[f"sat_roa_{tag}"] = p
    return paths


def tradeoff_figure(rows_, title="Certified region vs decay rate (synthesis)"):
    from . import plots
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    ok = [r for r in rows_ if "intercepts" in r]
    al = [r["alpha"] for r in ok]
    for ax, (k, s, lab, tgt) in zip(axes, (("z", 1.0, "z intercept [m]", 3.0),
                                           ("w", 1.0, "w intercept [m/s]", 1.5),
                                           ("theta", DEG, "theta intercept [deg]", 5.0))):
        ax.plot(al, [r["intercepts"][k] * s for r in ok], "o-", label="certified")
        ax.axhline(tgt, color="tab:red", ls="--", lw=1, label="target")
        ax.set_xlabel("decay rate alpha [1/s]")
        ax.set_ylabel(lab)
    axes[0].legend(fontsize=8)
    return plots._finish(fig, title)


__all__ = ["markdown", "markdown_table", "text_table", "write_figures", "slice_figure",
           "tradeoff_figure", "rows"]


# --- the `make reproduce` section ----------------------------------------------------------
#: Empirical map of the report: grid points per slice axis, scan points per axis side.
REPORT_GRID = 13
REPORT_SCAN = 24
TARGETS = {"z": 3.0, "w": 1.5, "theta": math.radians(5.0)}
PROTOTYPE = {"z": 2.1, "w": 1.18, "theta": math.radians(3.3)}


def _synthesis_rows():
    """Syntheses at alpha = 2: strict (the decay on the whole region) for each objective, and
    the relaxed reading (the linear part at 2 1/s, the region at a smaller rate)."""
    from .analysis.saturation_synthesis import synthesize

    cases = [("strict, box", dict(objective="box")), ("strict, axes", dict(objective="axes")),
             ("strict, logdet", dict(objective="logdet")),
             ("region 0.5 1/s, box", dict(objective="box", alpha_region=0.5)),
             ("region 0.25 1/s, box", dict(objective="box", alpha_region=0.25))]
    out = []
    for label, kw in cases:
        r = synthesize(alpha=2.0, **kw)
        c = r.certificate
        out.append({"case": label, "intercepts": c.intercepts(), "alpha_region": r.alpha_region,
                    "solve_time_s": r.synthesis_certificate.solve_time_s,
                    "max_real_pole": float(np.max(r.loop.poles.real)), "K": r.K.tolist(),
                    "result": r})
    return out


def saturation_section(model, out: Path) -> tuple[str, dict]:
    """Certified regions with the servo limits: every shipped design and the synthesised one,
    checked by simulation, the empirical region, the synthesis against the targets and the
    trade-off curve (docs/saturation.md)."""
    import time

    from . import saturation_checks as sc
    from .analysis.saturation_synthesis import tradeoff
    from . import plots

    t0 = time.perf_counter()
    kw = dict(model=model, grid=REPORT_GRID, scan=REPORT_SCAN)
    studies = [sc.design_study(n, lp, **kw) for n, lp in sc.shipped_loops()]
    syn = _synthesis_rows()
    strict = syn[0]["result"]
    studies.append(sc.design_study("sat-lmi (alpha 2, box)", strict.loop, objective="box",
                                   alpha=2.0, **kw))
    relaxed = syn[3]["result"]
    studies.append(sc.design_study("sat-lmi relaxed (lin. 2, region 0.5)", relaxed.loop,
                                   objective="box", alpha=0.5, sector=False, **kw))
    aw_md, aw_summary = anti_windup_block(model, studies, kw)
    figs = write_figures(studies, out)
    trade = tradeoff(alphas=(0.5, 1.0, 1.5, 2.0, 3.0), objective="box")
    figs["sat_tradeoff"] = out / "fig_sat_tradeoff.png"
    plots.save(tradeoff_figure(trade), figs["sat_tradeoff"])
    elapsed = time.perf_counter() - t0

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
    tr_lines = ["| alpha [1/s] | certified z, w, theta (box objective, strict) |", "|---|---|"]
    for r in trade:
        tr_lines.append(f"| {r['alpha']:g} | "
                        + (f3(r["intercepts"]) if "intercepts" in r else r["error"]) + " |")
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
        "(scans to 6 x the intercept; '>=' when the scan never failed).", "",
        markdown_table(studies), "",
        "Synthesis (K on [x; delta], LMI in W = P^-1, Y = K W). Strict reading: V' <= "
        "-2 alpha V on the whole certified region. Relaxed reading: the linear loop keeps "
        "the 2 1/s floor (same P), the region decays at the smaller rate given. A row meets "
        "the targets only if all three intercepts do:", "",
        *syn_lines, "", "Trade-off: the certified region against the decay-rate floor:", "",
        *tr_lines, "", aw_md, "",
        *[f"![{k}]({Path(p).name})" for k, p in figs.items()], "",
        f"(section computed in {elapsed:.1f} s)", ""]
    summary = {"designs": [s.as_dict() for s in studies],
               "synthesis": [{k: v for k, v in r.items() if k != "result"} for r in syn],
               "tradeoff": trade, "anti_windup": aw_summary, "elapsed_s": elapsed}
    return "\n".join(md), summary


#: Depth offsets [m] of the anti-windup's recovery test (no trim feed-forward: the headline's
#: conditions), limited servos, 10 s.
AW_DEPTH_OFFSETS = (0.2, 0.5, 1.0, 2.0, 3.0, 4.0)


def anti_windup_block(model, studies, kw) -> tuple[str, dict]:
    """The LADRC with and without the LMI anti-windup: certificates (box objective), their
    simulation checks (appended to ``studies``) and the recovery from depth offsets."""
    from . import controllers, saturation_checks as sc
    from .analysis.saturation_synthesis import synthesize_anti_windup
    from .batch import load_batch

    c = controllers.ladrc()
    r = synthesize_anti_windup(c.params(), objective="box")
    studies.append(sc.design_study("ladrc-depth (box)", r.loop_without, objective="box",
                                   sector=False, **kw))
    studies.append(sc.design_study("ladrc-depth-aw (box)", r.loop, objective="box",
                                   sector=False, **kw))
    bm = load_batch(getattr(model, "directory", None))
    x0 = np.zeros((len(AW_DEPTH_OFFSETS), len(bm.cl_states)))
    x0[:, 0] = AW_DEPTH_OFFSETS
    rec = {}
    for name, p in (("ladrc-depth", c.params()), ("ladrc-depth-aw", r.params(c.params()))):
        res = bm.run(p, x0, t_final=10.0, settling=False)
        ok = (~res.diverged) & (np.abs(res.x_final[:, 0]) < 1e-3)
        rec[name] = [bool(v) for v in ok]
    lines = ["Anti-windup (ladrc-depth): a static anti-windup on the LESO, z_hat' += E phi "
             "(rows: the input row z_hat_2 and the disturbance estimate z_hat_3; columns: the "
             "angle and rate dead-zones of both servos), synthesised by LMI for the largest "
             "certified box with |E_ij| <= |b| (docs/saturation.md §6). Certified (box "
             f"scale eta, z/w/theta intercepts): without {r.without.objective_value:.4f}, "
             f"{_fmt3(_ic(r.without))}; with {r.with_aw.objective_value:.4f}, "
             f"{_fmt3(_ic(r.with_aw))}. E = {np.array2string(r.aw, precision=4)}.", "",
             "Recovery from a depth offset z0 (limited servos, no feed-forward, 10 s; "
             "converged = |z| < 1 mm):", "",
             "| z0 [m] | " + " | ".join(f"{z:g}" for z in AW_DEPTH_OFFSETS) + " |",
             "|---|" + "---|" * len(AW_DEPTH_OFFSETS)]
    for name, v in rec.items():
        lines.append(f"| {name} | " + " | ".join("yes" if o else "no" for o in v) + " |")
    lines += ["", "In the paper's scenarios (the headline table's ladrc-depth-aw rows) the "
              "dead-zones are hardly active, so the runs are those of ladrc-depth."]
    summary = {"E": r.aw.tolist(), "eta_without": r.without.objective_value,
               "eta_with": r.with_aw.objective_value,
               "intercepts_without": r.without.intercepts(),
               "intercepts_with": r.with_aw.intercepts(), "recovery": rec,
               "depth_offsets_m": list(AW_DEPTH_OFFSETS)}
    return "\n".join(lines), summary
