"""The MPC's rows and section of ``make reproduce``, rendered from the computed
:class:`~hssv_casadi.reproduction.mpc_study.MpcStudy` (nothing runs here)."""

from __future__ import annotations

import math

from ..reproduction.mpc_study import HEADLINE_CASES, MC_REL, MpcStudy


def _fmt(v, spec=".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and math.isnan(v):
        return "not settled"
    return format(v, spec)


def time_at_limits(s: dict) -> float:
    """The four times asking beyond a limit (both actuators, angle and rate), summed."""
    return sum(s[u][f"time_at_{k}_limit_s"] for u in ("delta_c", "delta_f")
               for k in ("angle", "rate"))


def _pair(s, key, f=".3g"):
    return f'{s["delta_c"][key]:{f}} / {s["delta_f"][key]:{f}}'


def headline_rows(st: MpcStudy) -> list[tuple[str, str, str, str]]:
    """Rows in the headline table's columns: (design, servo mode, disturbance, the rest)."""
    rows = []
    for name, (design, mode, dist) in HEADLINE_CASES.items():
        s = st.headline[name]
        div = s.get("diverged_at_s")
        if div is not None or "delta_c" not in s:
            rows.append((design, mode, dist, f"- | - | - | - | - (MPC) | {_fmt(div)} |"))
            continue
        rows.append((design, mode, dist,
                     f"{_pair(s, 'peak_deg')} | {_pair(s, 'peak_rate_deg_s', '.4g')} | "
                     f"{_fmt(100 * s['final_depth_error_m'])} | {_fmt(s['settling_time_s'])} | "
                     f"- (MPC) | - |"))
    return rows


def robustness_rows(st: MpcStudy) -> list[str]:
    """The Markdown rows of the MPC robustness table, one a controller.

    Parameters
    ----------
    st : MpcStudy
        The computed MPC study (its ``robustness`` runs at each speed of ``speeds``).

    Returns
    -------
    list of str
        Table rows: the largest pulse survived [m/s^2], then at each speed the fin's peak
        angle [deg] and rate [deg/s] and the final depth error [cm], or when it diverged.
    """
    lines = []
    for name, row in st.robustness.items():
        cells = []
        for V in st.speeds:
            s = row[f"V{V:g}"]
            if s.get("diverged_at_s") is not None:
                cells.append(f"diverges at {s['diverged_at_s']:.3f} s")
            else:
                cells.append(f'{s["delta_f"]["peak_deg"]:.3g} deg / '
                             f'{s["delta_f"]["peak_rate_deg_s"]:.4g} deg/s, '
                             f'{100 * s["final_depth_error_m"]:.3g} cm')
        amp = row["largest_pulse_m_s2"]
        lines.append(f"| {name} (MPC model at 75 m/s) | "
                     f"{_fmt(amp) if amp is not None else 'none (< 5)'} | "
                     + " | ".join(cells) + " |")
    return lines


def _verdict(r: dict, row: dict, c: dict) -> str:
    """'as good or better', or by how much it is not (and whether the better design kept
    within the limits)."""
    bad = []
    if r["best_final_error_m"] is not None and r["final_error_m"] > r["best_final_error_m"]:
        bad.append(f"final error {100 * (r['final_error_m'] - r['best_final_error_m']):.3g} cm "
                   "larger")
    s, b = r["settling_s"], r["best_settling_s"]
    if b is not None and (s is None or math.isnan(s) or s > b):
        lim = time_at_limits(row[c["best_settling"]])
        late = None if s is None or math.isnan(s) else s - b
        bad.append(f"settles {_fmt(late, '.3g')} s later than {c['best_settling']}"
                   + (f" (which asks beyond a limit for {lim:.3g} s)" if lim > 0 else ""))
    return "as good or better" if not bad else "; ".join(bad)


def section(st: MpcStudy, out=None) -> tuple[str, dict]:
    """The MPC section: scenarios beside the shipped designs, the comparison with the best
    shipped design, the Monte Carlo, and the solve times."""
    table, cmp, mc, timing = st.scenarios, st.comparison, st.monte_carlo, st.timing
    designs = list(st.shipped) + list(st.variants)
    md = ["## Constrained nonlinear MPC (docs/mpc.md)", "",
          "**mpc**: the OCP on the plant and servo graphs (N = 20, Ts = 5 ms, multiple shooting "
          "with RK4, rate and angle limits as hard constraints, the transom kept off the cavity "
          "wall by an exact-penalty soft constraint, LQR terminal cost), one real-time "
          "iteration a period (Gauss-Newton SQP step, PIQP, compiled QP data), offset-free "
          "(a disturbance estimate on w', q'), its command held over the period as "
          "delta_ff (K = 0). **mpc-cascade**: the same MPC choosing the feed-forward of the "
          "lqr-rate inner loop, whose set point is the MPC's target. Limited servos, t in "
          "[0, 2] s, the plant compiled (RK4 at 1e-4 s).", "",
          "| scenario | " + " | ".join(designs) + " |", "|---|" + "---|" * len(designs)]
    for sc, row in table.items():
        cells = []
        for d in designs:
            s = row[d]
            if s.get("diverged_at_s") is not None:
                cells.append(f"diverges at {s['diverged_at_s']:.3f} s")
            else:
                cells.append(f"{100 * abs(s['final_depth_error_m']):.3g} cm, "
                             f"{_fmt(s['settling_time_s'], '.3g')} s, "
                             f"{time_at_limits(s):.3g} s")
        md.append(f"| {sc} | " + " | ".join(cells) + " |")
    md += ["", "Cells: |final depth error|, 2 % settling time, total time at a limit (the "
           "four actuator limits summed; 0 = never asked beyond one).", "",
           "Against the best shipped design (best among those that do not diverge):", "",
           "| scenario | MPC | final error MPC / best [cm] | settling MPC / best [s] | "
           "time at limits [s] | verdict |", "|---|---|---|---|---|---|"]
    for sc, c in cmp.items():
        for v, r in c["mpc"].items():
            if r["diverged"]:
                md.append(f"| {sc} | {v} | diverges | - | - | - |")
                continue
            md.append(f"| {sc} | {v} | {100 * r['final_error_m']:.3g} / "
                      f"{100 * r['best_final_error_m']:.3g} ({c['best_final_error']}) | "
                      f"{_fmt(r['settling_s'], '.3g')} / {_fmt(r['best_settling_s'], '.3g')} "
                      f"({c['best_settling']}) | {r['time_at_limits_s']:.3g} | "
                      f"{_verdict(r, table[sc], c)} |")
    n_mc = next(iter(mc.values()))["n"]
    md += ["", f"Monte Carlo: {n_mc} Latin-hypercube samples of the vehicle "
           f"parameters of the sweeps (+-{100 * MC_REL:g} %), limited servos, "
           "z0 = 5 cm; every design on the same samples, designed for (the MPC: predicting "
           "with) the nominal vehicle.", "",
           "| design | diverged | at a limit | |final z| median / p95 [mm] | settling median "
           "/ p95 [s] | not settled | peak rate median [deg/s] |", "|---|---|---|---|---|---|---|"]
    for d, s in mc.items():
        md.append(f"| {d} | {100 * s['fraction_diverged']:.1f} % | "
                  f"{100 * s['fraction_at_a_limit']:.1f} % | "
                  f"{1e3 * s['abs_final_depth_error_m']['median']:.3g} / "
                  f"{1e3 * s['abs_final_depth_error_m']['p95']:.3g} | "
                  f"{s['settling_time_s']['median']:.3g} / {s['settling_time_s']['p95']:.3g} | "
                  f"{100 * s['fraction_not_settled']:.1f} % | "
                  f"{s['peak_rate_deg_s']['median']:.4g} |")
    m = mc["mpc"]
    md += ["", f"MPC Monte Carlo: {m['failed_solves']} failed solves of {m['solves']} "
           f"(2 processes on the shared cores: {m['deadline_misses']} solves beyond Ts, "
           "times not representative; see below and benchmarks/bench_mpc.py).", "",
           "Solve times of the scenario runs above (one process), per solve, wall clock "
           f"({timing['mpc']['clock']}, CPU {timing['mpc']['cpu']}):", "",
           "| MPC | solves | p50 (median of runs) [ms] | p95 (worst run) [ms] | p99 (worst run) "
           "[ms] | max [ms] | deadline misses (> 5 ms) | failed solves |",
           "|---|---|---|---|---|---|---|---|"]
    for v, t in timing.items():
        md.append(f"| {v} | {t['solves']} | {t['p50_ms_median_over_runs']:.3f} | "
                  f"{t['p95_ms_max_over_runs']:.3f} | {t['p99_ms_max_over_runs']:.3f} | "
                  f"{t['max_ms']:.3f} | {t['deadline_misses']} | {t['failed_solves']} |")
    summary = {"scenarios": table, "comparison": cmp, "monte_carlo": mc, "timing": timing}
    return "\n".join(md) + "\n", summary
