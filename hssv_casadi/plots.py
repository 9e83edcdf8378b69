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
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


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
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
