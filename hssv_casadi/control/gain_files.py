"""Gain files: a K with the operating point it was designed at.

``hssv design --out K.json`` writes one (the design's JSON: ``K``, ``method``,
``requested_poles`` and the operating point under ``vehicle`` = {V, sigma, convention}).
A plain JSON list (2x4 or 2x6) is accepted too; its operating point is then unknown.
:func:`read_gain_file` warns (:class:`GainOperatingPointWarning`) when the gain is used at
another operating point than the one it records: K is not re-designed, and a gain placed
at 60 m/s does not place the same poles at 75 m/s.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..base import vectors as layout, schema
from ..model.params import CONVENTIONS, Actuators, Params, Vehicle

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
    #: the law's offsets when the file has them (``hssv design --saturation`` writes the law
    #: about the trim), else None
    delta_ff: tuple | None = None
    x_ref: tuple | None = None
    #: the servos the law was designed and certified for (``limits``: delta_max_deg,
    #: rate_max_deg_s, servo_omega_rad_s), None when the file does not say
    limits: dict | None = None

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
        if self.limits:
            lim = self.limits
            parts.append(f"for servo limits {lim['delta_max_deg']:g} deg, "
                         f"{lim['rate_max_deg_s']:g} deg/s")
        return "; ".join(parts)

    def as_dict(self) -> dict:
        """How the gain was made, for a run's provenance: the file, the design and its point."""
        return {"source": "file", "path": self.path, "designed_at": self.designed_at,
                "method": self.method, "requested_poles": self.poles,
                "designed_for_limits": self.limits}


def servo_limits(actuators: Actuators) -> dict:
    """The servos a law is designed for, as a gain file records them (``limits``):
    {delta_max_deg, rate_max_deg_s, servo_omega_rad_s}."""
    return {"delta_max_deg": math.degrees(actuators.delta_max),
            "rate_max_deg_s": math.degrees(actuators.rate_max),
            "servo_omega_rad_s": float(actuators.omega)}


def limits_actuators(limits: dict, base: Actuators | None = None) -> Actuators:
    """``base`` (default ``Actuators()``) with a gain file's recorded ``limits``."""
    return dataclasses.replace(base if base is not None else Actuators(),
                               delta_max=math.radians(limits["delta_max_deg"]),
                               rate_max=math.radians(limits["rate_max_deg_s"]),
                               omega=float(limits["servo_omega_rad_s"]))


def operating_point(vehicle: Vehicle) -> dict:
    """The operating point a gain is designed at: {V [m/s], sigma [-], convention}."""
    return {"V": float(vehicle.V), "sigma": float(vehicle.sigma),
            "convention": vehicle.convention}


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


_NU, _NX, _NF = len(layout.INPUTS), len(layout.PLANT_STATES), len(layout.FEEDBACK_STATES)
_K = schema.Array(((_NU, _NX), (_NU, _NF)))
#: The keys of a gain file that are read, with their schema.
GAIN_FIELDS = {
    "K": _K,
    "vehicle": schema.Table({"V": schema.POSITIVE, "sigma": schema.POSITIVE,
                             "convention": schema.Text(tuple(CONVENTIONS))},
                            required=("V", "sigma", "convention"),
                            what="a table of V, sigma and convention (the operating point of "
                                 "the design)"),
    "method": schema.Text(max_chars=200),
    "requested_poles": schema.OneOf((schema.Null(), schema.Array(tuple((n, 2) for n in
                                                                      range(1, 13)))),
                                    "a list of [re, im] pairs or null"),
    "limits": schema.Table({"delta_max_deg": schema.Real(0.0, 90.0, lo_open=True),
                            "rate_max_deg_s": schema.POSITIVE,
                            "servo_omega_rad_s": schema.POSITIVE},
                           required=("delta_max_deg", "rate_max_deg_s", "servo_omega_rad_s"),
                           what="a table of delta_max_deg, rate_max_deg_s and servo_omega_rad_s "
                                "(the servos the law was designed and certified for)"),
    "delta_ff": schema.Array(((_NU,),)),
    "x_ref": schema.Array(((_NX,), (_NF,))),
    "K_rows": schema.ListOf(schema.Text(), _NU, _NU),
    "K_columns": schema.ListOf(schema.Text(), _NX, _NF),
    "sign_convention": schema.Text(max_chars=200),
    # free text for the user's own annotations (not read)
    "note": schema.Text(), "description": schema.Text(),
}
#: The keys `hssv design` (and `--saturation`) write besides those: their report, not read
#: back, accepted as they are; any other key is refused by name.
REPORT_KEYS = (
    "robust_K", "kappa_F", "kappa_F_unit", "kappa_2", "kappa_2_unit", "achieved_poles",
    "pole_error_rel", "iterations", "total_iterations", "start", "n_starts", "seed",
    "converged", "gradient_norm", "accepted", "reason", "best_baseline", "baselines", "trim",
    "robustness", "sweep", "design", "certificate", "synthesis_certificate", "targets",
    "simulation_check", "tradeoff")
GAIN_OBJECT = schema.Table({**GAIN_FIELDS, **{k: schema.Unread() for k in REPORT_KEYS}},
                           required=("K",), what="a 2x4 or 2x6 list, or an object with key K",
                           keys=f"one of the keys {sorted(GAIN_FIELDS)} or a key of the report "
                                f"`hssv design` writes")
GAIN_FORM = ("JSON: a matrix M or an object {\"K\": M}, M a 2x4 (over z, w, q, theta) or "
             "2x6 matrix")


def parse_gain(data, source: str) -> GainFile:
    """A :class:`GainFile` from a parsed gain document (a 2x4/2x6 list, or an object: the
    keys of :data:`GAIN_FIELDS` checked, those of :data:`REPORT_KEYS` accepted unread, any
    other refused by name); ``source`` names the file (or option) in a refusal."""
    if isinstance(data, list):
        K = schema.check(_K, data, source, "K")
        with schema.in_file(source):
            Params(K=K)                                  # the one check of K's values
        return GainFile(K=K, path=source)
    g = schema.check(GAIN_OBJECT, data, source)
    K = g["K"]
    if "K_rows" in g and tuple(g["K_rows"]) != layout.INPUTS:
        raise schema.refuse(source, "K_rows", g["K_rows"], f"{list(layout.INPUTS)}")
    columns = layout.PLANT_STATES if K.shape[1] == _NX else layout.FEEDBACK_STATES
    if "K_columns" in g and tuple(g["K_columns"]) != columns:
        raise schema.refuse(source, "K_columns", g["K_columns"],
                            f"{list(columns)} (the columns of the {K.shape[0]}x{K.shape[1]} K)")
    with schema.in_file(source):
        Params(K=K, delta_ff=g.get("delta_ff", (0.0, 0.0)),
               x_ref=g.get("x_ref", (0.0,) * _NF))      # the one check of the law's values
    poles = g.get("requested_poles")
    return GainFile(K=K, path=source, designed_at=g.get("vehicle"), method=g.get("method"),
                    poles=None if poles is None else poles.tolist(),
                    delta_ff=None if "delta_ff" not in g else tuple(g["delta_ff"].tolist()),
                    x_ref=None if "x_ref" not in g else tuple(g["x_ref"].tolist()),
                    limits=None if "limits" not in g else dict(g["limits"]))


def read_gain_file(path, vehicle: Vehicle | None = None) -> GainFile:
    """Read a gain file (the one reader of gain files: ``--gain-file``, a sweep's
    ``gain_file``, ``hssv roa --limits``); with ``vehicle``, warn if the gain was designed
    elsewhere.

    Raises
    ------
    FileFormatError
        (a ParameterError) Unreadable file, not UTF-8 JSON, no K, a K that is not a finite
        2x4 / 2x6 matrix, a key of the wrong type or an unknown key.
    """
    path = str(path)
    gf = parse_gain(schema.load_json(path, "gain file (JSON)"), f"gain file {path}")
    gf = dataclasses.replace(gf, path=path)
    designed_at = gf.designed_at
    if vehicle is not None and designed_at is not None:
        diff = differences(designed_at, vehicle)
        if diff:
            warnings.warn(GainOperatingPointWarning(
                f"the gain of {path} was designed at another operating point: "
                f"{'; '.join(diff)}. It is used as it is (not re-designed); "
                f"`hssv design --speed ... --sigma ...` makes one for this point."),
                stacklevel=2)
    return gf
