"""Sweep chunks flown by the MPC (``[controller] kind = "mpc"`` / ``"mpc-cascade"``).

The batch engines cannot run the MPC (its loop is Python around the compiled plant,
docs/mpc.md §4), so a chunk of an MPC sweep runs :func:`hssv_casadi.control.mpc.simulate_mpc` once a
sample, on the compiled single-run library, and returns the same arrays a batch chunk returns
(``x0``, ``x_final``, ``raw`` in the order of :data:`~hssv_casadi.runtime.batch.METRIC_FIELDS`,
and the ``col_*`` columns of :meth:`~hssv_casadi.runtime.batch.BatchResult.columns`), so
collection, export, ROA maps, summaries, resume and checksums read it unchanged.

Every sample predicts with the sweep's base Params (the design point, as the MPC's Monte Carlo
of docs/mpc.md §5) and flies its own: ``simulate_mpc(sample, replace(options, model=base))``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError, SimulationDiverged
from ..control.mpc.mpc_loop import MpcOptions, make_controller, simulate_mpc
from ..runtime import load_compiled
from ..runtime.batch import METRIC_FIELDS

#: The MPC kinds of a sweep TOML: kind -> whether it is the cascade.
MPC_KINDS = {"mpc": False, "mpc-cascade": True}
#: The [controller.mpc] keys: the options ``hssv simulate --mpc-*`` offers.
MPC_KEYS = ("horizon", "period", "solver")

_WORKER: dict = {}


def mpc_options(kind: str, table: dict) -> MpcOptions:
    """The MpcOptions of a sweep's ``[controller.mpc]`` table (every key checked by name)."""
    if not isinstance(table, dict):
        raise ParameterError("[controller] mpc", table, f"a table of {MPC_KEYS}")
    for k in table:
        if k not in MPC_KEYS:
            raise ParameterError(f"[controller.mpc] key {k!r}", k, f"one of {list(MPC_KEYS)}")
    try:   # MpcOptions checks its fields itself
        return MpcOptions(cascade=MPC_KINDS[kind], **{k: table[k] for k in MPC_KEYS
                                                      if k in table})
    except ParameterError as exc:
        raise ParameterError(f"[controller.mpc] {exc.name}", exc.value, exc.allowed) from None


def _raw_and_columns(summary: dict, fail_step: int, n_rows: int, dt: float):
    """(raw row, columns) of one run from its summary, as the batch engine encodes them."""
    r = dict.fromkeys(METRIC_FIELDS, math.nan)
    cols = {}
    if summary:
        for u in layout.INPUTS:
            s = summary[u]
            r[f"peak_{u}"] = math.radians(s["peak_deg"])
            r[f"peak_{u}_rate"] = math.radians(s["peak_rate_deg_s"])
            r[f"n_{u}_angle_limit"] = round(s["time_at_angle_limit_s"] / dt)
            r[f"n_{u}_rate_limit"] = round(s["time_at_rate_limit_s"] / dt)
        r["peak_planing_force"] = summary["peak_planing_force_N"]
        r["n_planing"] = round(summary["time_in_planing_s"] / dt)
        r["peak_abs_w"] = summary["peak_abs_w_m_s"]
        r["z_final"] = summary["final_depth_error_m"]
        st = summary["settling_time_s"]
        # BatchResult.settling_time_s reads last_out: -1 settled from the start, -2 none
        r["last_out"] = -1 if st == 0.0 else (-2 if math.isnan(st) else round(st / dt) - 1)
    r["n_rows"] = n_rows
    r["fail_step"] = fail_step
    m = r
    cols = {
        "diverged": float(fail_step >= 0),
        "diverged_at_s": fail_step * dt if fail_step >= 0 else math.nan,
        "delta_c_peak_deg": math.degrees(m["peak_delta_c"]),
        "delta_f_peak_deg": math.degrees(m["peak_delta_f"]),
        "delta_c_peak_rate_deg_s": math.degrees(m["peak_delta_c_rate"]),
        "delta_f_peak_rate_deg_s": math.degrees(m["peak_delta_f_rate"]),
        "delta_c_time_at_angle_limit_s": m["n_delta_c_angle_limit"] * dt,
        "delta_f_time_at_angle_limit_s": m["n_delta_f_angle_limit"] * dt,
        "delta_c_time_at_rate_limit_s": m["n_delta_c_rate_limit"] * dt,
        "delta_f_time_at_rate_limit_s": m["n_delta_f_rate_limit"] * dt,
        "peak_planing_force_N": m["peak_planing_force"],
        "time_in_planing_s": m["n_planing"] * dt,
        "peak_abs_w_m_s": m["peak_abs_w"],
        "final_depth_error_m": m["z_final"],
        "settling_time_s": summary.get("settling_time_s", math.nan) if summary else math.nan,
    }
    return np.array([r[k] for k in METRIC_FIELDS], float), cols


def run_one(sweep, plant, x, model, ctl):
    """(x_final, raw row, columns) of one MPC run of ``plant`` from closed-loop state ``x``."""
    names = model.cl_states
    dt = sweep.dt
    loop = dataclasses.replace(plant, K=ctl.K_in, ladrc=ctl.loop_params.ladrc,
                               x_ref=ctl.loop_params.x_ref, delta_ff=(0.0, 0.0))
    ctl_p = dataclasses.replace(ctl, loop_params=loop)
    try:
        res = simulate_mpc(plant, model=model, controller=ctl_p, x0=x, t_final=sweep.t_final,
                           dt=dt, bounds=sweep.bounds or None)
    except SimulationDiverged as exc:
        xf = np.array([exc.state[k] for k in names], float)
        fail = round(exc.time_s / dt)
        part = exc.partial
        summary = dict(part.summary) if part is not None else {}
        rows = part.time.size if part is not None else 0
        return (xf, *_raw_and_columns(summary, fail, rows, dt))
    summary = dict(res.summary)
    if not sweep.settling:
        summary["settling_time_s"] = math.nan
    return (np.asarray(res.states[-1], float), *_raw_and_columns(summary, -1, res.time.size, dt))


def controller_for(sweep, library_dir=None):
    """The sweep's MPC (predicting with its base Params), made once a worker process."""
    key = (repr(sweep.base), repr(sweep.mpc), library_dir)
    if _WORKER.get("key") != key:
        _WORKER["key"] = key
        _WORKER["ctl"] = make_controller(sweep.base, dataclasses.replace(sweep.mpc,
                                                                         model=sweep.base))
    return _WORKER["ctl"]


def run_mpc_chunk(sweep, plants, xs, library_dir=None):
    """(x_final, raw, columns) arrays of the runs of one chunk."""
    model = load_compiled(library_dir)
    ctl = controller_for(sweep)
    finals, raws, cols = [], [], []
    for plant, x in zip(plants, xs):
        xf, r, c = run_one(sweep, plant, x, model, ctl)
        finals.append(xf)
        raws.append(r)
        cols.append(c)
    return (np.vstack(finals), np.vstack(raws),
            {k: np.array([c[k] for c in cols], float) for k in cols[0]})


def reference_mpc(sweep, library_dir=None) -> dict:
    """The MPC sweep's base run (as :func:`hssv_casadi.sweeps.sweep.reference_run`)."""
    model = load_compiled(library_dir)
    x = np.zeros(len(model.cl_states))
    x[:len(sweep.x0)] = sweep.x0
    xf, r, c = run_one(sweep, sweep.base, x, model, controller_for(sweep))
    div = bool(c["diverged"])
    return {"x0": x.tolist(), "x_final": xf.tolist(), "diverged": div,
            "diverged_at_s": float(c["diverged_at_s"]) if div else None}
