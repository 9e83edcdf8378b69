"""Saved runs: a folder that carries a simulation with its full provenance, and reloads.

:func:`save_run` writes (each file atomically)

``summary.json``     the metrics (docs/model.md §9) and ``provenance``: the Params as
                     :func:`~hssv_casadi.model.params.params_to_dict` writes them (vehicle,
                     servos, K, LADRC, reference, disturbance, feed-forward), the full
                     closed-loop x0, t0 / t_final / dt, the controller and how its gain was
                     made, the library's build id, the package and CasADi versions
``trajectory.npz``   every recorded step, lossless (time, states, signals, their names)
``trajectory.csv``   for spreadsheets: every ``csv_every``-th recorded step, one column a
                     quantity (no duplicates: the applied angles are the servo states),
                     units in the header (``z [m]``), floats written exactly

:func:`load_run` gives the run back as a :class:`SavedRun` whose ``result`` equals the saved
one (arrays, Params, dt) and whose metrics, recomputed from the arrays, are checked against
the saved ones before it is returned.
"""

from __future__ import annotations

import io as _stdio
import json
import platform
from importlib import metadata
from dataclasses import dataclass
from pathlib import Path

import casadi
import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..base.files import atomic_write_bytes, atomic_write_csv, atomic_write_json, jsonable
from ..model.params import params_from_dict, params_to_dict
from .library import load_compiled
from .results import SimResult

RUN_FORMAT = "hssv_casadi run 1"
#: Default spacing of the CSV rows [s]: 1 ms (every 10th step at the default dt = 1e-4 s),
#: three rows a servo time constant; 2 s of flight is then 2001 rows instead of 20001.
CSV_STEP_S = 1.0e-3


@dataclass(frozen=True)
class SavedRun:
    """A run read back by :func:`load_run`."""

    folder: Path
    result: object            # SimResult (the partial trajectory of a diverged run), or None
    summary: dict             # summary.json as saved (metrics + provenance)

    @property
    def provenance(self) -> dict:
        """The ``provenance`` dict of summary.json (Params, x0, times, controller, library)."""
        return self.summary["provenance"]

    @property
    def params(self):
        """The saved :class:`~hssv_casadi.model.params.Params`, rebuilt from the provenance.

        Raises
        ------
        ParameterError
            The saved parameters are not valid Params (the message names the folder).
        """
        return params_from_dict(self.provenance["params"], f"{self.folder}: params")

    @property
    def x0(self) -> np.ndarray:
        """The full closed-loop initial state (SI units, radians), in ``x0_states`` order."""
        return np.asarray(self.provenance["x0"], dtype=float)

    @property
    def diverged_at_s(self) -> float | None:
        """The time the run diverged at [s], or None for a run that finished."""
        return self.summary.get("diverged_at_s")

    @property
    def label(self) -> str:
        """A name for legends: the controller's name, else the folder's name."""
        return self.provenance.get("controller", {}).get("name") or self.folder.name


def csv_every(dt: float, record_every: int, n_records: int, step_s: float = CSV_STEP_S) -> int:
    """Rows of the trajectory kept in the CSV: about every ``step_s`` of simulated time
    (at least every row; a divisor of the rows after the first, so the last one is kept)."""
    k = max(1, int(round(step_s / (dt * record_every))))
    n = max(n_records - 1, 1)
    while n % k:
        k -= 1
    return k


def csv_columns(result, every: int = 1) -> tuple[list[str], list[np.ndarray]]:
    """Header (``name [unit]``) and columns of the trajectory CSV: t, every closed-loop state,
    then the signals that are not states (the applied angles are the servo states)."""
    header, cols = ["t [s]"], [result.time[::every]]
    row = result.params.ladrc.output_row if result.params.ladrc.enabled else None
    for i, name in enumerate(result.state_names):
        header.append(f"{name} [{layout.units(name, row)}]")
        cols.append(result.states[::every, i])
    for i, name in enumerate(layout.SIGNALS):
        if name in result.state_names:
            continue
        header.append(f"{name} [{layout.units(name, row)}]")
        cols.append(result.signals[::every, i])
    return header, cols


def _versions() -> dict:
    try:
        pkg = metadata.version("hssv_casadi")
    except metadata.PackageNotFoundError:                 # not installed: a source checkout
        pkg = "unknown (not installed)"
    return {"hssv_casadi": pkg, "casadi": casadi.__version__, "numpy": np.__version__,
            "python": platform.python_version()}


def provenance(result, *, model=None, t_final: float | None = None, controller="",
               description: str = "", gain: dict | None = None) -> dict:
    """Everything needed to say what ``result`` is and to run it again.

    ``controller``: its name, or a :class:`hssv_casadi.control.controllers.Controller` (its name and
    description are recorded, and that it made the gain); ``gain``: how K was made (e.g.
    ``{"source": "controller", ...}`` or a :meth:`hssv_casadi.control.gain_files.GainFile.as_dict`);
    ``model``: the CompiledModel that ran it (its build id is recorded; default: the library
    :func:`hssv_casadi.load_compiled` finds).
    """
    if model is None:
        model = load_compiled()
    if not isinstance(controller, str):              # a Controller (duck-typed: a layer up)
        description = description or controller.description
        gain = gain or {"source": "controller", "name": controller.name,
                        "description": controller.description}
        controller = controller.name
    p = result.params
    return {
        "format": RUN_FORMAT,
        "params": params_to_dict(p),
        "x0": [float(v) for v in result.states[0]],
        "x0_states": list(result.state_names),
        "t0_s": float(result.time[0]),
        "t_final_s": float(result.time[-1] if t_final is None else t_final),
        "dt_s": float(result.dt),
        "record_every": int(result.record_every),
        "controller": {"name": controller, "description": description,
                       "gain": gain or {"source": "unknown"}},
        "disturbance": {"amplitude_m_s2": p.disturbance.amplitude,
                        "start_s": p.disturbance.start, "width_s": p.disturbance.width},
        "library": {"build_id": model.manifest["build_id"],
                    "batch_build_id": model.manifest.get("batch_build_id"),
                    "directory": str(model.directory)},
        "versions": _versions(),
    }


def run_summary(result, *, diverged_at_s: float | None = None, extra: dict | None = None,
                provenance_info: dict | None = None) -> dict:
    """summary.json's dict: the result's metrics, ``diverged_at_s``, ``extra`` keys and the
    provenance (:func:`provenance` with its defaults when ``provenance_info`` is None)."""
    out = dict(result.summary) if result is not None else {}
    out["diverged_at_s"] = diverged_at_s
    out.update(extra or {})
    if provenance_info is not None:
        out["provenance"] = dict(provenance_info)
    elif result is not None:
        out["provenance"] = provenance(result)
    return out


def save_run(folder, result, summary: dict | None = None, *, controller=None, model=None,
             csv_step_s: float = CSV_STEP_S, csv_every_rows: int | None = None) -> Path:
    """Write a run folder (see the module docstring): summary.json and the trajectory files.

    Each file is written atomically; the folder is created when missing.

    Parameters
    ----------
    folder : str or os.PathLike
        The run folder to write.
    result : SimResult or None
        The run (a diverged run's partial one), or None when nothing was recorded (then
        only summary.json is written).
    summary : dict, optional
        :func:`run_summary`'s dict; default made here, with the provenance of
        ``controller`` and ``model`` (see :func:`provenance`).
    controller : str or Controller, optional
        The controller's name or the :class:`~hssv_casadi.control.controllers.Controller`
        that made the gain, recorded in the provenance when ``summary`` is None.
    model : CompiledModel, optional
        The library that ran ``result`` (its build id is recorded); default the one
        :func:`hssv_casadi.load_compiled` finds.
    csv_step_s : float, optional
        The CSV keeps about every ``csv_step_s`` [s] of the trajectory (default 1 ms).
    csv_every_rows : int, optional
        Keep every ``csv_every_rows``-th recorded row in the CSV instead.

    Returns
    -------
    pathlib.Path
        The folder written.

    Raises
    ------
    LibraryError
        ``summary`` and ``model`` are None, ``result`` is given, and no compiled library
        is found (the provenance records its build id).
    """
    folder = Path(folder)
    if summary is None:
        prov = provenance(result, model=model, controller=controller or "") \
            if result is not None else None
        summary = run_summary(result, provenance_info=prov)
    if result is not None:
        buf = _stdio.BytesIO()
        np.savez_compressed(buf, time=result.time, states=result.states, signals=result.signals,
                            state_names=np.array(result.state_names),
                            signal_names=np.array(layout.SIGNALS))
        atomic_write_bytes(folder / "trajectory.npz", buf.getvalue())
        every = csv_every_rows or csv_every(result.dt, result.record_every, result.time.size,
                                            csv_step_s)
        header, cols = csv_columns(result, every)
        atomic_write_csv(folder / "trajectory.csv", header, cols)
        summary.setdefault("provenance", {})["csv_every_records"] = every
    atomic_write_json(folder / "summary.json", summary)
    return folder


def _same(a, b) -> bool:
    return json.dumps(jsonable(a), sort_keys=True) == json.dumps(jsonable(b), sort_keys=True)


def load_run(folder) -> SavedRun:
    """Read a run folder written by :func:`save_run` (or ``hssv simulate --out``).

    The trajectory is rebuilt as a SimResult with the saved Params, dt and record_every, and
    its metrics are recomputed and compared with the saved ones: a folder whose files do not
    agree is refused.

    Parameters
    ----------
    folder : str or os.PathLike
        The run folder (holding summary.json and, unless nothing was recorded,
        trajectory.npz).

    Returns
    -------
    SavedRun
        The folder, the rebuilt result (None when no trajectory was saved) and the summary.

    Raises
    ------
    ParameterError
        No or unreadable summary.json, another format, or files that do not agree (the
        message names the file and what differs).
    """
    folder = Path(folder)
    spath = folder / "summary.json"
    if not spath.is_file():
        raise ParameterError("run folder", str(folder), "a folder with summary.json (written "
                                                        "by `hssv simulate --out` or save_run)")
    try:
        summary = json.loads(spath.read_text())
    except json.JSONDecodeError as exc:
        raise ParameterError("run folder", str(spath), f"readable JSON ({exc})") from None
    prov = summary.get("provenance")
    if not isinstance(prov, dict) or prov.get("format") != RUN_FORMAT:
        raise ParameterError(f"{spath}: provenance.format",
                             None if not isinstance(prov, dict) else prov.get("format"),
                             f"{RUN_FORMAT!r} (a run saved by this version)")
    npz = folder / "trajectory.npz"
    if not npz.is_file():
        return SavedRun(folder, None, summary)
    with np.load(npz, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    params = params_from_dict(prov["params"], f"{spath}: provenance.params")
    names = tuple(str(s) for s in arrays["state_names"])
    if tuple(str(s) for s in arrays["signal_names"]) != layout.SIGNALS:
        raise ParameterError(f"{npz}: signal_names", list(arrays["signal_names"]),
                             f"the signals of this version {layout.SIGNALS}")
    if names != tuple(prov["x0_states"]) or not np.array_equal(arrays["states"][0], prov["x0"]):
        raise ParameterError(f"{npz}: states[0]", arrays["states"][0].tolist(),
                             f"the x0 of summary.json {prov['x0']}")
    res = SimResult(time=arrays["time"], states=arrays["states"], signals=arrays["signals"],
                    state_names=names, params=params, dt=float(prov["dt_s"]),
                    record_every=int(prov["record_every"]))
    metrics = res.summary
    bad = [k for k, v in metrics.items() if not _same(v, summary.get(k))]
    if bad:
        raise ParameterError(f"{spath}: {bad[0]}", summary.get(bad[0]),
                             f"the value its trajectory gives, {jsonable(metrics[bad[0]])!r}")
    return SavedRun(folder, res, summary)


__all__ = ["SavedRun", "csv_columns", "csv_every", "load_run", "provenance", "run_summary",
           "save_run"]
