"""The shipped sweeps: an empirical region-of-attraction map and a +-10 % Monte Carlo.

Both take :class:`~hssv_casadi.params.Params` (any controller: pole placement, LADRC, ...),
build a :class:`~hssv_casadi.sweep.Sweep`, and turn its :class:`~hssv_casadi.sweep.SweepResult`
into numbers, a Markdown section and figures (figures from results only).
"""

from __future__ import annotations

import math

import numpy as np

from . import layout
from .errors import ParameterError
from .params import Params
from .sweep import (Grid, LatinHypercube, RandomUniform, Sweep, SweepResult, apply_sample,
                    base_value, relative_range)

#: A run counts as attracted when it did not diverge, z settled (finite 2 % settling time)
#: and its final depth and body-normal velocity are within these of the final state of the run
#: from the base initial state (the loop's steady state, which gravity moves off zero).
ATTRACTED_Z_M = 5.0e-3
ATTRACTED_W_M_S = 1.0e-2

#: Plant parameters perturbed by the Monte Carlo (the gain stays the nominal design).
MC_PARAMETERS: tuple[str, ...] = ("vehicle.m", "vehicle.L", "vehicle.n", "vehicle.V",
                                  "vehicle.sigma", "vehicle.Cx0")


#: The report lists a controller's diverged Monte Carlo runs one by one when there are at most
#: this many (more are a property of the design, not of a corner of the parameter box).
MC_FAILURES_SHOWN = 10


def roa_sweep(base: Params, axes: dict, x0=(0.0, 0.0, 0.0, 0.0), **kw) -> Sweep:
    """Grid of two initial states (``{"x0.z": values, "x0.w": values}``), others at ``x0``."""
    if len(axes) != 2 or not all(k.startswith("x0.") for k in axes):
        raise ParameterError("axes", list(axes), "two initial-state names 'x0.<state>'")
    return Sweep(base=base, samples=Grid(axes), x0=x0, **kw)


def reference_final_state(sweep: Sweep, model=None) -> np.ndarray:
    """Final closed-loop state of the run from the sweep's base initial state (one trajectory
    through the batch library): the steady state the ROA map asks the runs to reach."""
    from .batch import load_batch

    model = model or load_batch()
    r = model.run(sweep.base, np.asarray(sweep.x0, dtype=float)[None, :], t_final=sweep.t_final,
                  dt=sweep.dt, settling=False)
    if r.diverged[0]:
        raise ParameterError("Sweep.x0", sweep.x0, "an initial state whose run does not diverge "
                             "(it is the reference of the ROA map)")
    return r.x_final[0]


def attracted(res: SweepResult, x_ref) -> np.ndarray:
    """(n,) bool: did not diverge, settled, and ended near ``x_ref`` (see
    :data:`ATTRACTED_Z_M`)."""
    xf = res.x_final
    ok = ~res.columns["diverged"].astype(bool)
    ok &= np.isfinite(res.columns["settling_time_s"])
    ok &= (np.abs(xf[:, 0] - x_ref[0]) <= ATTRACTED_Z_M)
    ok &= (np.abs(xf[:, 1] - x_ref[1]) <= ATTRACTED_W_M_S)
    return ok


def roa_summary(res: SweepResult, x_ref) -> dict:
    a = attracted(res, x_ref)
    return {"n": len(res), "fraction_attracted": float(a.mean()),
            "reference_final_z_m": float(x_ref[0]), "reference_final_w_m_s": float(x_ref[1]),
            "fraction_diverged": float(res.columns["diverged"].mean()),
            "axes": {n: [float(res.value(n).min()), float(res.value(n).max())]
                     for n in res.names}}


def roa_figure(res: SweepResult, x_ref, title: str = "Empirical region of attraction",
               ellipse: tuple | None = None):
    """Map of attracted / diverged / not settled over the two grid axes.

    ``ellipse``: optional ``(P, level)`` or ``(P, level, centre)`` over the two axes (SI),
    drawn as the curve (x - centre)^T P (x - centre) = level (for instance a cut through the
    Riccati estimate, :meth:`hssv_casadi.analysis.roa.RoaEstimate.slice`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nx, ny = res.names
    xs, ys = np.unique(res.value(nx)), np.unique(res.value(ny))
    code = np.where(attracted(res, x_ref), 2, np.where(res.columns["diverged"].astype(bool), 0, 1))
    grid = code.reshape(xs.size, ys.size).T
    fig, ax = plt.subplots(figsize=(6, 4.5))
    cmap = matplotlib.colors.ListedColormap(["#d62728", "#ffbf00", "#2ca02c"])
    ax.pcolormesh(xs, ys, grid, cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
    handles = [matplotlib.patches.Patch(color=c, label=lab) for c, lab in
               zip(cmap.colors, ("diverged", "bounded, elsewhere or not settled",
                                  "attracted"))]
    if ellipse is not None:
        P, level = np.asarray(ellipse[0], dtype=float), float(ellipse[1])
        cx, cy = (np.asarray(ellipse[2], float) if len(ellipse) > 2 else np.zeros(2))
        X, Y = np.meshgrid(np.linspace(xs[0], xs[-1], 300), np.linspace(ys[0], ys[-1], 300))
        X, Y = X - cx, Y - cy
        V = P[0, 0] * X**2 + (P[0, 1] + P[1, 0]) * X * Y + P[1, 1] * Y**2
        X, Y = X + cx, Y + cy
        ax.contour(X, Y, V, levels=[level], colors="k", linewidths=1.5)
        handles.append(matplotlib.lines.Line2D([], [], color="k", label="Riccati estimate (cut)"))
    units = dict(zip(layout.PLANT_STATES + layout.INPUTS,
                     layout.PLANT_STATE_UNITS + layout.INPUT_UNITS))
    ax.set_xlabel(f"initial {nx[3:]} [{units.get(nx[3:], '-')}]")
    ax.set_ylabel(f"initial {ny[3:]} [{units.get(ny[3:], '-')}]")
    ax.set_title(title)
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def monte_carlo_sweep(base: Params, rel: float = 0.10, n: int = 1000, seed: int = 0,
                      names=MC_PARAMETERS, lhs: bool = False, **kw) -> Sweep:
    """Uniform +-``rel`` of each named parameter around its value in ``base``."""
    if not (isinstance(rel, (int, float)) and 0.0 < rel < 1.0):
        raise ParameterError("rel", rel, "a fraction in (0, 1)")
    ranges = {}
    for name in names:
        ranges[name] = relative_range(base, name, rel)
    cls = LatinHypercube if lhs else RandomUniform
    return Sweep(base=base, samples=cls(ranges, n=n, seed=seed), **kw)


def saturates(res: SweepResult) -> np.ndarray:
    """(n,) bool: some actuator asked beyond its angle or rate limit at some time."""
    c = res.columns
    return np.any([c[f"{u}_time_at_{k}_limit_s"] > 0.0 for u in ("delta_c", "delta_f")
                   for k in ("angle", "rate")], axis=0)


def mc_summary(res: SweepResult) -> dict:
    """Distribution of the peak actuator angles and rates, and the saturating fraction."""
    c = res.columns
    ok = ~c["diverged"].astype(bool)
    out = {"n": len(res), "fraction_diverged": float(1.0 - ok.mean()),
           "fraction_saturating": float(saturates(res).mean())}
    t_div = c["diverged_at_s"][~ok]
    out["diverged_at_s"] = ({"min": float(t_div.min()), "median": float(np.median(t_div)),
                             "max": float(t_div.max())} if t_div.size else None)
    for u in ("delta_c", "delta_f"):
        for key in ("peak_deg", "peak_rate_deg_s"):
            v = c[f"{u}_{key}"][ok]
            q = np.percentile(v, [5, 50, 95]) if v.size else [math.nan] * 3
            out[f"{u}_{key}"] = {"p5": float(q[0]), "median": float(q[1]), "p95": float(q[2]),
                                 "max": float(v.max()) if v.size else math.nan}
    return out


def mc_failures(res: SweepResult, base: Params, limit: int = 10) -> list[dict]:
    """The diverged runs of a Monte Carlo (earliest first, at most ``limit``): each sampled
    parameter as a deviation from ``base`` [%], the cavity's clearance over the body at the
    transom Rc - R [m] (what planing contact is about), the time in planing contact and the
    divergence time."""
    c = res.columns
    idx = np.flatnonzero(c["diverged"].astype(bool))
    idx = idx[np.argsort(c["diverged_at_s"][idx], kind="stable")][:limit]
    x0 = np.zeros(len(layout.cl_states(base.ladrc.order)))
    out = []
    for i in idx:
        p, _ = apply_sample(base, x0, res.names, res.values[i])
        dev = {}
        for name, v in zip(res.names, res.values[i]):
            ref = math.nan if name.startswith("x0.") else base_value(base, name)
            dev[name] = 100.0 * (v / ref - 1.0) if ref != 0.0 else math.nan
        out.append({"sample": int(i), "deviation_percent": dev,
                    "clearance_m": p.vehicle.cavity_radius - p.vehicle.R,
                    "time_in_planing_s": float(c["time_in_planing_s"][i]),
                    "diverged_at_s": float(c["diverged_at_s"][i])})
    return out


def mc_failures_markdown(failures: list[dict], base: Params) -> str:
    """Markdown table of :func:`mc_failures`, with the nominal clearance in its caption."""
    if not failures:
        return ""
    names = list(failures[0]["deviation_percent"])
    nominal_mm = 1e3 * (base.vehicle.cavity_radius - base.vehicle.R)
    lines = [f"| sample | {' | '.join(n.split('.', 1)[1] + ' [%]' for n in names)} | "
             f"Rc - R [mm] (nominal {nominal_mm:.1f}) | in planing [s] | diverged at [s] |",
             "|---" * (len(names) + 4) + "|"]
    for f in failures:
        devs = " | ".join(f"{f['deviation_percent'][n]:+.1f}" for n in names)
        lines.append(f"| {f['sample']} | {devs} | {1e3 * f['clearance_m']:.1f} | "
                     f"{f['time_in_planing_s']:.3f} | {f['diverged_at_s']:.3f} |")
    return "\n".join(lines) + "\n"


def mc_markdown(summaries: dict[str, dict]) -> str:
    """Markdown table: one row per controller (``summaries[name] = mc_summary(...)``)."""
    lines = ["| controller | runs | diverged | saturating | delta_c peak median / p95 [deg] | "
             "delta_c rate p95 [deg/s] | delta_f peak median / p95 [deg] | "
             "delta_f rate p95 [deg/s] | divergence time min / median [s] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, s in summaries.items():
        lines.append(
            f"| {name} | {s['n']} | {100 * s['fraction_diverged']:.1f} % | "
            f"{100 * s['fraction_saturating']:.1f} % | "
            f"{s['delta_c_peak_deg']['median']:.2f} / {s['delta_c_peak_deg']['p95']:.2f} | "
            f"{s['delta_c_peak_rate_deg_s']['p95']:.0f} | "
            f"{s['delta_f_peak_deg']['median']:.2f} / {s['delta_f_peak_deg']['p95']:.2f} | "
            f"{s['delta_f_peak_rate_deg_s']['p95']:.0f} | "
            + (f"{s['diverged_at_s']['min']:.3f} / {s['diverged_at_s']['median']:.3f} |"
               if s.get("diverged_at_s") else "- |"))
    return "\n".join(lines) + "\n"


def mc_figure(res: SweepResult, title: str = "Monte Carlo, +-10 % parameters"):
    """Histograms of the peak angle and rate of both actuators (runs that did not diverge)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c = res.columns
    ok = ~c["diverged"].astype(bool)
    fig, axs = plt.subplots(2, 2, figsize=(8, 5.5))
    for i, u in enumerate(("delta_c", "delta_f")):
        axs[0, i].hist(c[f"{u}_peak_deg"][ok], bins=40)
        axs[0, i].set_xlabel(f"peak |{u}| [deg]")
        axs[1, i].hist(c[f"{u}_peak_rate_deg_s"][ok], bins=40)
        axs[1, i].set_xlabel(f"peak |{u}'| [deg/s]")
    for a in axs.ravel():
        a.set_ylabel("runs")
    fig.suptitle(f"{title} ({ok.sum()} of {len(res)} runs bounded)")
    fig.tight_layout()
    return fig


def default_controllers() -> dict[str, Params]:
    """The controllers of the shipped studies: pole placement (the robust design of the
    paper's poles) with ideal and with limited servos, and the default LADRC with limited
    servos."""
    from . import controllers
    from .params import Actuators
    from .scenarios import pole_placement_gain

    K = pole_placement_gain()
    out = {f"pole placement, {m} servos": Params(K=K, actuators=Actuators(mode=m))
           for m in ("ideal", "limited")}
    out["LADRC (default), limited servos"] = controllers.ladrc().params(
        Params(actuators=Actuators(mode="limited")))
    return out


def studies_report(out, controllers: dict[str, Params] | None = None, *, n_mc: int = 1000,
                   grid: int = 41, workers: int = 1, threads: int = 2, seed: int = 20221,
                   ellipses: dict | None = None) -> tuple[str, dict]:
    """Run the shipped studies into ``out`` (resumable) for each controller; returns a
    Markdown section and a JSON-ready summary (for ``make reproduce``).

    ROA maps over (z0, w0), the other states at zero, on +-0.5 m x +-3 m/s for ideal servos and
    +-5 cm x +-0.5 m/s otherwise (the limited loop's region is small); the Monte Carlo perturbs
    :data:`MC_PARAMETERS` by +-10 % (Latin hypercube), z0 = 5 cm. ``ellipses[name]`` =
    (P, level) draws an estimate over that controller's map.
    """
    from pathlib import Path

    from .plots import save
    from .sweep import run_sweep

    out = Path(out)
    controllers = controllers or default_controllers()
    summary: dict = {"roa": {}, "monte_carlo": {}}
    failures: dict[str, list[dict]] = {}
    md = ["## Sweeps: region of attraction and Monte Carlo", ""]
    for i, (name, params) in enumerate(controllers.items()):
        slug = f"c{i}"
        wide = params.actuators.mode != "limited"
        zr, wr = (0.5, 3.0) if wide else (0.05, 0.5)
        sw = roa_sweep(params, {"x0.z": np.linspace(-zr, zr, grid),
                                "x0.w": np.linspace(-wr, wr, grid)}, threads=threads,
                       chunk_size=256)
        res = run_sweep(sw, out / f"roa_{slug}", workers=workers)
        x_ref = reference_final_state(sw)
        summary["roa"][name] = {**roa_summary(res, x_ref), "folder": f"roa_{slug}"}
        save(roa_figure(res, x_ref, title=f"Empirical ROA, {name}",
                        ellipse=(ellipses or {}).get(name)), out / f"roa_{slug}.png")
        mc = monte_carlo_sweep(params, n=n_mc, seed=seed, lhs=True, threads=threads,
                               chunk_size=250)
        mres = run_sweep(mc, out / f"mc_{slug}", workers=workers)
        summary["monte_carlo"][name] = {**mc_summary(mres), "folder": f"mc_{slug}"}
        failures[name] = mc_failures(mres, params)
        save(mc_figure(mres, title=f"Monte Carlo +-10 %, {name}"), out / f"mc_{slug}.png")
    md.append(f"Empirical region of attraction over (z0, w0) on a {grid}x{grid} grid, "
              f"q0 = theta0 = 0, 2 s, dt = 1e-4 s; attracted = bounded, settled, and within "
              f"{ATTRACTED_Z_M * 1e3:g} mm / {ATTRACTED_W_M_S:g} m/s of the steady state.")
    md.append("")
    md.append("| controller | grid | attracted | diverged |")
    md.append("|---|---|---|---|")
    for name, s in summary["roa"].items():
        ax = s["axes"]
        md.append(f"| {name} | z0 in [{ax['x0.z'][0]:g}, {ax['x0.z'][1]:g}] m, w0 in "
                  f"[{ax['x0.w'][0]:g}, {ax['x0.w'][1]:g}] m/s | "
                  f"{100 * s['fraction_attracted']:.1f} % | {100 * s['fraction_diverged']:.1f} % |")
    # the figures, by their path from the report beside this folder
    md += [""] + [f"![ROA map, {name}]({out.name}/{s['folder']}.png)"
                  for name, s in summary["roa"].items()]
    md += ["", f"Monte Carlo: {n_mc} Latin-hypercube samples of {', '.join(MC_PARAMETERS)} "
               f"within +-10 %, the gain designed for the nominal vehicle, z0 = 5 cm. "
               f"Saturating = some actuator demand beyond 20 deg or 600 deg/s at some time "
               f"(with ideal servos: what limited servos would clip).", "",
           mc_markdown(summary["monte_carlo"])]
    md += [f"![Monte Carlo, {name}]({out.name}/{s['folder']}.png)"
           for name, s in summary["monte_carlo"].items()] + [""]
    for name, params in controllers.items():
        n_div = round(summary["monte_carlo"][name]["fraction_diverged"] * n_mc)
        if 0 < n_div <= MC_FAILURES_SHOWN:
            md += [f"The {n_div} diverged run(s) of {name}, as deviations from the nominal "
                   f"parameters, with the cavity's clearance over the body at the transom:",
                   "", mc_failures_markdown(failures[name], params)]
        summary["monte_carlo"][name]["diverged_runs"] = failures[name]
    return "\n".join(md) + "\n", summary
