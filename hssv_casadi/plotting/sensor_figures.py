"""The sensor study's figure (docs/estimation.md §7): drawn from its result, nothing runs."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt


def fin_rate_figure(study, title: str = "Noise-driven fin-rate RMS of the sampled loops"):
    """One panel a design: the linear loop's fin-rate RMS [deg/s] against the controller rate
    [Hz], one line a suite (noise level 1); the third of the rate limit dashed (the study's
    margin); an unstable sampled loop is left out of its line."""
    n = len(study.designs)
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for k, d in enumerate(study.designs):
        ax = axes[k // cols][k % cols]
        drawn = False
        for s in study.suites:
            xs, ys = [], []
            for r in study.rates:
                lin = study.linear.get((d, s, r, 1.0))
                if lin and lin["stable"]:
                    xs.append(r)
                    ys.append(lin["fin_rate_rms_deg_s"])
            ax.plot(xs, ys, "o-", label=s)
            drawn = drawn or bool(xs)
        ax.axhline(study.rate_max_deg_s / 3, color="k", ls="--", lw=0.8)
        if drawn:
            ax.set_xscale("log")
            ax.set_yscale("log")
        else:
            ax.text(0.5, 0.5, "unstable at every suite and rate", ha="center",
                    transform=ax.transAxes, fontsize=8)
        ax.set_title(d, fontsize=9)
        ax.set_xlabel("controller rate [Hz]")
        ax.set_ylabel("fin rate RMS [deg/s]")
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].axis("off")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
