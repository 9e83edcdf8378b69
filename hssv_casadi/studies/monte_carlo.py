"""The +-10 % Monte Carlo: named plant parameters sampled around a base, the distribution of
peak actuator angles and rates, and each diverged run with its deviations."""

from __future__ import annotations

import math

import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model.params import Params
from ..sweeps.collect import SweepResult
from ..sweeps.editing import apply_sample
from ..sweeps.names import base_value, relative_range
from ..sweeps.samplers import LatinHypercube, RandomUniform
from ..sweeps.sweep import Sweep

#: Plant parameters perturbed by the Monte Carlo (the gain stays the nominal design).
MC_PARAMETERS: tuple[str, ...] = ("vehicle.m", "vehicle.L", "vehicle.n", "vehicle.V",
                                  "vehicle.sigma", "vehicle.Cx0")

#: The report lists a controller's diverged Monte Carlo runs one by one when there are at most
#: this many (more are a property of the design, not of a corner of the parameter box).
MC_FAILURES_SHOWN = 10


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
