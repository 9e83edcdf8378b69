"""Saved runs side by side (``hssv plot DIR [DIR ...]``): a figure from run folders only."""

from __future__ import annotations

import numpy as np

from .figures import DEG, plt

#: Panels: (what, name, scale, axis label, limit attribute of Actuators or None).
PANELS = (("state", "z", 1.0, "z [m]", None), ("state", "theta", DEG, "theta [deg]", None),
          ("signal", "delta_c", DEG, "delta_c [deg]", "delta_max"),
          ("signal", "delta_f", DEG, "delta_f [deg]", "delta_max"),
          ("signal", "delta_c_rate", DEG, "delta_c rate [deg/s]", "rate_max"),
          ("signal", "delta_f_rate", DEG, "delta_f rate [deg/s]", "rate_max"))


def _along(run, key: str, vehicle_field: str):
    """(time, value) of a run's speed or cavitation number: its profile's knots (piecewise
    linear, held outside, as the loops fly them: docs/envelope.md) or its constant value."""
    r = run.result
    knots = (run.summary.get("profile") or {}).get(key)
    if knots:
        k = np.asarray(knots, dtype=float)
        return r.time, np.interp(r.time, k[:, 0], k[:, 1])
    return r.time, np.full(r.time.shape, getattr(r.params.vehicle, vehicle_field))


def runs_figure(saved: list, title: str = "Saved runs"):
    """Depth, pitch, both actuators' angles and rates of each :class:`~hssv_casadi.runtime.saved_runs.
    SavedRun` (a diverged run drawn up to where it left its bounds, its label saying so);
    dashed: each run's own servo limits. When a run flies a speed or sigma profile, a last row
    draws V(t) and sigma(t) of every run."""
    profiled = any(r.result is not None and (r.summary.get("profile") or {}).get(k)
                   for r in saved for k in ("speed", "sigma"))
    rows = 4 if profiled else 3
    fig, axes = plt.subplots(rows, 2, figsize=(11, 3 * rows), sharex=True)
    limits_drawn: set = set()
    for k, run in enumerate(saved):
        r = run.result
        if r is None:
            continue
        label = f"{run.folder.name}: {run.label}"
        if run.diverged_at_s is not None:
            label += f" (diverges at {run.diverged_at_s:.3f} s)"
        colour = f"C{k % 10}"
        if profiled:
            for ax, (key, field, ylabel) in zip(axes[3], (("speed", "V", "V [m/s]"),
                                                         ("sigma", "sigma", "sigma [-]"))):
                ax.plot(*_along(run, key, field), color=colour, label=label)
                ax.set_ylabel(ylabel)
        for ax, (kind, name, scale, ylabel, lim) in zip(axes.ravel(), PANELS):
            y = r.state(name) if kind == "state" else r.signal(name)
            ax.plot(r.time, y * scale, color=colour, label=label)
            ax.set_ylabel(ylabel)
            if lim is not None:
                v = getattr(r.params.actuators, lim) * DEG
                if (ax, v) not in limits_drawn:
                    limits_drawn.add((ax, v))
                    for s in (-1, 1):
                        ax.axhline(s * v, color="k", ls="--", lw=0.8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if saved:
        axes[0, 0].legend(fontsize=8)
    for ax in fig.axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(title + " (dashed: servo limits)")
    fig.tight_layout()
    return fig


__all__ = ["runs_figure"]
