"""``hssv roa``: circle criterion, Riccati ROA estimate and its check by simulation."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def cmd_roa(args) -> int:
    from .files import jsonable, atomic_write_json, atomic_write_text
    from .params import Vehicle
    from .roa_report import markdown, study, summary, write_figures

    vehicle = Vehicle(V=args.speed, sigma=args.sigma, convention=args.convention)
    K = None
    if args.gain_file:
        data = json.loads(Path(args.gain_file).read_text())
        K = np.asarray(data["K"] if isinstance(data, dict) else data, dtype=float)
    elif args.gain:
        K = np.asarray(json.loads(args.gain), dtype=float)
    model = None
    if args.samples > 0 or args.grid > 0:
        from .runtime.batch import load_batch

        model = load_batch()
    st = study(model, K=K, vehicle=vehicle, y_max=args.y_max, n_inside=args.samples,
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
    from .params import CONVENTIONS, Vehicle

    r = subparsers.add_parser(
        "roa", help="circle criterion, Riccati ROA estimate (paper Eqs. 33-38) and its check "
                    "by simulation")
    r.add_argument("--speed", type=float, default=Vehicle().V, help="V [m/s]")
    r.add_argument("--sigma", type=float, default=Vehicle().sigma, help="cavitation number")
    r.add_argument("--convention", choices=tuple(CONVENTIONS), default="consistent")
    r.add_argument("--gain", help="K as JSON, 2x4 or 2x6 (default: the project's "
                                  "pole-placement gain)")
    r.add_argument("--gain-file", help="JSON file with K (a list, or an object with key K)")
    r.add_argument("--y-max", type=float, default=None,
                   help="interval abs(w - w_eq) <= y_max [m/s] of the estimate (default: the "
                        "volume-optimal one)")
    r.add_argument("--samples", type=int, default=100,
                   help="simulated starts inside and on the boundary of each estimate "
                        "(0: no simulation check)")
    r.add_argument("--grid", type=int, default=17, help="grid points per axis beyond the "
                                                        "estimate (0: none)")
    r.add_argument("--seed", type=int, default=20221115)
    r.add_argument("--t-final", type=float, default=4.0, help="simulated horizon [s]")
    r.add_argument("--out", help="folder for fig06/fig07 PNGs, roa.md, roa_summary.json")
    r.add_argument("--json", action="store_true", help="print the numbers as JSON")
    r.set_defaults(func=cmd_roa)
