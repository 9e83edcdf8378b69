"""Empirical region-of-attraction maps: a grid of two initial states, each run classified as
attracted (bounded, settled, near the loop's steady state), bounded elsewhere, or diverged."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..params import Params
from ..runtime.batch import load_batch
from .collect import SweepResult
from .samplers import Grid
from .sweep import Sweep

#: A run counts as attracted when it did not diverge, z settled (finite 2 % settling time)
#: and its final depth and body-normal velocity are within these of the final state of the run
#: from the base initial state (the loop's steady state, which gravity moves off zero).
ATTRACTED_Z_M = 5.0e-3
ATTRACTED_W_M_S = 1.0e-2


def roa_sweep(base: Params, axes: dict, x0=(0.0, 0.0, 0.0, 0.0), **kw) -> Sweep:
    """Grid of two initial states (``{"x0.z": values, "x0.w": values}``), others at ``x0``."""
    if len(axes) != 2 or not all(k.startswith("x0.") for k in axes):
        raise ParameterError("axes", list(axes), "two initial-state names 'x0.<state>'")
    return Sweep(base=base, samples=Grid(axes), x0=x0, **kw)


def reference_final_state(sweep: Sweep, model=None) -> np.ndarray:
    """Final closed-loop state of the run from the sweep's base initial state (one trajectory
    through the batch library): the steady state the ROA map asks the runs to reach."""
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
