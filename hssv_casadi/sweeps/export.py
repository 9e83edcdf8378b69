"""A sweep's results as files a spreadsheet or a notebook reads: CSV (one row per run, the unit
of each column in its header, ``x0.z [m]``) and npz (the same arrays, named).

>>> import tempfile, hssv_casadi as hc
>>> from pathlib import Path
>>> from hssv_casadi.sweeps import Grid, Sweep, run_sweep
>>> from hssv_casadi.sweeps.export import export_csv
>>> sw = Sweep(base=hc.Params(K=hc.pole_placement_gain()), t_final=0.2,
...            samples=Grid({"x0.z": [0.0, 0.01], "vehicle.V": [70.0, 75.0]}))
>>> out = Path(tempfile.mkdtemp())
>>> path = export_csv(run_sweep(sw, out, progress=False), out / "results.csv")
>>> path.read_text().splitlines()[0].split(",")[:4]
['run', 'x0.z [m]', 'vehicle.V [m/s]', 'delta_c_peak [deg]']

Parquet is not written: it needs pyarrow, which the project does not depend on
(``pandas.read_csv("results.csv").to_parquet(...)`` converts where it is installed).
"""

from __future__ import annotations

import ast
import csv
import inspect
import io
import os
import re
from functools import cache
from pathlib import Path

import numpy as np

from ..base import vectors as layout
from ..model import params
from ..base.files import atomic_write_npz, atomic_write_text
from .collect import SweepResult

#: Unit suffixes of the metric columns (BatchResult.columns), longest first.
_SUFFIXES = (("_deg_s", "deg/s"), ("_m_s", "m/s"), ("_deg", "deg"), ("_s", "s"), ("_N", "N"),
             ("_m", "m"))


@cache
def parameter_units() -> dict[str, str]:
    """``"group.field" -> unit`` of every Params field, from the ``[unit]`` of its docstring
    in hssv_casadi/params.py (the one place the units are written); "-" where none."""
    tree = ast.parse(inspect.getsource(params))
    groups = {"Vehicle": "vehicle", "Actuators": "actuators", "Ladrc": "ladrc",
              "Reference": "reference", "Disturbance": "disturbance"}
    out = {}
    for cls in tree.body:
        if not (isinstance(cls, ast.ClassDef) and cls.name in groups):
            continue
        body = cls.body
        for stmt, nxt in zip(body, body[1:] + [None]):
            if not (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)):
                continue
            doc = (nxt.value.value if isinstance(nxt, ast.Expr)
                   and isinstance(nxt.value, ast.Constant) else "")
            m = re.search(r"\[([^\]]+)\]", str(doc))
            out[f"{groups[cls.name]}.{stmt.target.id}"] = m.group(1) if m else "-"
    return out


def name_unit(name: str) -> str:
    """The unit of a sweep name: ``x0.<state>`` or ``group.field``."""
    if name.startswith("x0."):
        units = dict(zip(layout.PLANT_STATES + layout.INPUTS,
                         layout.PLANT_STATE_UNITS + layout.INPUT_UNITS))
        return units.get(name[3:], "-")
    return parameter_units().get(name, "-")


def column_header(name: str) -> str:
    """``"delta_f_peak_rate_deg_s"`` -> ``"delta_f_peak_rate [deg/s]"``."""
    if name == "diverged":
        return "diverged [0/1]"
    for suffix, unit in _SUFFIXES:
        if name.endswith(suffix):
            return f"{name[:-len(suffix)]} [{unit}]"
    return f"{name} [-]"


def table(res: SweepResult) -> tuple[list[str], list[np.ndarray]]:
    """(header, columns): run index, the sampled values, every metric, the final plant state
    and servo angles; SI and degrees as the header says."""
    header = ["run"] + [f"{n} [{name_unit(n)}]" for n in res.names]
    cols = [np.arange(len(res), dtype=float)] + [res.values[:, i] for i in range(len(res.names))]
    for k, v in res.columns.items():
        header.append(column_header(k))
        cols.append(np.asarray(v, dtype=float))
    finals = zip(layout.PLANT_STATES + layout.INPUTS, layout.PLANT_STATE_UNITS + layout.INPUT_UNITS)
    for i, (s, u) in enumerate(finals):
        header.append(f"final {s} [{u}]")
        cols.append(res.x_final[:, i])
    return header, cols


def export_csv(res: SweepResult, path: str | os.PathLike) -> Path:
    """One row per run (``run`` = the sample index), units in the header; written
    atomically. Non-finite values are written ``nan``/``inf`` (a diverged run has no
    settling time)."""
    header, cols = table(res)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    ints = {0, header.index("diverged [0/1]")}  # the run index and the flag: integers
    for row in np.column_stack(cols):
        w.writerow([str(int(v)) if j in ints else repr(float(v)) for j, v in enumerate(row)])
    return atomic_write_text(path, buf.getvalue())


def export_npz(res: SweepResult, path: str | os.PathLike) -> Path:
    """The arrays of ``res`` (``names``, ``values``, ``x0``, ``x_final``, ``raw`` and each
    metric as ``col_<name>``) in one .npz, written atomically."""
    return atomic_write_npz(path, names=np.array(res.names), values=res.values, x0=res.x0,
                            x_final=res.x_final, raw=res.raw,
                            **{f"col_{k}": v for k, v in res.columns.items()})
