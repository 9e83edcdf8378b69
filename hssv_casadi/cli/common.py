"""What several commands share: the operating-point options and reading a gain."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..params import CONVENTIONS, Vehicle


def vehicle_args(ap: argparse.ArgumentParser) -> None:
    """--speed, --sigma, --convention."""
    ap.add_argument("--speed", type=float, default=Vehicle().V, help="V [m/s]")
    ap.add_argument("--sigma", type=float, default=Vehicle().sigma, help="cavitation number")
    ap.add_argument("--convention", choices=tuple(CONVENTIONS), default="consistent")


def vehicle(args) -> Vehicle:
    """The Vehicle of --speed, --sigma, --convention."""
    return Vehicle(V=args.speed, sigma=args.sigma, convention=args.convention)


def read_gain(args):
    """K from --gain-file / --gain, else None (the controller's own)."""
    if args.gain_file:
        data = json.loads(Path(args.gain_file).read_text())
        return np.asarray(data["K"] if isinstance(data, dict) else data, dtype=float)
    if args.gain:
        return np.asarray(json.loads(args.gain), dtype=float)
    return None
