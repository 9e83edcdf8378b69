"""``hssv roa``: circle criterion, Riccati ROA estimate and its check by simulation."""

from __future__ import annotations

import json
import sys

from ..files import jsonable
from ..jobs.roa import roa_study_and_write
from ..params import Params
from .common import check_trim, nonnegative_int, read_gain, redesign_note, vehicle, vehicle_args


def cmd_roa(args) -> int:
    K = read_gain(args)
    check_trim(Params(vehicle=vehicle(args)))
    if K is None:
        redesign_note(args, "the pole-placement K")
    run = roa_study_and_write(K, vehicle(args), y_max=args.y_max, samples=args.samples,
                              grid=args.grid, seed=args.seed, t_final=args.t_final,
                              out=args.out)
    if args.out:
        print(f"wrote {run.markdown_path}, {run.summary_path} and {len(run.figures)} figures",
              file=sys.stderr if args.json else sys.stdout)
    if args.json or not args.out:
        print(json.dumps(jsonable(run.summary), indent=2))
    return 0


def register(subparsers) -> None:
    """Add ``hssv roa`` to the ``hssv`` command."""
    r = subparsers.add_parser(
        "roa", help="circle criterion, Riccati ROA estimate (paper Eqs. 33-38) and its check "
                    "by simulation")
    vehicle_args(r)
    r.add_argument("--gain", help="K as JSON, 2x4 or 2x6 (default: the project's "
                                  "pole-placement gain)")
    r.add_argument("--gain-file", help="JSON file with K (a list, or an object with key K)")
    r.add_argument("--y-max", type=float, default=None,
                   help="interval abs(w - w_eq) <= y_max [m/s] of the estimate (default: the "
                        "volume-optimal one)")
    r.add_argument("--samples", type=nonnegative_int, default=100,
                   help="simulated starts inside and on the boundary of each estimate "
                        "(0: no simulation check)")
    r.add_argument("--grid", type=nonnegative_int, default=17, help="grid points per axis beyond the "
                                                        "estimate (0: none)")
    r.add_argument("--seed", type=nonnegative_int, default=20221115,
                   help="seed of the simulated starts (reproducible)")
    r.add_argument("--t-final", type=float, default=4.0, help="simulated horizon [s]")
    r.add_argument("--out", help="folder for fig06/fig07 PNGs, roa.md, roa_summary.json")
    r.add_argument("--json", action="store_true", help="print the numbers as JSON")
    r.set_defaults(func=cmd_roa)
