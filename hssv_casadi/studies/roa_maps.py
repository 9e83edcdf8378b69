"""Empirical region-of-attraction maps: a grid of one or two initial states, each run
classified as attracted (bounded, settled, near the loop's steady state), bounded elsewhere,
or diverged; along one axis, the contiguous attracted interval around the equilibrium."""

from __future__ import annotations

import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model.params import Params
from ..sweeps.collect import SweepResult
from ..sweeps.samplers import Grid
from ..sweeps.sweep import Sweep, reference_run

#: A run counts as attracted when it did not diverge, z settled (finite 2 % settling time)
#: and its final depth and body-normal velocity are within these of the final state of the run
#: from the base initial state (the loop's steady state, which gravity moves off zero).
ATTRACTED_Z_M = 5.0e-3
ATTRACTED_W_M_S = 1.0e-2


def roa_sweep(base: Params, axes: dict, x0=(0.0, 0.0, 0.0, 0.0), **kw) -> Sweep:
    """Grid of one or two initial states (``{"x0.z": values}`` or ``{"x0.z": values,
    "x0.w": values}``), the others at ``x0``."""
    if len(axes) not in (1, 2) or not all(k.startswith("x0.") for k in axes):
        raise ParameterError("axes", list(axes), "one or two initial-state names 'x0.<state>'")
    return Sweep(base=base, samples=Grid(axes), x0=x0, **kw)


def reference_final_state(sweep: Sweep, model=None) -> np.ndarray:
    """Final closed-loop state of the run from the sweep's base initial state (one trajectory
    through the batch library): the steady state the ROA map asks the runs to reach.
    :func:`~hssv_casadi.studies.run_sweep` records it (``SweepResult.x_ref``)."""
    r = reference_run(sweep, model)
    if r["diverged"]:
        raise ParameterError("Sweep.x0", sweep.x0, "an initial state whose run does not diverge "
                             "(it is the reference of the ROA map)")
    return np.asarray(r["x_final"])


def _reference(res: SweepResult, x_ref) -> np.ndarray:
    """``x_ref``, or the sweep's own reference run when None (checked)."""
    if x_ref is not None:
        return np.asarray(x_ref, dtype=float)
    if res.x_ref is None:
        raise ParameterError("x_ref", None, "the loop's steady state (this sweep folder has no "
                             "reference.json: it predates it; pass x_ref, e.g. "
                             "reference_final_state(sweep))")
    if not np.all(np.isfinite(res.x_ref[:2])):
        raise ParameterError("x_ref", "the base run diverged", "a sweep whose base run (base "
                             "Params from the base x0) converges, or x_ref given")
    return res.x_ref


def attracted(res: SweepResult, x_ref=None) -> np.ndarray:
    """(n,) bool: did not diverge, settled, and ended near ``x_ref`` (see
    :data:`ATTRACTED_Z_M`). ``x_ref`` defaults to the sweep's base run's final state
    (``res.x_ref``, recorded by run_sweep): the loop's equilibrium as the loop reaches it."""
    x_ref = _reference(res, x_ref)
    xf = res.x_final
    ok = ~res.columns["diverged"].astype(bool)
    ok &= np.isfinite(res.columns["settling_time_s"])
    ok &= (np.abs(xf[:, 0] - x_ref[0]) <= ATTRACTED_Z_M)
    ok &= (np.abs(xf[:, 1] - x_ref[1]) <= ATTRACTED_W_M_S)
    return ok


def varying_names(res: SweepResult) -> tuple[str, ...]:
    """The sample names that take more than one value (a one-value axis is a constant)."""
    return tuple(n for n in res.names if np.unique(res.value(n)).size > 1)


def _unit(state: str) -> str:
    units = dict(zip(layout.PLANT_STATES + layout.INPUTS,
                     layout.PLANT_STATE_UNITS + layout.INPUT_UNITS))
    return units.get(state, "-")


def attracted_interval(res: SweepResult, x_ref=None) -> dict | None:
    """Along the one initial state a sweep varies (``x0.<state>``; other names constant): the
    contiguous interval of attracted samples around the equilibrium value of that state (the
    sample nearest ``x_ref``'s), its resolution and whether an end is the grid's own.

    Returns None when the sweep varies no or more than one name, or a parameter rather than
    an initial state. ``low``/``high`` are None when the sample nearest the equilibrium is
    not attracted. ``step_low``/``step_high``: the gap to the next sample beyond each end
    (the true boundary lies within it; None at the grid's edge).
    """
    names = varying_names(res)
    if len(names) != 1 or not names[0].startswith("x0."):
        return None
    name = names[0]
    state = name[3:]
    x_ref = _reference(res, x_ref)
    cl = layout.cl_states(len(x_ref) - len(layout.PLANT_STATES) - len(layout.INPUTS) - 1)
    idx = cl.index(state)  # the name was checked against these states
    a = attracted(res, x_ref)
    v = res.value(name)
    grid = np.unique(v)
    ok = np.array([bool(np.all(a[v == g])) for g in grid])
    eq = float(x_ref[idx])
    i0 = int(np.argmin(np.abs(grid - eq)))
    out = {"name": name, "state": state, "unit": _unit(state), "equilibrium": eq,
           "grid_low": float(grid[0]), "grid_high": float(grid[-1]), "n_grid": int(grid.size),
           "grid_step": float(np.median(np.diff(grid))),
           "low": None, "high": None, "step_low": None, "step_high": None,
           "at_grid_low": False, "at_grid_high": False,
           "n_attracted": int(ok.sum())}
    if not ok[i0]:
        return out
    lo = hi = i0
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < grid.size - 1 and ok[hi + 1]:
        hi += 1
    out.update(low=float(grid[lo]), high=float(grid[hi]),
               step_low=float(grid[lo] - grid[lo - 1]) if lo > 0 else None,
               step_high=float(grid[hi + 1] - grid[hi]) if hi < grid.size - 1 else None,
               at_grid_low=lo == 0, at_grid_high=hi == grid.size - 1)
    return out


def interval_text(iv: dict, short: bool = False) -> str:
    """One line: "attracted for z0 in [a, b] m (grid step h m ...)" (``short``: without the
    explanation, for a figure title)."""
    s, u = iv["state"], iv["unit"]
    if short:
        if iv["low"] is None:
            return f"not attracted near the equilibrium {s} = {iv['equilibrium']:.3g} {u}"
        return (f"attracted for {s}0 in [{iv['low']:.4g}, {iv['high']:.4g}] {u} "
                f"(grid step {iv['grid_step']:.3g} {u})")
    if iv["low"] is None:
        return (f"not attracted at the sample nearest the equilibrium {s} = "
                f"{iv['equilibrium']:.4g} {u} ({iv['n_attracted']} of {iv['n_grid']} samples "
                f"of {s}0 in [{iv['grid_low']:.4g}, {iv['grid_high']:.4g}] {u} attracted)")
    ends = []
    for side, key in (("low", "at_grid_low"), ("high", "at_grid_high")):
        if iv[key]:
            ends.append(f"the {side} end is the grid's: the region may extend beyond it")
    txt = (f"attracted for {s}0 in [{iv['low']:.4g}, {iv['high']:.4g}] {u} (grid step "
           f"{iv['grid_step']:.3g} {u}: each boundary lies within one step beyond; around the "
           f"equilibrium {s} = {iv['equilibrium']:.3g} {u}")
    return txt + ("; " + "; ".join(ends) if ends else "") + ")"


def roa_summary(res: SweepResult, x_ref=None) -> dict:
    """The summary of an empirical ROA map: fractions attracted and diverged, axes, interval.

    Parameters
    ----------
    res : SweepResult
        The map's sweep (starts over its named axes).
    x_ref : array_like, optional
        The loop's steady state the runs must end near; default the sweep's reference run's
        final state (``res.x_ref``).

    Returns
    -------
    dict
        ``n``, ``fraction_attracted``, ``fraction_diverged``, the reference's final z [m]
        and w [m/s], each axis's range, and the attracted interval (with its text) when
        there is one.

    Raises
    ------
    ParameterError
        ``x_ref`` is None and the sweep folder recorded no reference run.
    """
    x_ref = _reference(res, x_ref)
    a = attracted(res, x_ref)
    out = {"n": len(res), "fraction_attracted": float(a.mean()),
           "reference_final_z_m": float(x_ref[0]), "reference_final_w_m_s": float(x_ref[1]),
           "fraction_diverged": float(res.columns["diverged"].mean()),
           "axes": {n: [float(res.value(n).min()), float(res.value(n).max())]
                    for n in res.names}}
    iv = attracted_interval(res, x_ref)
    if iv is not None:
        out["attracted_interval"] = iv
        out["attracted_text"] = interval_text(iv)
    return out
