"""What several commands share: the operating-point options and reading a gain."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from .. import layout, validation
from ..errors import ParameterError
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


def read_gain(args):
    """K from --gain-file / --gain (checked: JSON, a 2x4 or 2x6 real matrix), else None
    (the controller's own). Every malformed gain is a ParameterError naming the option."""
    if args.gain_file:
        path = Path(args.gain_file)
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
            raise ParameterError("--gain-file", str(path), f"a readable file holding "
                                 f"{GAIN_FORM} ({why})") from None
        return _gain_json(f"--gain-file {path}", str(path), text)
    if args.gain:
        return _gain_json("--gain", args.gain, args.gain)
    return None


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
