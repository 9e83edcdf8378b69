"""Gain files: a K with the operating point it was designed at.

``hssv design --out K.json`` writes one (the design's JSON: ``K``, ``method``,
``requested_poles`` and the operating point under ``vehicle`` = {V, sigma, convention}).
A plain JSON list (2x4 or 2x6) is accepted too; its operating point is then unknown.
:func:`read_gain_file` warns (:class:`GainOperatingPointWarning`) when the gain is used at
another operating point than the one it records: K is not re-designed, and a gain placed
at 60 m/s does not place the same poles at 75 m/s.
"""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..base.errors import ParameterError
from ..model.params import CONVENTIONS, Params, Vehicle

#: Relative difference of V or sigma below which two operating points are the same.
SAME_POINT_RTOL = 1.0e-9


class GainOperatingPointWarning(UserWarning):
    """A gain is used at another operating point than the one it was designed at."""


@dataclass(frozen=True)
class GainFile:
    """A gain read from a file: K (2x4 or 2x6 as written), where it came from and what it
    records about its design (``designed_at`` None when the file does not say)."""

    K: np.ndarray
    path: str
    designed_at: dict | None = None
    method: str | None = None
    poles: list | None = None
    extra: dict = field(default_factory=dict)

    def describe(self) -> str:
        """One line for summaries: the file, the design method and the operating point."""
        parts = [f"gain file {self.path}"]
        if self.method:
            poles = ""
            if self.poles:
                poles = ", poles (" + ", ".join(
                    f"{complex(re, im):g}".strip("()") for re, im in self.poles) + ")"
            parts.append(f"{self.method} placement{poles}")
        if self.designed_at:
            d = self.designed_at
            parts.append(f"designed at V = {d['V']:g} m/s, sigma = {d['sigma']:g}, "
                         f"{d['convention']} convention")
        else:
            parts.append("operating point not recorded")
        return "; ".join(parts)

    def as_dict(self) -> dict:
        """How the gain was made, for a run's provenance: the file, the design and its point."""
        return {"source": "file", "path": self.path, "designed_at": self.designed_at,
                "method": self.method, "requested_poles": self.poles}


def operating_point(vehicle: Vehicle) -> dict:
    """The operating point a gain is designed at: {V [m/s], sigma [-], convention}."""
    return {"V": float(vehicle.V), "sigma": float(vehicle.sigma),
            "convention": vehicle.convention}


def _designed_at(data: dict, path: str) -> dict | None:
    v = data.get("vehicle")
    if v is None:
        return None
    if not isinstance(v, dict) or not {"V", "sigma", "convention"} <= set(v):
        raise ParameterError(f"{path}: vehicle", v, "an object with V, sigma and convention "
                                                    "(the operating point of the design)")
    if v["convention"] not in CONVENTIONS:
        raise ParameterError(f"{path}: vehicle.convention", v["convention"],
                             f"one of {tuple(CONVENTIONS)}")
    return {"V": float(v["V"]), "sigma": float(v["sigma"]), "convention": v["convention"]}


def differences(designed_at: dict, vehicle: Vehicle) -> list[str]:
    """What differs between a gain's operating point and ``vehicle`` (empty: the same)."""
    here = operating_point(vehicle)
    out = []
    for key, unit in (("V", " m/s"), ("sigma", "")):
        a, b = designed_at[key], here[key]
        if not math.isclose(a, b, rel_tol=SAME_POINT_RTOL, abs_tol=0.0):
            out.append(f"{key} = {a:g}{unit} (designed) vs {b:g}{unit} (used)")
    if designed_at["convention"] != here["convention"]:
        out.append(f"convention {designed_at['convention']} (designed) vs "
                   f"{here['convention']} (used)")
    return out


def read_gain_file(path, vehicle: Vehicle | None = None) -> GainFile:
    """Read a gain file; with ``vehicle``, warn if the gain was designed elsewhere.

    Raises
    ------
    ParameterError
        Unreadable file, no K, or a K that is not a finite 2x4 / 2x6 matrix.
    """
    path = str(path)
    try:
        data = json.loads(Path(path).read_text())
    except OSError as exc:
        raise ParameterError("gain file", path, f"a readable file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ParameterError("gain file", path, f"a text (JSON) file ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ParameterError("gain file", path, f"JSON ({exc})") from None
    if isinstance(data, dict):
        if "K" not in data:
            raise ParameterError(f"gain file {path}", sorted(data)[:8], "an object with key K")
        K, designed_at = data["K"], _designed_at(data, path)
        method, poles = data.get("method"), data.get("requested_poles")
    else:
        K, designed_at, method, poles = data, None, None, None
    try:
        Params(K=K)                               # the one check of K's shape and values
    except ParameterError as exc:
        raise ParameterError(f"gain file {path}: K", exc.value, exc.allowed) from None
    gf = GainFile(K=np.asarray(K, dtype=float), path=path, designed_at=designed_at,
                  method=method, poles=poles)
    if vehicle is not None and designed_at is not None:
        diff = differences(designed_at, vehicle)
        if diff:
            warnings.warn(GainOperatingPointWarning(
                f"the gain of {path} was designed at another operating point: "
                f"{'; '.join(diff)}. It is used as it is (not re-designed); "
                f"`hssv design --speed ... --sigma ...` makes one for this point."),
                stacklevel=2)
    return gf
