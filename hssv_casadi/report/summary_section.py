"""The one-screen summary both reports open with, computed from the summary dict only.

``design_verdicts`` gives the verdict per design (limited servos, r = 0 and the pulse),
``claims_rows`` the paper's claims beside the measured values; ``summary_markdown`` renders
both for ``report.md`` (``report.html`` renders the same rows as HTML). Nothing here runs a
simulation: every number is read from ``summary.json``'s dict.
"""

from __future__ import annotations

import math

#: The designs of the headline comparison (``scenarios.design_comparison``), in its order,
#: with a one-line description each.
DESIGNS = {
    "ladrc-depth": "this project's default LADRC (inner rate-penalised LQR + LADRC on z "
                   "via the fin)",
    "pp": "robust pole placement of the paper's poles (Figs. 2-4)",
    "pp-slow": "pole placement of slower poles",
    "lqr-rate": "LQR on [x; delta] with a rate penalty",
    "ladrc-paper": "the paper's LADRC wiring, b = 10",
    "ladrc-paper-model-b": "the paper's LADRC wiring, the model's b",
    "sat-lmi": "state feedback synthesised by LMI for the largest region certified with the "
               "servo limits (decay 2 1/s), flown about the trim (docs/saturation.md)",
    "ladrc-depth-aw": "ladrc-depth with the LMI static anti-windup on its LESO "
                      "(docs/saturation.md §6)",
}


def _fmt(v, spec: str = ".4g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    return format(v, spec)


def _run_state(s: dict) -> str:
    """"diverges", "saturates" (bounded, some demand beyond a limit), "within limits"."""
    if not s:
        return "not run"
    if s.get("diverged_at_s") is not None:
        return "diverges"
    if not all(a in s for a in ("delta_c", "delta_f")):
        return "not run"
    at_limit = any(s.get(a, {}).get(f"time_at_{k}_limit_s", 0.0) > 0.0
                   for a in ("delta_c", "delta_f") for k in ("angle", "rate"))
    return "saturates" if at_limit else "within limits"


def _run_text(s: dict) -> str:
    state = _run_state(s)
    if state == "not run":
        return state
    if state == "diverges":
        return f"diverges at {s['diverged_at_s']:.3f} s"
    rate = max(s["delta_c"]["peak_rate_deg_s"], s["delta_f"]["peak_rate_deg_s"])
    ang = max(s["delta_c"]["peak_deg"], s["delta_f"]["peak_deg"])
    err = s.get("final_depth_error_m")
    return (f"{state}: peak {ang:.3g} deg, {rate:.4g} deg/s, final z error "
            f"{_fmt(None if err is None else 100 * err, '.3g')} cm")


def design_verdicts(summary: dict) -> list[dict]:
    """One dict a design present in ``summary["headline"]``: its verdict with limited servos
    ("works" = bounded and within the limits with and without the pulse, "works, saturating"
    = bounded but some demand beyond a limit, "diverges"), the four runs in words, the peak
    rate it asks of ideal servos and the largest pulse survived (when measured)."""
    h = summary.get("headline", {})
    robust = h.get("robustness", {})
    out = []
    for name, desc in DESIGNS.items():
        runs = {k: h.get(f"{name}{k}", {}) for k in ("_limited", "_dist_limited", "_ideal",
                                                     "_dist_ideal")}
        if not any(runs.values()):
            continue
        states = [_run_state(runs[k]) for k in ("_limited", "_dist_limited")]
        if "diverges" in states:
            verdict = "diverges"
        elif "saturates" in states:
            verdict = "works, saturating"
        elif "not run" in states:
            verdict = "incomplete"
        else:
            verdict = "works"
        ideal = runs["_ideal"]
        ideal_rate = None
        if ideal and ideal.get("diverged_at_s") is None and "delta_f" in ideal:
            ideal_rate = max(ideal["delta_c"]["peak_rate_deg_s"],
                             ideal["delta_f"]["peak_rate_deg_s"])
        out.append({
            "design": name, "description": desc, "verdict": verdict,
            "r0_limited": _run_text(runs["_limited"]),
            "pulse_limited": _run_text(runs["_dist_limited"]),
            "ideal_peak_rate_deg_s": ideal_rate,
            "rate_max_deg_s": (ideal or runs["_limited"]).get("rate_max_deg_s"),
            "largest_pulse_m_s2": robust.get(name, {}).get("largest_pulse_m_s2"),
            "pulse_measured": name in robust,
            "max_real_eigenvalue": ideal.get("max_real_eigenvalue"),
        })
    return out


def claims_rows(summary: dict) -> list[tuple[str, str, str]]:
    """(the paper's claim, what this model gives, verdict), from the sections' summaries."""
    h = summary.get("headline", {})
    bs = summary.get("b_study", {})

    def peak(name, act, key):
        s = h.get(name, {})
        return s.get(act, {}).get(key) if s.get("diverged_at_s") is None and act in s else None

    def run_text(name):
        s = h.get(name, {})
        if not s:
            return "not run"
        if s.get("diverged_at_s") is not None:
            return f"diverges at {s['diverged_at_s']:.3f} s"
        if _run_state(s) == "not run":
            return "no metrics"
        return (f"peaks {peak(name, 'delta_c', 'peak_deg'):.3g} deg / "
                f"{peak(name, 'delta_c', 'peak_rate_deg_s'):.4g} deg/s (cavitator), "
                f"{peak(name, 'delta_f', 'peak_deg'):.3g} deg / "
                f"{peak(name, 'delta_f', 'peak_rate_deg_s'):.4g} deg/s (fin)")

    def within(name):
        return _run_state(h.get(name, {})) == "within limits"

    leso = summary.get("leso", {})
    leso_err = {k: v.get("leso_max_abs_error_y_after_0.5s") for k, v in leso.items()}
    leso_txt = ", ".join(f"{k}: {_fmt(v)} m" for k, v in leso_err.items()) or "not run"
    leso_ok = bool(leso_err) and all(v is not None and v < 1e-3 for v in leso_err.values())
    fp = [h.get(n, {}).get("peak_planing_force_N", float("nan"))
          for n in ("ladrc-depth_limited", "ladrc-depth_dist_limited")]
    fp = [float("nan") if v is None else v for v in fp]
    pp_fin = peak("pp_ideal", "delta_f", "peak_rate_deg_s") or float("nan")
    rate_max = h.get("pp_ideal", {}).get("rate_max_deg_s", 600.0)
    nan = float("nan")
    b10_yt = bs.get("b_paper", {}).get("max_real_part", nan)
    bm = bs.get("b_model", {})
    # the runs named in each row use the default (robust) K: quote their own eigenvalues,
    # with the b study's (YT gain, docs/model.md's independent numbers) beside them
    b10 = h.get("ladrc-paper_ideal", {}).get("max_real_eigenvalue", nan)
    bm_eig = h.get("ladrc-paper-model-b_ideal", {}).get("max_real_eigenvalue", nan)
    b10, b10_yt, bm_eig = (nan if v is None else v for v in (b10, b10_yt, bm_eig))
    return [
        ("Pole placement (Figs. 2-4) drives the actuators past what a real servo can do",
         f"pp, ideal servos: {run_text('pp_ideal')}; with the limits: "
         f"{run_text('pp_limited')}",
         f"confirmed (fin rate {pp_fin / rate_max:.2f}x the {rate_max:g} deg/s limit)"
         if pp_fin > rate_max else "not reproduced"),
        ("The LADRC with p = 2, b = 10, omega_c = 6, omega_o = 8 around K keeps the vehicle "
         "stable without saturation (Figs. 13-18)",
         f"with the robust K (it places the poles): max Re(eig) = {b10:.4g} 1/s (with the YT "
         f"K: {b10_yt:.4g} 1/s); {run_text('ladrc-paper_ideal')}",
         "not reproduced: unstable" if b10 > 0 else "stable" if b10 < 0 else "not run"),
        ("(the same wiring with the model's b)",
         f"b = {_fmt(bm.get('b'))} (YT K), max Re(eig) = "
         f"{bm_eig:.3g} 1/s (YT K: {_fmt(bm.get('max_real_part'), '.3g')} 1/s); "
         f"{run_text('ladrc-paper-model-b_ideal')}; limited: "
         f"{run_text('ladrc-paper-model-b_limited')}",
         "within the limits" if within("ladrc-paper-model-b_limited")
         else "no anti-saturation effect"),
        ("A LADRC/LESO outer loop can remove the saturation",
         f"ladrc-depth, limited: {run_text('ladrc-depth_limited')}; with the pulse: "
         f"{run_text('ladrc-depth_dist_limited')}",
         "confirmed with a different arrangement (docs/ladrc.md)"
         if within("ladrc-depth_limited") and within("ladrc-depth_dist_limited")
         else "not achieved"),
        ("The LESO tracks Y and Y' (Fig. 10) and r (Figs. 11-12)",
         f"max abs(Y - z_hat_1) for t >= 0.5 s: {leso_txt}",
         "confirmed for the default LADRC (< 1 mm)" if leso_ok else "not within 1 mm"),
        ("No planing contact under LADRC (Fig. 15)",
         f"ladrc-depth peak abs(Fp) = {fp[0]:.3g} N (r = 0), {fp[1]:.3g} N (pulse)",
         "confirmed" if all(v == 0.0 for v in fp) else "planing occurs"),
    ]


def summary_markdown(summary: dict) -> str:
    """The summary as Markdown: the verdict table, then the claims table."""
    lines = ["## Summary", "",
             "Verdict per design with limited servos (20 deg, 600 deg/s), from rest at "
             "z0 = 5 cm, r = 0, and with the pulse disturbance:", "",
             "| design | verdict | r = 0 | pulse | peak rate asked of ideal servos [deg/s] | "
             "largest pulse survived [m/s^2] |", "|---|---|---|---|---|---|"]
    for v in design_verdicts(summary):
        pulse = (_fmt(v["largest_pulse_m_s2"], "g") if v["largest_pulse_m_s2"] is not None
                 else "none (< 5)") if v["pulse_measured"] else "-"
        lines.append(f"| **{v['design']}** | {v['verdict']} | {v['r0_limited']} | "
                     f"{v['pulse_limited']} | {_fmt(v['ideal_peak_rate_deg_s'])} | {pulse} |")
    lines += ["", "### The paper's claims beside the measured results", "",
              "| paper | measured here | verdict |", "|---|---|---|"]
    lines += [f"| {a} | {b} | {c} |" for a, b, c in claims_rows(summary)]
    return "\n".join(lines) + "\n"
