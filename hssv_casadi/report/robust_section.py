"""The report's section on the regions certified for every vehicle of a box (docs/robust.md),
rendered from :class:`hssv_casadi.reproduction.robust_study.RobustStudy`."""

from __future__ import annotations


def section(study, out=None) -> tuple[str, dict]:
    """(markdown, summary) of the robust-certificate study."""
    lines = ["## Regions certified for every vehicle of the +-rel box (docs/robust.md)", "",
             "One common quadratic Lyapunov function at the vertices of a polytope holding "
             "every vehicle's linear part (m, L, n, V, sigma, Cx0 within +-rel; interval "
             "arithmetic in L, a proved remainder), both servo limits, the planing slab "
             "below the lowest onset over the box (proved); each vehicle's region about its "
             "own equilibrium (the equilibria's shift is sampled, not proved). Checked by "
             "starts on 0.99 x the boundary on the box's vertices and a local search.", "",
             "| design | box | nominal z, w, theta | robust z, w, theta | robust / nominal "
             "| starts converged |", "|---|---|---|---|---|---|"]
    rows = []
    for r in study.rows:
        n = r["nominal"]["intercepts_display"]
        nom = f"{n['z']:.3g} m, {n['w']:.3g} m/s, {n['theta_deg']:.3g} deg"
        rel = r["box"]["rel"]
        if r["robust"] is None:
            reason = r["reason"].split(":")[0]
            detail = r["reason"][len(reason) + 1:].strip()
            lines.append(f"| {r['name']} | +-{100 * rel:g} % | {nom} | none: {reason} "
                         f"({detail[:110]}) | - | - |")
            rows.append({"design": r["name"], "rel": rel, "robust": None,
                         "reason": r["reason"]})
            continue
        d = r["robust"]["intercepts_display"]
        ratio = r["ratio_to_nominal"]
        chk = r.get("check", {})
        lines.append(f"| {r['name']} | +-{100 * rel:g} % | {nom} | {d['z']:.3g} m, "
                     f"{d['w']:.3g} m/s, {d['theta_deg']:.3g} deg | "
                     + ", ".join(f"{v:.2f}" for v in ratio.values())
                     + f" | {chk.get('converged', 0)}/{chk.get('n_starts', 0)} |")
        rows.append({"design": r["name"], "rel": rel, "robust": d, "ratio": ratio,
                     "check": chk})
    ok = all(x.get("check", {}).get("all_converged", True) for x in rows)
    certified = [x for x in rows if x["robust"] is not None]
    if not certified:
        verdict = ("No design has a region certified for every vehicle at these box sizes "
                   "(the reasons in the table).")
    elif ok:
        verdict = (f"Every robust-certified start converged ({len(certified)} regions "
                   "certified).")
    else:
        verdict = "**Some robust-certified starts did not converge: a certificate bug.**"
    lines += ["", verdict, ""]
    return "\n".join(lines), {"rows": rows, "all_converged": ok, "rels": list(study.rels)}


__all__ = ["section"]
