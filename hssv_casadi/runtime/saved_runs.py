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

``summary.json`` also records, under ``sha256``, the run format and the SHA-256 of the arrays
and of the rest of the summary. :func:`load_run` reads the folder through the schema layer
(hssv_casadi/schema.py: only the npz members it knows, each header checked before its data,
the size within the memory budget), checks both hashes and the arrays against each other,
and gives the run back as a :class:`SavedRun` whose ``result`` equals the saved one (arrays,
Params, dt) and whose metrics, recomputed from the arrays, are checked against the saved
ones before it is returned (docs/reliability.md, "Run folders").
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

from ..base import vectors as layout, schema
from ..base.errors import ParameterError
from ..base.files import atomic_write_bytes, atomic_write_csv, atomic_write_json, jsonable
from ..model.params import params_from_dict, params_to_dict
from .library import load_compiled
from .results import SimResult

#: 2: summary.json records the SHA-256 of the arrays and of the rest of the summary.
RUN_FORMAT = "hssv_casadi run 2"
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


def _arrays(result) -> dict[str, np.ndarray]:
    """The members of trajectory.npz (and of its hash)."""
    return {"time": np.asarray(result.time, dtype=float),
            "states": np.asarray(result.states, dtype=float),
            "signals": np.asarray(result.signals, dtype=float),
            "state_names": np.array(result.state_names, dtype=str),
            "signal_names": np.array(layout.SIGNALS, dtype=str)}


def save_run(folder, result, summary: dict | None = None, *, controller=None, model=None,
             csv_step_s: float = CSV_STEP_S, csv_every_rows: int | None = None) -> Path:
    """Write a run folder (see the module docstring): summary.json and the trajectory files.

    Each file is written atomically; the folder is created when missing.

    summary.json records under ``sha256`` the SHA-256 of the arrays of trajectory.npz
    (``arrays``, None when there is no trajectory) and of the rest of summary.json
    (``summary``: metrics, provenance, extra keys), which :func:`load_run` checks.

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
        # what the run adds as statistics (the MPC's under "mpc": solves, failures, solve
        # times) is kept; its per-period arrays (commands, solve times) are not
        summary = run_summary(result, provenance_info=prov, extra=None if result is None else
                              {k: v for k, v in result.extra.items() if isinstance(v, dict)})
    summary.pop(HASH_KEY, None)
    arrays = None
    if result is not None:
        arrays = _arrays(result)
        buf = _stdio.BytesIO()
        np.savez_compressed(buf, **arrays)
        atomic_write_bytes(folder / "trajectory.npz", buf.getvalue())
        every = csv_every_rows or csv_every(result.dt, result.record_every, result.time.size,
                                            csv_step_s)
        header, cols = csv_columns(result, every)
        atomic_write_csv(folder / "trajectory.csv", header, cols)
        summary.setdefault("provenance", {})["csv_every_records"] = every
    if isinstance(summary.get("provenance"), dict):
        summary["provenance"]["format"] = RUN_FORMAT
    # the hash of what is written (jsonable: NaN as null), so that load_run finds it again
    written = jsonable(summary)
    written[HASH_KEY] = {"format": RUN_FORMAT,
                         "arrays": None if arrays is None else schema.arrays_sha256(arrays),
                         "summary": schema.json_sha256(written)}
    atomic_write_json(folder / "summary.json", written)
    summary[HASH_KEY] = written[HASH_KEY]
    return folder


def _same(a, b) -> bool:
    return json.dumps(jsonable(a), sort_keys=True) == json.dumps(jsonable(b), sort_keys=True)


#: summary.json's key of the hashes save_run records.
HASH_KEY = "sha256"
#: The arrays of trajectory.npz: float64 time (n,), states (n, nx), signals (n, ns), and
#: the names as unicode text (at most 64 characters a name).
NPZ_MEMBERS = {"time": schema.Member("f", 1), "states": schema.Member("f", 2),
               "signals": schema.Member("f", 2), "state_names": schema.Member("U", 1, 256),
               "signal_names": schema.Member("U", 1, 256)}

_REAL = schema.Real()
_NAMES = schema.ListOf(schema.Text(max_chars=64), 1, 64)
#: provenance in summary.json, as :func:`provenance` writes it.
PROVENANCE = schema.Table({
    "format": schema.Const(RUN_FORMAT),
    "params": schema.Table({}, other=schema.Unread(), what="a table of Params groups"),
    "x0": schema.ListOf(_REAL, 1, 64),
    "x0_states": _NAMES,
    "t0_s": _REAL, "t_final_s": _REAL, "dt_s": schema.POSITIVE,
    "record_every": schema.Integer(1),
    "controller": schema.Table({"name": schema.Text(), "description": schema.Text(),
                                "gain": schema.Table({}, other=schema.Unread())},
                               required=("name", "description", "gain")),
    "disturbance": schema.Table({k: _REAL for k in ("amplitude_m_s2", "start_s", "width_s")}),
    "library": schema.Table({"build_id": schema.Text(),
                             "batch_build_id": schema.OneOf((schema.Text(), schema.Null()),
                                                            "a string or null"),
                             "directory": schema.Text()}),
    "versions": schema.Table({}, other=schema.Text()),
    "csv_every_records": schema.Integer(1),
}, required=("format", "params", "x0", "x0_states", "t0_s", "t_final_s", "dt_s",
             "record_every"))
_HASHES = schema.Table({"format": schema.Const(RUN_FORMAT),
                        "arrays": schema.OneOf((schema.Text(max_chars=64), schema.Null()),
                                               "a SHA-256 or null"),
                        "summary": schema.Text(max_chars=64)},
                       required=("format", "arrays", "summary"))
#: summary.json: the metrics (checked against the trajectory), diverged_at_s, the extra
#: keys a job adds (unread), the provenance and the hashes.
SUMMARY = schema.Table({"provenance": PROVENANCE, HASH_KEY: _HASHES,
                        "diverged_at_s": schema.OneOf((_REAL, schema.Null()),
                                                      "a time [s] or null")},
                       required=(HASH_KEY,), other=schema.Unread(), what="a JSON object")
OLD_FORMAT = ("a run saved by this version, with the SHA-256 of its arrays and provenance "
              "in summary.json; runs saved before it cannot be verified: re-run and re-save "
              "them (`hssv simulate ... --out DIR`)")


def _check_trajectory(arrays: dict, prov: dict, npz: Path) -> None:
    """Shapes, names and values of trajectory.npz against each other and the provenance."""
    time, states, signals = arrays["time"], arrays["states"], arrays["signals"]
    names = tuple(str(s) for s in arrays["state_names"])
    n = time.shape[0]
    nx = len(names)
    plant = layout.PLANT_STATES + layout.INPUTS
    if names[:len(plant)] != plant or names != layout.cl_states(nx - len(plant) - 1):
        raise schema.refuse(npz, "state_names", list(names), "the closed-loop states "
                            f"{plant} then zhat1, zhat2, ...")
    if tuple(str(s) for s in arrays["signal_names"]) != layout.SIGNALS:
        raise schema.refuse(npz, "signal_names", [str(s) for s in arrays["signal_names"]],
                            f"the signals of this version {layout.SIGNALS}")
    if n < 1:
        raise schema.refuse(npz, "time shape", time.shape, "at least one recorded row")
    for key, arr, want in (("states", states, (n, nx)), ("signals", signals,
                                                         (n, len(layout.SIGNALS)))):
        if arr.shape != want:
            raise schema.refuse(npz, f"{key} shape", arr.shape,
                                f"{want}: one row a recorded time, one column a name")
    for key, arr in (("time", time), ("states", states), ("signals", signals)):
        if not np.all(np.isfinite(arr)):
            row = int(np.argmin(np.isfinite(arr).reshape(n, -1).all(axis=1)))
            raise schema.refuse(npz, f"{key}[{row}]", arr[row].tolist(),
                                "finite numbers (a saved trajectory holds no NaN or Inf)")
    if n > 1 and not np.all(np.diff(time) > 0):
        row = int(np.argmin(np.diff(time) > 0)) + 1
        raise schema.refuse(npz, f"time[{row}]", float(time[row]), "increasing times")
    if names != tuple(prov["x0_states"]):
        raise schema.refuse(npz, "state_names", list(names),
                            f"the x0_states of summary.json {prov['x0_states']}")
    if not np.array_equal(states[0], np.asarray(prov["x0"], dtype=float)):
        raise schema.refuse(npz, "states[0]", states[0].tolist(),
                            f"the x0 of summary.json {prov['x0']}")
    if time[0] != prov["t0_s"]:
        raise schema.refuse(npz, "time[0]", float(time[0]),
                            f"the t0_s of summary.json {prov['t0_s']!r}")
    # the recorded grid t0 + k dt record_every (to 1e-9 s: the loops compute it that way)
    grid = prov["t0_s"] + prov["dt_s"] * prov["record_every"] * np.arange(n)
    off = np.abs(time - grid) > 1e-9 * (1.0 + np.abs(grid))
    if off.any():
        row = int(np.argmax(off))
        raise schema.refuse(npz, f"time[{row}]", float(time[row]),
                            f"the recorded time t0 + {row} dt record_every = {grid[row]!r} s")


def load_run(folder) -> SavedRun:
    """Read a run folder written by :func:`save_run` (or ``hssv simulate --out``).

    summary.json is checked against its schema (:data:`SUMMARY`) and its hash, the arrays
    of trajectory.npz are read safely (only the members of :data:`NPZ_MEMBERS`, each
    member's dtype and shape checked before it is read, the size within the memory budget)
    and checked against their hash and against each other; the trajectory is rebuilt as a
    SimResult with the saved Params, dt and record_every, and its metrics are recomputed and
    compared with the saved ones. A folder whose files do not agree is refused
    (FileFormatError, a ParameterError, naming the file, the field and what differs).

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
    FileFormatError
        A ParameterError: no or unreadable summary.json, another format, a hash that does
        not match, or files that do not agree (the message names the file, the field and
        what differs).
    """
    folder = Path(folder)
    spath = folder / "summary.json"
    if not spath.is_file():
        raise ParameterError("run folder", str(folder), "a folder with summary.json (written "
                                                        "by `hssv simulate --out` or save_run)")
    summary = schema.load_json(spath, "run summary (summary.json)")
    if not isinstance(summary, dict):
        raise schema.refuse(spath, "", summary, "a JSON object (a run's summary)")
    hashes = summary.get(HASH_KEY)
    fmt = hashes.get("format") if isinstance(hashes, dict) else None
    if fmt != RUN_FORMAT:
        raise schema.refuse(spath, f"{HASH_KEY}.format", fmt, OLD_FORMAT)
    checked = schema.check(SUMMARY, summary, spath)
    prov = checked.get("provenance")
    hashes = checked[HASH_KEY]
    rest = {k: v for k, v in summary.items() if k != HASH_KEY}
    if schema.json_sha256(rest) != hashes["summary"]:
        raise schema.refuse(spath, f"{HASH_KEY}.summary", hashes["summary"],
                            "the SHA-256 of the rest of summary.json (its metrics or "
                            "provenance were edited after the run was saved)")
    npz = folder / "trajectory.npz"
    if hashes["arrays"] is None:
        if npz.exists():
            raise schema.refuse(npz, "", str(npz), "no trajectory (summary.json records "
                                                   "none: a run that recorded nothing)")
        return SavedRun(folder, None, summary)
    if not npz.is_file():
        raise schema.refuse(npz, "", str(npz), "the trajectory.npz whose hash summary.json "
                                               "records (missing)")
    if "provenance" not in checked:
        raise schema.refuse(spath, "provenance", None, "the provenance of the trajectory")
    arrays = schema.read_npz(npz, NPZ_MEMBERS, required=tuple(NPZ_MEMBERS))
    if schema.arrays_sha256(arrays) != hashes["arrays"]:
        raise schema.refuse(npz, "", "arrays whose SHA-256 differs from summary.json's",
                            "the arrays saved with the run (edited or corrupted since)")
    _check_trajectory(arrays, prov, npz)
    with schema.in_file(spath, "provenance.params"):
        params = params_from_dict(prov["params"], "params")
    res = SimResult(time=arrays["time"], states=arrays["states"], signals=arrays["signals"],
                    state_names=tuple(str(s) for s in arrays["state_names"]), params=params,
                    dt=float(prov["dt_s"]), record_every=int(prov["record_every"]))
    metrics = res.summary
    # a profile run's depth set point follows its knot table, which the folder does not
    # hold: those two metrics are covered by the summary's hash only
    skip = {"final_depth_setpoint_m", "final_depth_error_m"} if "profile" in summary else set()
    bad = [k for k, v in metrics.items() if k not in skip and not _same(v, summary.get(k))]
    if bad:
        raise schema.refuse(spath, bad[0], summary.get(bad[0]),
                            f"the value its trajectory gives, {jsonable(metrics[bad[0]])!r}")
    return SavedRun(folder, res, summary)


__all__ = ["SavedRun", "csv_columns", "csv_every", "load_run", "provenance", "run_summary",
           "save_run"]
