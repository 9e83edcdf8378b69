"""The console command ``hssv`` (also ``python -m hssv_casadi``): one parser, each command
one library call; bad input is one line on stderr and exit status 2, never a traceback."""

from __future__ import annotations

import argparse
import sys

import matplotlib

from ..errors import CertificateError, LibraryError, ParameterError
from . import design, plot, roa, run, sweep


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hssv", description="HSSV models, controllers and the "
                                 "simulations of Bai & Song 2022, compiled with CasADi.")
    sub = ap.add_subparsers(dest="command", required=True)
    for module in (run, roa, design, sweep, plot):
        module.register(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    matplotlib.use("Agg")  # an entry point: figures go to files, never a window
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, LibraryError, CertificateError) as exc:
        print(f"hssv: error: {exc}", file=sys.stderr)
        return 2


__all__ = ["build_parser", "main"]
