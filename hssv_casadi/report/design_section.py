"""The robust-design section of the main report (``make reproduce``).

:func:`hssv_casadi.reproduction.design_study.design_study` computes, from the model and the analysis
modules only:

* the robust pole assignment for the paper's poles at V = 75 m/s, beside scipy YT, KNV0 and
  python-control place, and the paper's printed K (Eq. 32) with its eigenvalues on both
  conventions;
* the +-10 % parameter study (Bauer-Fike bound, fraction stable) for the robust and YT gains;
* the operating-point sweep (V = 50..100 m/s, four cavitation numbers);
* the paper's first scenario (Figures 2-4 set-up) with the robust and the YT gain;

and :func:`render` writes its figures atomically into ``out_dir`` and returns (Markdown,
summary dict).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..plotting import figures as plots
from ..analysis.design.robustness import PERTURBED_PARAMETERS
from ..base.paper import PAPER_KAPPA_F, PAPER_POLES
from ..reproduction.design_study import ROBUSTNESS_REL, ROBUSTNESS_SEED, DesignStudy


def _k_block(K) -> str:
    return "\n".join("  ".join(f"{v:12.6g}" for v in row) for row in np.asarray(K))


def _eigs(lam) -> str:
    return ", ".join(f"{z.real:.4g}" if abs(z.imag) < 1e-9 * max(abs(z), 1) else
                     f"{z.real:.4g}{z.imag:+.4g}j" for z in lam)


def render(st: DesignStudy, out_dir) -> tuple[str, dict]:
    """The section from a computed :class:`~hssv_casadi.reproduction.design_study.DesignStudy`."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    res, yt, knv, cp = st.res, st.yt, st.knv, st.cp
    K_paper, paper, study, sweep = st.K_paper, st.paper, st.study, st.sweep
    scen, scen_note = st.scenarios, st.scenarios_note
    n_samples = st.n_samples
    paper_lam = {c: np.array([complex(*z) for z in paper[c]["eigenvalues"]]) for c in paper}
    plots.save(plots.robustness_figure({k: study[k] for k in ("robust", "YT")}),
               out_dir / "design_robustness.png")
    plots.save(plots.design_sweep_figure(sweep), out_dir / "design_sweep.png")

    lines = [
        "## Robust pole assignment (paper section 3.1, done right)",
        "",
        f"Poles {PAPER_POLES} at V = 75 m/s, sigma = 0.03, s = +1, linearised at level flight "
        "(exact CasADi Jacobians). kappa_F = ||X||_F ||X^-1||_F; 'min' is its smallest value "
        "over the scaling of the eigenvectors (a property of K: the sum of the eigenvalue "
        "condition numbers), 'unit' is with unit-length eigenvectors (what scipy returns). "
        "Robust: the paper's steps 1-4 (QR bases, BFGS with an Armijo-Goldstein line "
        f"search, analytic gradient), {res.n_starts} starts (YT, KNV0, random with seed "
        f"{res.seed}), best from '{res.start}' after {res.iterations} iterations.",
        "",
        "| design | kappa_F min | kappa_F unit | kappa_2 unit | closed-loop eigenvalues |",
        "|---|---|---|---|---|",
        f"| robust (this) | {res.kappa_F:.6g} | {res.kappa_F_unit:.6g} | "
        f"{res.kappa_2_unit:.6g} | {_eigs(res.achieved_poles)} |",
    ]
    for b in (yt, knv, cp):
        if b.K is None:
            lines.append(f"| {b.method} | - | - | - | {b.note} |")
        else:
            lines.append(f"| {b.method} | {b.kappa_F:.6g} | {b.kappa_F_unit:.6g} | "
                         f"{b.kappa_2_unit:.6g} | {_eigs(b.poles)} |")
    lines += [
        f"| paper Eq. 32, s = +1 | {paper['consistent']['kappa_F']:.6g} | - | - | "
        f"{_eigs(paper_lam['consistent'])} |",
        f"| paper Eq. 32, s = -1 | {paper['published']['kappa_F']:.6g} | - | - | "
        f"{_eigs(paper_lam['published'])} |",
        "",
        f"Accepted: {res.accepted} ({res.reason}). The paper reports kappa_F = "
        f"{PAPER_KAPPA_F:.5g} for its K, which does not place the poles on either form of "
        "the model (docs/model.md §6): with s = +1 its closed loop has a pair at "
        f"{_eigs(paper_lam['consistent'][2:3])} (unstable), with s = -1 two positive real "
        "eigenvalues.",
        "",
        "K, rows [delta_c, delta_f], columns [z, w, q, theta], delta = +K x:",
        "",
        "```",
        "robust:", _k_block(res.K),
        "scipy YT:", _k_block(yt.K),
        "paper Eq. 32 (as printed):", _k_block(K_paper),
        "```",
        "",
    ]
    srob = {k: v.summary() for k, v in study.items()}
    lines += [
        f"### Parameter errors of +-{ROBUSTNESS_REL * 100:g} %",
        "",
        f"{', '.join(PERTURBED_PARAMETERS)} each multiplied by an independent uniform factor "
        f"in [0.9, 1.1] ({n_samples} samples, seed {ROBUSTNESS_SEED}; "
        f"{srob['robust']['n_valid']} are valid vehicles), re-linearised exactly; E = "
        "(A_p + B_p K) - (A + B K). Bauer-Fike: every perturbed eigenvalue lies within "
        "kappa_2(X) ||E||_2 of a nominal one (kappa_2, not kappa_F: kappa_2 <= kappa_F, so "
        "the paper's kappa_F ||E||_2 is valid but looser).",
        "",
        "| gain | kappa_2 | stable | max shift [1/s] | median shift | max shift / "
        "kappa_2 ||E|| | Bauer-Fike holds | worst max Re [1/s] | Re range of the slowest pole |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, s in srob.items():
        slow = min(s["pole_spread"], key=lambda d: abs(complex(*d["nominal"])))
        lines.append(
            f"| {k} | {s['kappa_2']:.4g} | {s['fraction_stable'] * 100:.1f} % | "
            f"{s['max_shift']:.4g} | {s['median_shift']:.4g} | "
            f"{s['max_shift_over_bound_2']:.3g} | {s['bauer_fike_holds'] * 100:.0f} % | "
            f"{s['worst_max_real']:.4g} | [{slow['real_min']:.4g}, {slow['real_max']:.4g}] |")
    lines += ["", "![robustness](design_robustness.png)", ""]
    lines += [
        "### Across operating points",
        "",
        "Robust design of the same poles at each (V, sigma), level-flight trim without "
        "planing. Stability radius: the smallest ||E||_2 (complex, unstructured) moving an "
        "eigenvalue of A + B K to the imaginary axis; Bauer-Fike guarantees at least "
        "5/kappa_2. Gain margin: the closed loop A + k B K is stable for k in "
        "[k_lo, k_hi] (k_hi = inf: up to 100).",
        "",
        "| V [m/s] | sigma | trim delta_c / delta_f [deg] | within limits | kappa_F robust "
        "/ YT | K (delta_c row; delta_f row) | max Re [1/s] | stability radius | k_lo |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sweep.rows():
        K = np.asarray(r["K"])
        ks = "; ".join(" ".join(f"{v:.4g}" for v in row) for row in K)
        lines.append(
            f"| {r['V']:g} | {r['sigma']:g} | {r['trim_delta_c_deg']:.3f} / "
            f"{r['trim_delta_f_deg']:.3f} | {r['trim_within_limits']} | {r['kappa_F']:.4f} / "
            f"{r['kappa_F_yt']:.4f} | {ks} | {r['max_real']:.4g} | "
            f"{r['stability_radius']:.4f} | {r['gain_margin_lo']:.4f} |")
    if sweep.failures:
        lines += ["", "Grid points without a design: " + "; ".join(
            f"V = {v}, sigma = {s}: {m}" for v, s, m in sweep.failures)]
    lines += ["", "![sweep](design_sweep.png)", ""]
    lines += ["### The paper's first scenario with the robust gain", ""]
    if scen:
        lines += [
            "x0 = [0.05 m, 0, 0, 0], 2 s, RK4 dt = 1e-4 s, no trim feed-forward.",
            "",
            "| run | delta_c peak [deg] | delta_c rate peak [deg/s] | delta_f peak [deg] | "
            "delta_f rate peak [deg/s] | peak abs w [m/s] | final z [m] | diverged at [s] |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for k, s in scen.items():
            if not s:
                lines.append(f"| {k} | - | - | - | - | - | - | - |")
                continue
            div = s.get("diverged_at_s")
            lines.append(
                f"| {k} | {s['delta_c']['peak_deg']:.4g} | {s['delta_c']['peak_rate_deg_s']:.4g}"
                f" | {s['delta_f']['peak_deg']:.4g} | {s['delta_f']['peak_rate_deg_s']:.4g} | "
                f"{s['peak_abs_w_m_s']:.4g} | {s['final_depth_error_m']:.4g} | "
                f"{'-' if div is None else f'{div:.4g}'} |")
    else:
        lines.append(scen_note)
    lines.append("")

    def _finite(x):
        return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else x

    summary = {
        "robust": res.as_dict(),
        "paper_K": {"K": K_paper.tolist(), "reported_kappa_F": PAPER_KAPPA_F, **paper},
        "robustness": srob,
        "sweep": {"rows": [{k: _finite(v) for k, v in r.items()} for r in sweep.rows()],
                  "failures": [list(f) for f in sweep.failures]},
        "scenarios": scen,
    }
    return "\n".join(lines), summary
