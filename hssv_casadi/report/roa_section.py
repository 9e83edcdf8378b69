"""The ROA study rendered: its summary dict, its Markdown section and Figures 6 and 7, from a
:class:`~hssv_casadi.studies.roa_study.RoaStudy` (computed before, never here)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..plotting import figures as plots
from .report_data import ReportData
from ..analysis.lure.circle import sector
from ..analysis.lure.lure import INJECTIONS
from ..base.paper import PAPER_ROA
from ..studies.roa_study import (GRID_SPAN, LINEAR_PARTS, PROJECTION_PAIRS, THEORY_MODE,
                                 WIDE_FRACTION, RoaStudy)
from ..studies.roa_checks import CONVERGED_TOL


def _grid_extent(st: RoaStudy, lp: str, pair) -> dict:
    """Along each axis of a grid plane: the estimate's slice half-width and the largest
    distance from x_eq (along that axis, other coordinate at x_eq) at which every grid start
    up to it converged."""
    case = st.cases[(lp, "transom")]
    est = case.estimate
    ch = st.grids[(lp, pair)]
    names = case.lure.state_names
    out = {}
    for axis, other in ((pair[0], pair[1]), (pair[1], pair[0])):
        i, j = names.index(axis), names.index(other)
        on_axis = np.isclose(ch.x0[:, j], est.x_eq[j], rtol=0, atol=1e-12 * (1 + abs(est.x_eq[j])))
        d = ch.x0[on_axis, i] - est.x_eq[i]
        ok = ch.outcome[on_axis] == "converged"
        half = float(np.sqrt(est.c3 * np.linalg.inv(est.section(i, j))[0, 0]))
        reach = {}
        for sgn, key in ((1, "plus"), (-1, "minus")):
            m = np.sign(d) == sgn
            dd, oo = np.abs(d[m]), ok[m]
            order = np.argsort(dd)
            dd, oo = dd[order], oo[order]
            bad = np.nonzero(~oo)[0]
            reach[key] = float(dd[bad[0] - 1]) if bad.size and bad[0] > 0 else \
                (0.0 if bad.size else float(dd[-1]) if dd.size else math.nan)
            reach[key + "_all_converged_on_grid"] = bool(bad.size == 0)
        out[axis] = {"estimate_half_width": half, "converged_reach": reach}
    return out


def _estimate_dict(e) -> dict:
    return {"y_max": e.y_max, "beta": e.beta, "eps": e.eps, "eps_limit": e.eps_limit,
            "eps_optimised": e.eps_optimised, "c3": e.c3, "P": e.P,
            "residual": e.riccati.residual, "newton_steps": e.riccati.newton_steps,
            "asymmetry_before_symmetrising": e.riccati.asymmetry,
            "hurwitz_eps_shift": e.riccati.hurwitz_shift,
            "hurwitz_1_plus_beta_G": e.riccati.hurwitz_z,
            "min_re_1_plus_beta_G_shifted": e.riccati.z_min_real,
            "P_eigenvalues": np.linalg.eigvalsh(e.P), "log10_volume": e.log10_volume,
            "semi_axes": dict(zip(e.state_names, e.semi_axes())), "x_eq": e.x_eq}


def summary(st: RoaStudy) -> dict:
    """A JSON-able dict of every number of the study."""
    rho_pi_r2 = st.vehicle.rho * math.pi * st.vehicle.R ** 2
    cases = {}
    for (lp, inj), c in st.cases.items():
        e = c.estimate
        d = {
            "linear_part": lp, "injection": inj, "psi_unit": c.lure.psi_unit,
            "psi_gain": c.lure.psi_gain, "x_eq": c.lure.x_eq, "poles": {
                "real": c.lure.poles.real, "imag": c.lure.poles.imag},
            "sector_global": {"beta": c.sector_global.beta, "y_worst": c.sector_global.y_worst,
                              "attained": c.sector_global.attained},
            "sector_abs_y_3_5": {"beta": c.sector_paper.beta, "y_worst": c.sector_paper.y_worst},
            "circle": {"hurwitz": c.circle.hurwitz, "min_real_G": c.circle.min_real,
                       "omega_at_min_rad_s": c.circle.omega_at_min,
                       "beta_max": c.circle.beta_max, "holds_global": c.circle.holds,
                       "holds_abs_y_3_5": c.circle_paper.holds},
            "y_crit": c.y_crit,
            "paper_setting_error": c.paper_setting_error,
            "estimate_error": c.estimate_error,
        }
        if inj == "transom":
            d["sector_global"]["beta_normalised"] = c.sector_global.beta / rho_pi_r2
            d["normalisation_rho_pi_R2_kg_per_m"] = rho_pi_r2
        for key, e in (("estimate", c.estimate), ("wide_estimate", c.wide)):
            if e is not None:
                d[key] = _estimate_dict(e)
        d["wide_estimate_error"] = c.wide_error
        cases[f"{lp}/{inj}"] = d
    checks = {}
    for (lp, inj, tag, mode, where), ch in st.checks.items():
        checks[f"{lp}/{inj}/{tag}/{mode}/{where}"] = {"n": int(ch.outcome.size), **ch.counts(),
                                                "fraction_converged": ch.fraction_converged}
    grids = {}
    for (lp, pair), ch in st.grids.items():
        grids[f"{lp}/{pair[0]}-{pair[1]}"] = {"n": int(ch.outcome.size), **ch.counts(),
                                              "mode": ch.mode,
                                              "fraction_converged": ch.fraction_converged,
                                              "extent": _grid_extent(st, lp, pair)}
    return {"K": st.K, "vehicle": {"V": st.vehicle.V, "sigma": st.vehicle.sigma,
                                   "convention": st.vehicle.convention},
            "cases": cases, "simulation_checks": checks, "grids": grids,
            "paper": {**PAPER_ROA, **st.paper}, "settings": st.settings, "seconds": st.seconds}


def _f(v, fmt="{:.4g}"):
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf"
    return fmt.format(v)


def markdown(st: RoaStudy, figures: dict | None = None) -> str:
    """The Markdown section: setup, tables (ours, simulation check, paper vs ours), figures."""
    figures = figures or {}
    c4 = st.cases[("4-state", "transom")]
    xe = c4.lure.x_eq
    rho_pi_r2 = st.vehicle.rho * math.pi * st.vehicle.R ** 2
    L = ["## Circle criterion and region of attraction (Figures 6-7)", "",
         "Lur'e form (docs/model.md §7, docs/roa.md): x' = A (x - x_eq) + B u, y = w - w_eq, "
         "u = -psi(y), psi(y) = -k [Fp(w_eq + y) - Fp(w_eq)] in the sector [0, beta]. Linear "
         "part: the plant under u = K x (4 states, the paper's; simulated with "
         "`Actuators(mode=\"no_lag\")`) or with the 300/(s+300) servos (6 states, "
         "`mode=\"ideal\"`). Injections: `transom` (the planing column dx'/dFp, psi in N, "
         "exact) and `delta_c` (the paper's: through the cavitator column, psi in rad of "
         "equivalent deflection, exact in the w row only). Gravity without trim feed-forward "
         f"moves the equilibrium to x_eq = [z {xe[0]:.5g} m, w {xe[1]:.5g} m/s, "
         f"q {xe[2]:.3g} rad/s, theta {xe[3]:.5g} rad]; the sector is taken about it.", "",
         "| linear part | injection | beta global [worst y] | beta on abs(y) <= 3.5 | "
         "beta_max of the criterion [omega rad/s] | global | abs(y) <= 3.5 | y_crit [m/s] |",
         "|---|---|---|---|---|---|---|---|"]
    for (lp, inj), c in st.cases.items():
        u = f"{c.lure.psi_unit} s/m"
        L.append(f"| {lp} | {inj} | {c.sector_global.beta:.5g} {u} [{c.sector_global.y_worst:.4g}]"
                 f" | {c.sector_paper.beta:.5g} | {_f(c.circle.beta_max, '{:.5g}')} "
                 f"[{c.circle.omega_at_min:.4g}] | {'holds' if c.circle.holds else 'fails'} | "
                 f"{'holds' if c.circle_paper.holds else 'fails'} | {_f(c.y_crit, '{:.4f}')} |")
    L += ["", f"In the normalised units of docs/model.md §3 (Fp / (rho pi R^2), rho pi R^2 = "
          f"{rho_pi_r2:.4f} kg/m) the transom beta is {c4.sector_global.beta / rho_pi_r2:.4g} "
          "(and beta_max scales the same way: the verdict does not depend on the unit). "
          "y_crit: the largest interval abs(y) <= y_crit on which the sector is below beta_max "
          "(the finite-interval version of the criterion).", "",
          "Riccati (36) estimates {(x - x_eq)^T P (x - x_eq) <= c3} (eps chosen for the volume; "
          "y_max: the volume-optimal interval of the transom injection unless given):", "",
          "| linear part | injection | y_max [m/s] | beta | eps (limit) | c3 | residual | "
          "log10 volume | semi-axes z [m], w [m/s], q [deg/s], theta [deg] |",
          "|---|---|---|---|---|---|---|---|---|"]
    for (lp, inj), c in st.cases.items():
        for tag, e, err in (("optimal", c.estimate, c.estimate_error),
                            ("wide", c.wide, c.wide_error)):
            if e is None:
                L.append(f"| {lp} | {inj} ({tag}) | - | - | - | - | - | - | none: {err} |")
                continue
            ax = e.semi_axes()
            L.append(f"| {lp} | {inj} ({tag}) | {e.y_max:.5g} | {e.beta:.4g} | {e.eps:.3g} "
                     f"({e.eps_limit:.3g}) | {e.c3:.5g} | {e.riccati.residual:.1e} | "
                     f"{e.log10_volume:.3f} | {ax[0]:.3g}, {ax[1]:.3g}, "
                     f"{math.degrees(ax[2]):.3g}, {math.degrees(ax[3]):.3g} |")
    ests = [e for c in st.cases.values() for e in (c.estimate, c.wide) if e is not None]
    all_ok = all(np.linalg.eigvalsh(e.P).min() > 0 and e.riccati.hurwitz_shift
                 and e.riccati.hurwitz_z and e.riccati.z_min_real > 0 for e in ests)
    L += ["", f"optimal: the volume-optimal y_max (or the one given); wide: y_max = "
          f"{WIDE_FRACTION} y_crit, where the sector includes planing. Residual: relative, of "
          "Eq. 36 (target 1e-9). "
          + ("Every P above is symmetric positive definite and both Hurwitz conditions hold "
             "(eps/2 I + A; 1 + beta G(s - eps/2): its zeros and its real part on the axis)."
             if all_ok else "NOT every estimate passed the checks: see roa_summary.json.")]
    if st.checks:
        L += ["", f"Check by simulation (compiled RK4, dt = 1e-4 s, t_final = "
              f"{st.settings['t_final_s']:g} s, seed {st.settings['seed']}). Converged: no "
              "divergence and every plant state within "
              + ", ".join(f"{k} {v:g}" for k, v in CONVERGED_TOL.items())
              + " (SI) of x_eq at t_final; other: bounded but not there (e.g. a planing "
              "equilibrium); diverged: a state grew beyond 100x its start's offset from x_eq (at "
              "least the simulator's default bounds). 4-state starts with servos "
              "start the servos at delta = K x0.", "",
              "| estimate | simulated with | starts | converged | other | diverged | fraction |",
              "|---|---|---|---|---|---|---|"]
        for (lp, inj, tag, mode, where), ch in st.checks.items():
            k = ch.counts()
            L.append(f"| {lp}/{inj} ({tag}) | {mode} | {ch.outcome.size} {where} | {k['converged']} | "
                     f"{k['other']} | {k['diverged']} | {ch.fraction_converged:.3f} |")
    if st.grids:
        L += ["", f"Grids well beyond the estimate (planes through x_eq, {GRID_SPAN:g}x the "
              "slice's half-widths either side, the other states at x_eq, "
              f"{st.settings['grid_n']}^2 starts each): where the true region ends along each "
              "axis through x_eq.", "",
              "| linear part | plane | servos | converged / n | axis: estimate half-width -> "
              "all converged up to (+ / -) |", "|---|---|---|---|---|"]
        for (lp, pair), ch in st.grids.items():
            ext = _grid_extent(st, lp, pair)
            parts = []
            for ax_name, e in ext.items():
                r = e["converged_reach"]
                s = DEG_SCALE.get(ax_name, 1.0)
                more = lambda k: "+" if r[k + "_all_converged_on_grid"] else ""  # noqa: E731
                parts.append(f"{ax_name}: {e['estimate_half_width'] * s:.3g} -> "
                             f"{r['plus'] * s:.3g}{more('plus')} / {r['minus'] * s:.3g}"
                             f"{more('minus')}")
            L.append(f"| {lp} | {pair[0]}-{pair[1]} | {ch.mode} | "
                     f"{ch.counts()['converged']} / {ch.outcome.size} | {'; '.join(parts)} |")
        L += ["", "(q, theta in deg/s, deg; a trailing + means the whole grid line converged.)"]
    p = st.paper
    ct = st.cases[("4-state", "transom")]
    cd = st.cases[("4-state", "delta_c")]
    et, ed = ct.estimate, cd.estimate
    L += ["", "### The paper's numbers beside ours", "",
          "| quantity | paper | this model (4-state, K = the default gain) | why they differ |",
          "|---|---|---|---|",
          f"| beta, global sector | 85 | transom {ct.sector_global.beta:.4g} N s/m "
          f"({ct.sector_global.beta / rho_pi_r2:.4g} normalised); delta_c "
          f"{cd.sector_global.beta:.4g} rad s/m | the paper's unit and planing formula are not "
          "stated (its Eq. 16 is misprinted, docs/model.md §8.4); its 85 is close to our normalised "
          "value, which may be its origin (not verifiable) |",
          f"| beta on abs(Vy) <= 3.5 | 76 (eps = 0.02) | {ct.sector_paper.beta:.4g} / "
          f"{cd.sector_paper.beta:.4g}" + (
              f" (same as global) | psi(y)/y peaks at y = {ct.sector_global.y_worst:.3g} m/s "
              "inside 3.5, so the interval sector equals the global one: a smaller beta on 3.5 "
              "is impossible for this force |"
              if abs(ct.sector_global.y_worst) <= PAPER_ROA["y_max"] else
              " | the interval excludes the peak of psi(y)/y |"),
          f"| circle criterion, global | fails | {'holds' if ct.circle.holds else 'fails'} "
          f"(beta_max {ct.circle.beta_max:.4g} / {cd.circle.beta_max:.4g}, sector "
          f"{ct.sector_global.beta:.4g} / {cd.sector_global.beta:.4g}) | "
          f"{'disagrees' if ct.circle.holds else 'agrees'} |",
          "| Riccati on abs(Vy) <= 3.5, eps = 0.02 | solved | "
          + (f"no solution: {ct.paper_setting_error} | the sector on 3.5 "
             f"({ct.sector_paper.beta:.4g}) exceeds beta_max ({ct.circle.beta_max:.4g}) |"
             if ct.paper_setting_error else "solved | - |"),
          f"| P | Eq. 38, z row and column zero, eigenvalues "
          f"{', '.join(f'{v:.3g}' for v in p['P_eigenvalues'])} | full rank (table above) | "
          "a zero z row cannot solve (36) when K feeds z back (A's z column = B K_z != 0): "
          f"residual of the paper's P with its own K, beta 76, eps 0.02: "
          f"{p['riccati_residual_paper_P_paper_K']:.3g} |",
          f"| c3 | 21.3611 | {_f(et.c3 if et else None)} (transom, y_max {_f(et.y_max if et else None)}), "
          f"{_f(ed.c3 if ed else None)} (delta_c) | the paper's own P gives c3 = y_max^2 / "
          f"(c P^+ c^T) = {p['c3_from_P_on_abs_w_3_5']:.4f} on abs(Vy) = 3.5, not 21.36 |",
          "| closed loop of the paper's K (Eq. 32) | stable (claimed) | poles "
          + ", ".join(f"{complex(a, b):.4g}" for a, b in zip(p["paper_K_poles"]["real"],
                                                              p["paper_K_poles"]["imag"]))
          + " | its K does not stabilise this model (docs/model.md §6) |"]
    for key, path in figures.items():
        L += ["", f"![{key}]({Path(path).name})"]
    return "\n".join(L) + "\n"


DEG_SCALE = {"q": 180.0 / math.pi, "theta": 180.0 / math.pi}


def write_figures(st: RoaStudy, out_dir) -> dict:
    """Figures 6 and 7 (projections and grids for each linear part), written atomically."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    ct = st.cases[("4-state", "transom")]
    y = np.linspace(-6.0, 6.0, 2401)
    y = y[y != 0]
    ratio = ct.lure.psi(y) / y
    e = ct.estimate
    secs = [("global", ct.sector_global)]
    if e is not None:
        secs.append((f"abs(y) <= {e.y_max:.3g}", sector(ct.lure, e.y_max)))
    cases = []
    for inj in INJECTIONS:
        c4, c6 = st.cases[("4-state", inj)], st.cases[("6-state", inj)]
        cases.append((inj, [("4-state", c4.circle.nyquist), ("6-state (servos)",
                                                              c6.circle.nyquist)],
                      c4.circle, c4.lure.psi_unit))
    paths["fig06"] = out / "fig06_nyquist.png"
    plots.save(plots.nyquist_figure((y, ratio, secs), cases), paths["fig06"])
    for lp in LINEAR_PARTS:
        case = st.cases[(lp, "transom")]
        if case.estimate is None:
            continue
        checks = [(f"{mode} {where}", ch)
                  for (l2, inj, tag, mode, where), ch in st.checks.items()
                  if l2 == lp and inj == "transom" and tag == "optimal"
                  and mode == THEORY_MODE[lp]]
        tag = lp.split("-")[0]
        paths[f"fig07_{tag}"] = out / f"fig07_roa_{tag}state.png"
        plots.save(plots.roa_projection_figure(
            case.estimate, checks, list(PROJECTION_PAIRS),
            f"Fig. 7: ROA estimate, {lp} linear part, transom injection "
            f"(y_max = {case.estimate.y_max:.4g} m/s)"), paths[f"fig07_{tag}"])
        grids = [(pair, ch) for (l2, pair), ch in st.grids.items() if l2 == lp]
        if grids:
            paths[f"fig07b_{tag}"] = out / f"fig07b_roa_grid_{tag}state.png"
            extra = [("wide estimate", case.wide)] if case.wide is not None else []
            plots.save(plots.roa_grid_figure(case.estimate, grids,
                                             f"Fig. 7b: {lp}, where the true region ends",
                                             extra=extra),
                       paths[f"fig07b_{tag}"])
    return paths


def roa_section(st: RoaStudy, out_dir, data: ReportData | None = None) -> tuple[str, dict]:
    """For the main report, from the computed study (:func:`hssv_casadi.studies.roa_study.study`
    with the defaults): write Figures 6 and 7 into ``out_dir``, return (Markdown section,
    summary dict). ``data`` keeps the grid starts of each plane and the estimate's cut through
    it (the grids vary two states about x_eq, the others held there) for report.html."""
    figs = write_figures(st, out_dir)
    if data is not None:
        for (lp, pair), ch in st.grids.items():
            est = st.cases[(lp, "transom")].estimate
            cols = [list(est.state_names).index(a) for a in pair]
            data.add_roa_plane(f"{lp}/{pair[0]}-{pair[1]}", pair, ch.x0[:, cols], ch.outcome,
                               est.slice(pair, est.x_eq))
    return markdown(st, figs), summary(st)
