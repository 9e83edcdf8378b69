"""``hssv roa``: circle criterion, Riccati ROA estimate and its check by simulation."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..files import atomic_write_json, atomic_write_text, jsonable
from ..params import Params
from ..report.roa import markdown, summary, write_figures
from ..runtime.batch import load_batch
from ..studies.roa import study
from .common import check_trim, nonnegative_int, read_gain, redesign_note, vehicle, vehicle_args


def cmd_roa(args) -> int:
    K = read_gain(args)
    check_trim(Params(vehicle=vehicle(args)))
    if K is None:
        redesign_note(args, "the pole-placement K")
    model = None
    if args.samples > 0 or args.grid > 0:
        model = load_batch()
    st = study(model, K=K, vehicle=vehicle(args), y_max=args.y_max, n_inside=args.samples,
               n_boundary=args.samples, grid_n=args.grid, seed=args.seed,
               t_final=args.t_final, simulate=args.samples > 0 or args.grid > 0)
    out = summary(st)
    if args.out:
        d = Path(args.out)
        figs = write_figures(st, d)
        atomic_write_json(d / "roa_summary.json", out)
        atomic_write_text(d / "roa.md", markdown(st, figs))
        print(f"wrote {d / 'roa.md'}, {d / 'roa_summary.json'} and {len(figs)} figures",
              file=sys.stderr if args.json else sys.stdout)
    if args.json or not args.out:
        print(json.dumps(jsonable(out), indent=2))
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
