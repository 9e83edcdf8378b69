"""Figures from result objects (never re-runs the model). Degrees in plots, labelled."""

from __future__ import annotations

import matplotlib.pyplot as plt
from matplotlib.ticker import MaxNLocator
import numpy as np

from ..base.files import atomic_savefig

DEG = 180.0 / np.pi


def _finish(fig, title: str, **suptitle_kwargs):
    """Grid on every visible axes (not colorbars), title, tight layout, and the figure back
    (the last lines of every figure here)."""
    for ax in fig.axes:
        if ax.axison and ax.get_label() != "<colorbar>":
            ax.grid(True, alpha=0.3)
    fig.suptitle(title, **suptitle_kwargs)
    fig.tight_layout()
    return fig


def _runs(runs):
    """Accept a SimResult or a list of (label, SimResult)."""
    if hasattr(runs, "time"):
        return [("", runs)]
    return [(lab, r) for lab, r in runs if r is not None]


def states_figure(runs, title: str = "Motion states"):
    """Paper Figure 2: z, w, q, theta against time."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    spec = [("z", 1.0, "z [m]"), ("w", 1.0, "w [m/s]"), ("q", DEG, "q [deg/s]"),
            ("theta", DEG, "theta [deg]")]
    for ax, (name, scale, label) in zip(axes.ravel(), spec):
        for lab, r in _runs(runs):
            ax.plot(r.time, r.state(name) * scale, label=lab or None)
        ax.set_ylabel(label)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if any(lab for lab, _ in _runs(runs)):
        axes[0, 0].legend(fontsize=8)
    return _finish(fig, title)


def planing_figure(runs, title: str = "Planing force and immersion"):
    """Paper Figure 3: Fp and h' against time."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    for lab, r in _runs(runs):
        axes[0].plot(r.time, r.signal("planing_force"), label=lab or None)
        axes[1].plot(r.time, r.signal("immersion"), label=lab or None)
    axes[0].set_ylabel("Fp [N]")
    axes[1].set_ylabel("h' [body radii]")
    axes[1].set_xlabel("t [s]")
    if any(lab for lab, _ in _runs(runs)):
        axes[0].legend(fontsize=8)
    return _finish(fig, title)


def actuators_figure(runs, title: str = "Actuator angles and rates"):
    """Paper Figure 4: delta_c, delta_f and their rates, with the nominal limits dashed."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 6), sharex=True)
    for j, name in enumerate(("delta_c", "delta_f")):
        for lab, r in _runs(runs):
            axes[0, j].plot(r.time, r.signal(name) * DEG, label=lab or None)
            axes[1, j].plot(r.time, r.signal(f"{name}_rate") * DEG, label=lab or None)
        first = _runs(runs)[0][1].params.actuators if _runs(runs) else None
        if first is not None:
            for ax, lim in ((axes[0, j], first.delta_max), (axes[1, j], first.rate_max)):
                ax.axhline(lim * DEG, color="k", ls="--", lw=0.8)
                ax.axhline(-lim * DEG, color="k", ls="--", lw=0.8)
        axes[0, j].set_ylabel(f"{name} [deg]")
        axes[1, j].set_ylabel(f"{name} rate [deg/s]")
        axes[1, j].set_xlabel("t [s]")
    if any(lab for lab, _ in _runs(runs)):
        axes[0, 0].legend(fontsize=8)
    return _finish(fig, title + " (dashed: nominal limits)")


def overview_figure(res, title: str = "HSSV closed loop"):
    """One figure of a single run: states, actuators, planing (used by ``hssv simulate``)."""
    fig, axes = plt.subplots(3, 2, figsize=(11, 9), sharex=True)
    rows = [
        (axes[0, 0], [("z", 1.0, "state")], "z [m]"),
        (axes[0, 1], [("w", 1.0, "state")], "w [m/s]"),
        (axes[1, 0], [("delta_c", DEG, "signal"), ("delta_f", DEG, "signal")], "angle [deg]"),
        (axes[1, 1], [("delta_c_rate", DEG, "signal"), ("delta_f_rate", DEG, "signal")],
         "rate [deg/s]"),
        (axes[2, 0], [("planing_force", 1.0, "signal")], "Fp [N]"),
        (axes[2, 1], [("q", DEG, "state"), ("theta", DEG, "state")], "q [deg/s], theta [deg]"),
    ]
    for ax, series, label in rows:
        for name, scale, kind in series:
            y = res.state(name) if kind == "state" else res.signal(name)
            ax.plot(res.time, y * scale, label=name)
        ax.set_ylabel(label)
        if len(series) > 1:
            ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    return _finish(fig, title)


def save(fig, path) -> None:
    """Save atomically and close."""
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


def leso_figure(runs, title: str = "LESO: output vs observer states", reference: bool = False):
    """Paper Figures 10-12: Y and dY/dt against z_hat_1 and z_hat_2 (and r, r' when
    ``reference``). dY/dt is the finite difference of the recorded Y (np.gradient)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for lab, r in _runs(runs):
        y = r.signal("ladrc_y")
        pre = f"{lab}: " if lab else ""
        axes[0].plot(r.time, y, label=f"{pre}Y")
        axes[0].plot(r.time, r.state("zhat1"), "--", label=f"{pre}z_hat_1")
        axes[1].plot(r.time, np.gradient(y, r.time), label=f"{pre}dY/dt")
        axes[1].plot(r.time, r.state("zhat2"), "--", label=f"{pre}z_hat_2")
        axes[2].plot(r.time, r.state("zhat3"), label=f"{pre}z_hat_3 (total disturbance f)")
        if reference:
            ref = r.signal("reference")
            axes[0].plot(r.time, ref, ":", label=f"{pre}r")
            axes[1].plot(r.time, np.gradient(ref, r.time), ":", label=f"{pre}dr/dt")
    axes[0].set_ylabel("Y [units of Y]")
    axes[1].set_ylabel("dY/dt [units of Y / s]")
    axes[2].set_ylabel("z_hat_3 [units of Y / s^2]")
    axes[2].set_xlabel("t [s]")
    for ax in axes:
        ax.legend(fontsize=7)
    return _finish(fig, title)


def design_comparison_figure(runs, title: str = "Designs compared"):
    """Depth, fin angle and fin rate of several runs on shared axes (degrees, labelled)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for lab, r in _runs(runs):
        axes[0].plot(r.time, r.state("z"), label=lab or None)
        axes[1].plot(r.time, r.signal("delta_f") * DEG, label=lab or None)
        axes[2].plot(r.time, r.signal("delta_f_rate") * DEG, label=lab or None)
    axes[0].set_ylabel("z [m]")
    axes[1].set_ylabel("delta_f [deg]")
    axes[2].set_ylabel("delta_f rate [deg/s]")
    axes[2].set_xlabel("t [s]")
    axes[0].legend(fontsize=7)
    return _finish(fig, title)


# ---------------------------------------------------------------------------------------------
# Circle criterion and region of attraction (paper Figures 6 and 7)

_OUTCOME_STYLE = {"converged": ("tab:green", "o"), "other": ("tab:orange", "s"),
                  "diverged": ("tab:red", "x")}
_STATE_SCALE = {"z": (1.0, "z [m]"), "w": (1.0, "w [m/s]"), "q": (DEG, "q [deg/s]"),
                "theta": (DEG, "theta [deg]"), "delta_c": (DEG, "delta_c [deg]"),
                "delta_f": (DEG, "delta_f [deg]")}


def _ellipse_points(M, c, centre, n=400):
    """Boundary of {d : d^T M d <= c} around ``centre`` (2-vectors)."""
    t = np.linspace(0.0, 2.0 * np.pi, n)
    L = np.linalg.cholesky(np.asarray(M) / c)
    u = np.vstack([np.cos(t), np.sin(t)])
    return (np.linalg.solve(L.T, u).T + np.asarray(centre)).T


def nyquist_figure(sector_curve, cases, title: str = "Fig. 6: circle criterion"):
    """Sector and Nyquist plots.

    Parameters
    ----------
    sector_curve : (y, ratio, sector_results): psi(y)/y of the transom injection [N s/m] on a
        grid, and a list of (label, SectorResult) drawn as horizontal lines
    cases : list of (injection label, [(curve label, NyquistData)], CircleResult, psi unit),
        one Nyquist panel each, with the lines Re = -1/beta_sector and Re = -1/beta_max
    """
    fig, axes = plt.subplots(1, 1 + len(cases), figsize=(5.2 * (1 + len(cases)), 4.6))
    y, ratio, secs = sector_curve
    ax = axes[0]
    ax.plot(y, ratio, color="k", lw=1.2, label="psi(y)/y")
    for lab, s in secs:
        ax.axhline(s.beta, ls="--", lw=0.9, label=f"{lab}: beta = {s.beta:.4g}")
        ax.plot([s.y_worst], [s.beta], "o", ms=4)
    ax.set_xlabel("y = w - w_eq [m/s]")
    ax.set_ylabel("psi(y)/y [N s/m] (transom)")
    ax.set_title("sector of the planing force")
    ax.legend(fontsize=7)
    for ax, (lab, curves, cc, unit) in zip(axes[1:], cases):
        for k, (clab, ny) in enumerate(curves):
            G = ny.G
            ax.plot(G.real, G.imag, lw=1.2, ls="-" if k == 0 else ":", label=clab)
            ax.plot(G.real, -G.imag, lw=0.6, ls="-" if k == 0 else ":", color="0.6")
        ny0 = curves[0][1]
        ax.plot([ny0.min_real], [0.0], "k.", ms=3)
        if cc.beta_sector > 0:
            ax.axvline(-1.0 / cc.beta_sector, color="tab:red", ls="--", lw=0.9,
                       label=f"-1/beta, sector beta = {cc.beta_sector:.4g} {unit} s/m")
        if np.isfinite(cc.beta_max) and cc.beta_max > 0:
            ax.axvline(-1.0 / cc.beta_max, color="tab:green", ls="-.", lw=0.9,
                       label=f"-1/beta_max, beta_max = {cc.beta_max:.4g}")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.axvline(0.0, color="k", lw=0.5)
        ax.set_xlabel("Re G(j omega)")
        ax.set_ylabel("Im G(j omega)")
        # the transom panel's values are ~1e-3: a power-of-ten factor and five ticks keep the
        # labels from running into each other
        ax.ticklabel_format(style="sci", axis="both", scilimits=(-2, 3), useMathText=True)
        ax.xaxis.set_major_locator(MaxNLocator(5))
        verdict = "holds" if cc.holds else "fails"
        ax.set_title(f"{lab}: criterion {verdict} (global sector)", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    return _finish(fig, title)


def roa_projection_figure(est, checks, pairs, title: str = "Fig. 7: ROA estimate"):
    """Projections of the ellipsoid onto state pairs with the simulated starts (inside and on
    the boundary), coloured by outcome.

    Parameters
    ----------
    est : RoaEstimate
    checks : list of (label, SimCheck) whose starts are drawn (projected)
    pairs : list of (state i, state j) names
    """
    ncol = min(3, len(pairs))
    nrow = int(np.ceil(len(pairs) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 4.0 * nrow), squeeze=False)
    names = tuple(est.state_names)
    markers = ("o", "^", "v", "D")
    for ax, (a, b) in zip(axes.ravel(), pairs):
        i, j = names.index(a), names.index(b)
        si, li = _STATE_SCALE[a]
        sj, lj = _STATE_SCALE[b]
        pts = _ellipse_points(est.projection(i, j), est.c3, est.x_eq[[i, j]])
        ax.plot(pts[0] * si, pts[1] * sj, "k-", lw=1.3, label="projection of the estimate")
        sec = _ellipse_points(est.section(i, j), est.c3, est.x_eq[[i, j]])
        ax.plot(sec[0] * si, sec[1] * sj, "k:", lw=1.0, label="slice through x_eq")
        for k, (lab, ch) in enumerate(checks):
            for outcome, (col, _) in _OUTCOME_STYLE.items():
                m = ch.outcome == outcome
                if np.any(m):
                    ax.scatter(ch.x0[m, i] * si, ch.x0[m, j] * sj, s=9, c=col,
                               marker=markers[k % len(markers)], alpha=0.7,
                               label=f"{lab}: {outcome} ({int(m.sum())})")
        ax.set_xlabel(li)
        ax.set_ylabel(lj)
    for ax in axes.ravel()[len(pairs):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=6, loc="best")
    return _finish(fig, title)


def roa_grid_figure(est, grids, title: str = "Fig. 7b: where the true region ends", extra=()):
    """Grid of simulated starts in planes through x_eq, with the estimate's slice.

    Parameters
    ----------
    est : RoaEstimate
    grids : list of ((state i, state j), SimCheck) with the grid's starts in its x0
    extra : list of (label, RoaEstimate): further estimates drawn as dashed slices
    """
    fig, axes = plt.subplots(1, len(grids), figsize=(5.2 * len(grids), 4.6), squeeze=False)
    names = tuple(est.state_names)
    iw = names.index("w")
    for ax, ((a, b), ch) in zip(axes.ravel(), grids):
        i, j = names.index(a), names.index(b)
        si, li = _STATE_SCALE[a]
        sj, lj = _STATE_SCALE[b]
        for outcome, (col, mk) in _OUTCOME_STYLE.items():
            m = ch.outcome == outcome
            if np.any(m):
                ax.scatter(ch.x0[m, i] * si, ch.x0[m, j] * sj, s=12, c=col, marker=mk,
                           label=f"{outcome} ({int(m.sum())})")
        sec = _ellipse_points(est.section(i, j), est.c3, est.x_eq[[i, j]])
        ax.plot(sec[0] * si, sec[1] * sj, "k-", lw=1.5,
                label=f"estimate (slice), y_max = {est.y_max:.3g}")
        for lab, e2 in extra:
            s2 = _ellipse_points(e2.section(i, j), e2.c3, e2.x_eq[[i, j]])
            ax.plot(s2[0] * si, s2[1] * sj, "b--", lw=1.2,
                    label=f"{lab} (slice), y_max = {e2.y_max:.3g}")
        for sgn in (-1, 1):
            wv = est.x_eq[iw] + sgn * est.y_max
            if a == "w":
                ax.axvline(wv, color="k", ls="--", lw=0.8)
            elif b == "w":
                ax.axhline(wv, color="k", ls="--", lw=0.8)
        ax.set_xlabel(li)
        ax.set_ylabel(lj)
        ax.set_title(f"others at x_eq; {ch.mode} servos, t_final = {ch.t_final:g} s", fontsize=9)
        ax.legend(fontsize=7, loc="best")
    return _finish(fig, title + " (dashed: |w - w_eq| = y_max)")


# --- robust pole placement (issue 3): figures from PlacementResult / RobustnessResult /
# --- SweepResult objects only -------------------------------------------------------------
def robustness_figure(results, title: str = "Closed-loop eigenvalues under parameter errors"):
    """Left: the perturbed closed-loop eigenvalues of each gain in the complex plane (nominal
    poles as crosses). Right: each sample's largest eigenvalue shift against ||E||_2, with
    the Bauer-Fike bound kappa_2 ||E||_2 as a line per gain.

    ``results``: {label: RobustnessResult} (hssv_casadi.analysis.design.robustness)."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (label, r) in enumerate(results.items()):
        c = colors[k % len(colors)]
        e = np.asarray(r.eigenvalues).ravel()
        axes[0].scatter(e.real, e.imag, s=3, alpha=0.25, color=c,
                        label=f"{label}: {r.fraction_stable * 100:.1f} % stable")
        axes[0].scatter(np.real(r.nominal_poles), np.imag(r.nominal_poles), marker="x", s=60,
                        color=c)
        axes[1].scatter(r.norm_E, r.shift, s=3, alpha=0.3, color=c, label=f"{label} samples")
        ne = np.sort(np.asarray(r.norm_E))
        axes[1].plot(ne, r.kappa_2 * ne, color=c, lw=1.2,
                     label=f"{label}: kappa_2 ||E|| (kappa_2 = {r.kappa_2:.3g})")
    axes[0].axvline(0.0, color="k", lw=0.8)
    axes[0].set_xscale("symlog", linthresh=10.0)
    axes[0].set_xlabel("Re [1/s]")
    axes[0].set_ylabel("Im [1/s]")
    axes[0].legend(fontsize=8)
    axes[1].set_xscale("log")
    axes[1].set_yscale("log")
    axes[1].set_xlabel("||E||_2 [1/s]")
    axes[1].set_ylabel("max eigenvalue shift [1/s]")
    axes[1].legend(fontsize=7)
    first = next(iter(results.values()), None)
    if first is not None:
        s = first.samples
        title += (f" (+-{s.rel * 100:g} % on {', '.join(s.parameters)}; "
                  f"{first.n_valid} samples, seed {s.seed})")
    return _finish(fig, title, fontsize=10)


def design_sweep_figure(sweep, title: str = "Robust pole placement across operating points"):
    """kappa_F (robust solid, YT dashed), the stability radius and the trim deflections
    (deg, with the angle limit) against speed, one line per cavitation number.

    ``sweep``: a SweepResult (hssv_casadi.analysis.design.robustness.operating_point_sweep)."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, s in enumerate(sweep.sigmas):
        rows = [d for d in sweep.designs if d.sigma == s]
        if not rows:
            continue
        c = colors[k % len(colors)]
        V = [d.V for d in rows]
        axes[0].plot(V, [d.kappa_F for d in rows], "-o", color=c, ms=3,
                     label=f"sigma {s:g} robust")
        axes[0].plot(V, [d.kappa_F_yt for d in rows], "--", color=c, label=f"sigma {s:g} YT")
        axes[1].plot(V, [d.stability_radius for d in rows], "-o", color=c, ms=3,
                     label=f"sigma {s:g}")
        axes[1].plot(V, [d.bauer_fike_radius for d in rows], ":", color=c)
        axes[2].plot(V, [d.trim.delta_c * DEG for d in rows], "-o", color=c, ms=3,
                     label=f"delta_c, sigma {s:g}")
        axes[2].plot(V, [d.trim.delta_f * DEG for d in rows], "--s", color=c, ms=3,
                     label=f"delta_f, sigma {s:g}")
    if sweep.designs:
        lim = sweep.designs[0].trim.params.actuators.delta_max * DEG
        axes[2].axhline(lim, color="k", ls="--", lw=0.8)
    axes[0].set_ylabel("kappa_F (min over column scaling)")
    axes[1].set_ylabel("distance to instability ||E||_2 [1/s]\n(dotted: Bauer-Fike min Re/kappa_2)")
    axes[2].set_ylabel("level-flight trim [deg] (dashed: limit)")
    for ax in axes:
        ax.set_xlabel("V [m/s]")
        ax.legend(fontsize=6)
    return _finish(fig, title + f" (poles {tuple(sweep.poles)}, {sweep.convention})",
                   fontsize=10)


def envelope_figure(data: dict):
    """Depth error, fin angle and speed against time for the ways a design flies a profile
    (``data`` from :func:`hssv_casadi.reproduction.envelope_study.figure_data`)."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for way, (t, err, df) in data["series"].items():
        axes[0].plot(t, 100 * err, label=way)
        axes[1].plot(t, df * DEG, label=way)
    t, V = data["speed"]
    axes[2].plot(t, V, "k")
    axes[0].set_ylabel("z - z_target [cm]")
    axes[1].set_ylabel("delta_f [deg]")
    axes[2].set_ylabel("V [m/s]")
    axes[2].set_xlabel("t [s]")
    axes[0].legend(fontsize=8)
    return _finish(fig, data["title"])


def work_precision_figure(points: dict, title: str = "Work-precision"):
    """Wall time against relative error, one line a method: points = {label: [(err, s)]}."""
    fig, ax = plt.subplots(figsize=(7, 5))
    for label, v in points.items():
        if not v:
            continue
        e, t = zip(*v)
        ax.loglog(e, np.array(t) * 1e3, "o-", label=label)
    ax.set_xlabel("relative error of z (max over the run)")
    ax.set_ylabel("wall time [ms]")
    ax.invert_xaxis()
    ax.legend(fontsize=8)
    return _finish(fig, title)


_SAT_UNITS = {"z": (1.0, "z - z_eq [m]"), "w": (1.0, "w - w_eq [m/s]"),
              "theta": (DEG, "theta - theta_eq [deg]")}


def _sat_ellipse(P2, level, centre, n=300):
    t = np.linspace(0, 2 * np.pi, n)
    if level <= 0:
        return None
    L = np.linalg.cholesky(P2 / level)
    u = np.vstack([np.cos(t), np.sin(t)])
    return (np.linalg.solve(L.T, u).T + centre).T


def saturation_slice_figure(study, title: str):
    """Certified ellipse slices (slab and sector), the empirical region's grid and the
    simulated starts (projected), on the z-w and z-theta planes, from a
    :class:`hssv_casadi.studies.saturation_checks.DesignStudy` (docs/saturation.md)."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    names = list(study.loop.state_names)
    for ax, (a, b) in zip(axes, (("z", "w"), ("z", "theta"))):
        sa, la = _SAT_UNITS[a]
        sb, lb = _SAT_UNITS[b]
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
            pts = _sat_ellipse(P2, lev, cen - xe[[ia, ib]])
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
    return _finish(fig, title)




def saturation_tradeoff_figure(rows_, title="Certified region vs decay rate (synthesis)"):
    """Certified intercepts against the decay-rate floor (rows of
    :func:`hssv_casadi.analysis.saturation.saturation_synthesis.tradeoff`), the targets dashed."""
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
    return _finish(fig, title)
