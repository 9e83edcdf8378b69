"""The arrays the interactive report draws, beside ``summary.json``: ``report_data.npz``.

Written once by ``hssv reproduce`` (atomically), read by :mod:`hssv_casadi.report.html_report`;
the renderer never simulates. Contents (all SI and radians; float32 is plenty for a plot):

``hist:<run>``           (n, len(HISTORY_COLUMNS)) a time history, decimated to
                         :data:`HISTORY_STEP_S` (the first sample is t = 0; a diverged run
                         stops at its last sample inside the bounds)
``hist_t0:<run>``, ``hist_dt:<run>``   start time and sample spacing [s]
``roa:<plane>:x``        (m, 2) simulated starts in a plane of the Riccati estimate
``roa:<plane>:outcome``  (m,) 0 diverged, 1 other (bounded, not converged), 2 converged
``roa:<plane>:ellipse``  [P00, P01, P11, level, c0, c1]: the estimate's cut through the plane
``roa:<plane>:names``    the two state names
``map:<controller>:*``   an empirical ROA map of the sweeps: ``x`` (m, 2) starts over
                         ``names``, ``outcome`` as above (2 = attracted)
``mc:<controller>:*``    a Monte Carlo: ``values`` (n, k) over ``names``, ``diverged`` (n,),
                         ``peaks`` (n, 4) over :data:`MC_PEAK_COLUMNS` (NaN where diverged)
``mpc_times:<name>``     (n,) solve times [s], when a study saved them

Keys are strings with ``:`` separators; names inside them may hold spaces and commas.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np

from ..base.errors import ParameterError
from ..base.files import atomic_write_bytes

#: The columns of every saved time history, and where each comes from.
HISTORY_COLUMNS = ("z", "w", "q", "theta", "delta_c", "delta_f", "delta_c_rate",
                   "delta_f_rate")
_FROM_STATE = {"z", "w", "q", "theta"}
#: Spacing of the saved time histories [s]: 1 ms, three samples a servo time constant
#: (1/300 s); peaks are taken from the full-rate metrics in summary.json, not from here.
HISTORY_STEP_S = 1.0e-3
MC_PEAK_COLUMNS = ("delta_c_peak_deg", "delta_c_peak_rate_deg_s", "delta_f_peak_deg",
                   "delta_f_peak_rate_deg_s")
OUTCOME_CODES = {"diverged": 0, "other": 1, "converged": 2}


def history(result, step_s: float = HISTORY_STEP_S) -> dict[str, np.ndarray]:
    """The decimated time history of a SimResult as the arrays :func:`write` stores."""
    rec_dt = result.dt * result.record_every
    every = max(1, int(round(step_s / rec_dt)))
    cols = [result.state(c) if c in _FROM_STATE else result.signal(c) for c in HISTORY_COLUMNS]
    data = np.column_stack(cols)[::every].astype(np.float32)
    return {"data": data, "t0": float(result.time[0]), "dt": float(rec_dt * every)}


class ReportData:
    """Collects the arrays while ``reproduce`` runs; :meth:`write` saves them in one file."""

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}

    def add_history(self, name: str, result) -> None:
        """Store the decimated time history of run ``name`` (nothing for None or a single sample).

        Parameters
        ----------
        name : str
            The run's key (``hist:<name>``).
        result : SimResult or None
            The run (SI units, radians).
        """
        if result is None or result.time.size < 2:
            return
        h = history(result)
        self.arrays[f"hist:{name}"] = h["data"]
        self.arrays[f"hist_t0:{name}"] = np.array(h["t0"])
        self.arrays[f"hist_dt:{name}"] = np.array(h["dt"])

    def add_roa_plane(self, plane: str, names, x: np.ndarray, outcome, ellipse) -> None:
        """``outcome``: strings of :data:`OUTCOME_CODES`; ``ellipse``: (P2, level, centre)."""
        P2, level, centre = ellipse
        P2 = np.asarray(P2, float)
        self.arrays[f"roa:{plane}:x"] = np.asarray(x, float)
        self.arrays[f"roa:{plane}:outcome"] = np.array([OUTCOME_CODES[str(o)] for o in outcome],
                                                       dtype=np.int8)
        self.arrays[f"roa:{plane}:ellipse"] = np.array(
            [P2[0, 0], 0.5 * (P2[0, 1] + P2[1, 0]), P2[1, 1], float(level), *np.ravel(centre)])
        self.arrays[f"roa:{plane}:names"] = np.array(list(names))

    def add_map(self, controller: str, names, x: np.ndarray, outcome: np.ndarray) -> None:
        """Store an empirical ROA map of the sweeps for ``controller``.

        Parameters
        ----------
        controller : str
            The controller's key (``map:<controller>:*``).
        names : sequence of str
            The two state names of the plane.
        x : numpy.ndarray
            (m, 2) starts over ``names`` (SI units, radians).
        outcome : numpy.ndarray
            (m,) outcome codes (:data:`OUTCOME_CODES`; 2 = attracted).
        """
        self.arrays[f"map:{controller}:x"] = np.asarray(x, np.float32)
        self.arrays[f"map:{controller}:outcome"] = np.asarray(outcome, np.int8)
        self.arrays[f"map:{controller}:names"] = np.array(list(names))

    def add_monte_carlo(self, controller: str, names, values, diverged, peaks) -> None:
        """Store a Monte Carlo of the sweeps for ``controller``.

        Parameters
        ----------
        controller : str
            The controller's key (``mc:<controller>:*``).
        names : sequence of str
            The k sampled parameters.
        values : numpy.ndarray
            (n, k) sampled values over ``names``.
        diverged : numpy.ndarray
            (n,) whether each run diverged.
        peaks : numpy.ndarray
            (n, 4) peaks over :data:`MC_PEAK_COLUMNS` [deg, deg/s] (NaN where diverged).
        """
        self.arrays[f"mc:{controller}:values"] = np.asarray(values, np.float32)
        self.arrays[f"mc:{controller}:names"] = np.array(list(names))
        self.arrays[f"mc:{controller}:diverged"] = np.asarray(diverged, bool)
        self.arrays[f"mc:{controller}:peaks"] = np.asarray(peaks, np.float32)

    def write(self, path) -> Path:
        """Write the arrays collected to ``path`` (``report_data.npz``, compressed, atomically).

        Parameters
        ----------
        path : str or os.PathLike
            The file to write.

        Returns
        -------
        pathlib.Path
            The file written.
        """
        buf = io.BytesIO()
        np.savez_compressed(buf, **self.arrays)
        return atomic_write_bytes(Path(path), buf.getvalue())


def read(path) -> dict[str, np.ndarray]:
    """Every array of a ``report_data.npz`` ({} when the file does not exist)."""
    path = Path(path)
    if not path.is_file():
        return {}
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as exc:
        raise ParameterError("report data", str(path), f"a readable .npz ({exc})") from None


def grouped(arrays: dict[str, np.ndarray], prefix: str) -> dict[str, dict[str, np.ndarray]]:
    """``{"<name>": {"<field>": array}}`` for the keys ``<prefix>:<name>:<field>``, in the
    order they were written."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for key, arr in arrays.items():
        if not key.startswith(prefix + ":"):
            continue
        name, _, fld = key[len(prefix) + 1:].rpartition(":")
        out.setdefault(name, {})[fld] = arr
    return out


def histories(arrays: dict[str, np.ndarray]) -> dict[str, dict]:
    """``{run: {"t": (n,), column: (n,) ...}}`` of every saved time history."""
    out = {}
    for key, data in arrays.items():
        if key.startswith("hist:"):
            name = key[5:]
            t0, dt = float(arrays[f"hist_t0:{name}"]), float(arrays[f"hist_dt:{name}"])
            h = {"t0": t0, "dt": dt, "t": t0 + dt * np.arange(data.shape[0])}
            h.update({c: data[:, i] for i, c in enumerate(HISTORY_COLUMNS)})
            out[name] = h
    return out
