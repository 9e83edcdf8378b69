"""The robust MPC's section of ``make reproduce``, rendered from the computed
:class:`~hssv_casadi.reproduction.robust_mpc_study.RobustMpcStudy` (nothing runs here)."""

from __future__ import annotations

from ..reproduction.robust_mpc_study import MANOEUVRE_X0, RobustMpcStudy


def _cell(r: dict) -> str:
    if r["first_contact_s"] is None:
        return f"none (peak \\|w\\| {r['peak_abs_w']:.3g} m/s)"
    d = r["diverged_at_s"]
    tail = f", diverges at {d:.3f} s" if d is not None else ", flies on"
    return f"{r['time_in_planing_s']:.3g} s from {r['first_contact_s']:.3f} s{tail}"


def section(st: RobustMpcStudy, out=None) -> tuple[str, dict]:
    """The robust MPC section: the onset's certified bounds, the transom bounds, the depth
    change on the worst corner's vehicles (planing contact, peak |w|, divergence) and the
    solve times of every variant in the same run.

    Parameters
    ----------
    st : RobustMpcStudy
        The computed study.
    out : path, optional
        Unused (no figure).

    Returns
    -------
    (str, dict)
        The Markdown and the section's summary (JSON-ready).
    """
    b = st.bound
    names = list(st.runs)
    md = ["## Robust MPC over the +-10 % box (docs/mpc.md, \"Robust MPC\")", "",
          f"**The planing onset, proved over the box** of (m, L, n, V, sigma, Cx0) +-10 %: "
          f"**{b.lower:.4f} to {b.upper:.4f} m/s** (nominal {b.nominal:.4f}; interval "
          f"arithmetic on the onset's CasADi graph: monotone "
          f"{'proved' if b.monotone else 'not proved'} from the exact gradient's enclosure, "
          f"signs {b.signs}; the branch and bound alone gives [{b.bisection_lower:.4f}, "
          f"{b.bisection_upper:.4f}] on {b.boxes} boxes). 16 Latin-hypercube vehicles span "
          f"only {st.lhs_onsets[0]:.3f} to {st.lhs_onsets[1]:.3f} m/s: the corners are "
          f"where the sampling does not go.", "",
          "Transom bounds [m/s]: " + ", ".join(f"{k} {v:.4f}"
                                               for k, v in st.transom_w_max.items())
          + f". The multi-stage MPC's scenarios: the nominal vehicle and "
          f"{len(st.scenarios) - 1} vertices of the onset's worst corner.", "",
          f"**Manoeuvre**: a depth change from z = {MANOEUVRE_X0[0]:g} m to 0 "
          f"({st.t_final:g} s, limited servos), every MPC predicting with the nominal "
          f"vehicle, flown on the vehicles of the onset's worst corner. Cells: time in planing "
          f"contact, its first instant and whether the run diverged; without contact, the "
          f"peak |w| against the onset.", "",
          "| vehicle | onset [m/s] | " + " | ".join(names) + " |",
          "|---|---|" + "---|" * len(names)]
    for i, row in enumerate(st.runs[names[0]]):
        md.append(f"| {row['label']} | {row['onset']:.3f} | "
                  + " | ".join(_cell(st.runs[k][i]) for k in names) + " |")
    ref = st.timing[names[0]].get("p50")
    md += ["", "Solve times over every solve of the manoeuvre (the same run, "
           f"{st.machine['cpu']}, shared host):", "",
           "| variant | p50 | p95 | p99 | max [ms] | misses of 5 ms | p50 / nominal |",
           "|---|---|---|---|---|---|---|"]
    for k in names:
        t = st.timing[k]
        if not t.get("n"):
            continue
        md.append(f"| {k} | {t['p50']:.3f} | {t['p95']:.3f} | {t['p99']:.3f} | "
                  f"{t['max']:.3f} | {t['deadline_misses']} / {t['n']} | "
                  f"{t['p50'] / ref:.2f} |")
    contacts = {k: sum(r["time_in_planing_s"] > 0 for r in rows) for k, rows in st.runs.items()}
    diverged = {k: sum(r["diverged_at_s"] is not None for r in rows)
                for k, rows in st.runs.items()}
    md += ["", "Vehicles with planing contact: " + ", ".join(
        f"{k} {contacts[k]} of {len(st.runs[k])} ({diverged[k]} diverged)" for k in names)
        + ".", ""]
    summary = {"onset_lower": b.lower, "onset_upper": b.upper, "monotone": b.monotone,
               "lhs_onsets": list(st.lhs_onsets), "transom_w_max": st.transom_w_max,
               "vehicles_with_contact": contacts, "vehicles_diverged": diverged,
               "solve_time_ms": {k: {q: st.timing[k].get(q) for q in ("p50", "p95", "p99",
                                                                      "max")}
                                 for k in names},
               "runs": st.runs}
    return "\n".join(md), summary


__all__ = ["section"]
