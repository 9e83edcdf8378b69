"""What several commands share: the operating-point options and reading a gain."""

from __future__ import annotations

import argparse
import json
import sys
import warnings

import numpy as np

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
        return np.asarray(json.loads(args.gain), dtype=float), {
            "source": "command line (--gain)", "designed_at": None,
            "description": "gain given with --gain"}
    return None, None


def read_gain(args, v: Vehicle | None = None):
    """K from --gain-file / --gain, else None (the controller's own)."""
    return read_gain_with_source(args, v)[0]
