"""Figures from result objects (never re-runs the model). Degrees in plots, labelled."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .io import atomic_savefig  # noqa: E402

DEG = 180.0 / np.pi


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
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if any(lab for lab, _ in _runs(runs)):
        axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def planing_figure(runs, title: str = "Planing force and immersion"):
    """Paper Figure 3: Fp and h' against time."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 5), sharex=True)
    for lab, r in _runs(runs):
        axes[0].plot(r.time, r.signal("planing_force"), label=lab or None)
        axes[1].plot(r.time, r.signal("immersion"), label=lab or None)
    axes[0].set_ylabel("Fp [N]")
    axes[1].set_ylabel("h' [body radii]")
    axes[1].set_xlabel("t [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if any(lab for lab, _ in _runs(runs)):
        axes[0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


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
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    if any(lab for lab, _ in _runs(runs)):
        axes[0, 0].legend(fontsize=8)
    fig.suptitle(title + " (dashed: nominal limits)")
    fig.tight_layout()
    return fig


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
        ax.grid(True, alpha=0.3)
        if len(series) > 1:
            ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def save(fig, path) -> None:
    """Save atomically and close."""
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)


# --- robust pole placement (issue 3): figures from PlacementResult / RobustnessResult /
# --- SweepResult objects only -------------------------------------------------------------
def robustness_figure(results, title: str = "Closed-loop eigenvalues under parameter errors"):
    """Left: the perturbed closed-loop eigenvalues of each gain in the complex plane (nominal
    poles as crosses). Right: each sample's largest eigenvalue shift against ||E||_2, with
    the Bauer-Fike bound kappa_2 ||E||_2 as a line per gain.

    ``results``: {label: RobustnessResult} (hssv_casadi.analysis.robustness)."""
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
    for ax in axes:
        ax.grid(True, alpha=0.3)
    first = next(iter(results.values()), None)
    if first is not None:
        s = first.samples
        title += (f" (+-{s.rel * 100:g} % on {', '.join(s.parameters)}; "
                  f"{first.n_valid} samples, seed {s.seed})")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig


def design_sweep_figure(sweep, title: str = "Robust pole placement across operating points"):
    """kappa_F (robust solid, YT dashed), the stability radius and the trim deflections
    (deg, with the angle limit) against speed, one line per cavitation number.

    ``sweep``: a SweepResult (hssv_casadi.analysis.robustness.operating_point_sweep)."""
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
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=6)
    fig.suptitle(title + f" (poles {tuple(sweep.poles)}, {sweep.convention})", fontsize=10)
    fig.tight_layout()
    return fig
