"""What several commands share: the operating-point options and reading a gain."""

from __future__ import annotations

import argparse
import json
import sys
import warnings

import numpy as np

from .. import layout, validation
from ..errors import ParameterError
from ..gains import read_gain_file
from ..params import CONVENTIONS, Vehicle


def vehicle_args(ap: argparse.ArgumentParser) -> None:
    """--speed, --sigma, --convention."""
    ap.add_argument("--speed", type=float, default=Vehicle().V, help="V [m/s]")
    ap.add_argument("--sigma", type=float, default=Vehicle().sigma, help="cavitation number")
    ap.add_argument("--convention", choices=tuple(CONVENTIONS), default="consistent")


def vehicle(args) -> Vehicle:
    """The Vehicle of --speed, --sigma, --convention."""
    return Vehicle(V=args.speed, sigma=args.sigma, convention=args.convention)


GAIN_FORM = ("JSON: a matrix M or an object {\"K\": M}, M a 2x4 (over z, w, q, theta) or "
             "2x6 matrix")


def _gain_json(option: str, shown: str, text: str) -> np.ndarray:
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise ParameterError(option.split()[0], shown, f"{GAIN_FORM} (not JSON: {exc})") from None
    if isinstance(data, dict):
        if "K" not in data:
            raise ParameterError(option.split()[0], shown,
                                 f"{GAIN_FORM} (the object has no key \"K\")")
        data = data["K"]
    nu, nx, nf = len(layout.INPUTS), len(layout.PLANT_STATES), len(layout.FEEDBACK_STATES)
    return validation.real_array(option, data, ((nu, nx), (nu, nf)), f"{GAIN_FORM} of numbers")


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0 (a seed)."""
    v = int(text)
    if v < 0:
        raise ValueError(text)
    return v


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (workers, samples, starts, record interval)."""
    v = int(text)
    if v < 1:
        raise ValueError(text)
    return v


def read_gain_with_source(args, v: Vehicle | None = None):
    """(K, how it was made) from --gain-file / --gain, else (None, None): the controller's
    own. With ``v``, a gain file designed at another operating point is used with a note."""
    if args.gain_file:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            gf = read_gain_file(args.gain_file, v)
        for w in caught:
            print(f"hssv: note: {w.message}", file=sys.stderr)
        return gf.K, {**gf.as_dict(), "description": gf.describe()}
    if args.gain:
        return _gain_json("--gain", args.gain, args.gain), {
            "source": "command line (--gain)", "designed_at": None,
            "description": "gain given with --gain"}
    return None, None


def read_gain(args, v: Vehicle | None = None):
    """K from --gain-file / --gain, else None (the controller's own)."""
    return read_gain_with_source(args, v)[0]
