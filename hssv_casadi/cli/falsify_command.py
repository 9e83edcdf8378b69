"""``hssv falsify``: the worst-case search of a design over the +-10 % box (docs/falsification.md)."""

from __future__ import annotations

import json
import sys

from ..base.files import jsonable
from ..control.controllers import CONTROLLERS
from ..jobs.falsify_job import METHODS, falsify_and_write
from .commands import help_of
from .common import nonnegative_int, positive_int

#: The designs --controller offers: the named controllers and the MPC.
DESIGN_CHOICES = CONTROLLERS + ("mpc",)


def cmd_falsify(args) -> int:
    """``hssv falsify``: search the design's worst run, print it (``--json``: all of it).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv falsify``.

    Returns
    -------
    int
        0 if no run violated the spec, 3 if the search found one (the spec is falsified).
    """
    run = falsify_and_write(args.controller, args.spec, budget=args.budget, seed=args.seed,
                            rel=args.rel, servo_rel=args.servo_rel, starts=args.starts,
                            pulse=args.pulse, method=args.method, popsize=args.popsize,
                            settle_tol=args.settle_tol, threads=args.threads, out=args.out)
    d = run.data
    if args.json:
        print(json.dumps(jsonable(d), indent=2))
    else:
        w = d["worst"]
        dev = ", ".join(f"{k.split('.')[-1]} {v:+.1f} %" for k, v in
                        w["deviation_percent"].items())
        other = ", ".join(f"{k} {v:.4g}" for k, v in w["settings"].items()
                          if k.startswith(("x0.", "disturbance.")))
        if other:
            dev += f"; {other} (SI)"
        verdict = (f"FALSIFIED after {d['first_failure_run']} runs" if d["falsified"]
                   else "not falsified")
        print(f"{d['design']}: {verdict} ({d['n_runs']} runs, {d['method']}, seed {d['seed']}); "
              f"least robustness {w['robustness']:.4g} of {' and '.join(d['spec'])}; "
              f"worst vehicle: {dev}")
    if run.path:
        print(f"wrote {run.path}", file=sys.stderr if args.json else sys.stdout)
    return 3 if d["falsified"] else 0


def register(subparsers) -> None:
    """Add ``hssv falsify`` to the ``hssv`` command."""
    f = subparsers.add_parser("falsify", help=help_of("falsify"))
    f.add_argument("--controller", choices=DESIGN_CHOICES, default="ladrc",
                   help="the design (named controllers with limited servos, or the MPC)")
    f.add_argument("--spec", default="default",
                   help="'default' (divergence,planing,settling), 'all', or a comma list of "
                        "divergence, planing, servo, settling")
    f.add_argument("--budget", type=positive_int, default=1000, help="the most runs")
    f.add_argument("--seed", type=nonnegative_int, default=0,
                   help="the seed: the same seed gives the same search")
    f.add_argument("--rel", type=float, default=0.10,
                   help="half-width of the box of m, L, n, V, sigma, Cx0 (a fraction)")
    f.add_argument("--servo-rel", type=float, default=None,
                   help="also vary the servos' bandwidth, angle and rate limits by this "
                        "fraction")
    f.add_argument("--starts", action="store_true",
                   help="also vary the start: z0 in +-0.1 m, w0 in +-0.5 m/s")
    f.add_argument("--pulse", action="store_true",
                   help="also vary a pulse on w': +-20 m/s^2, start 0-1 s, width 0-0.1 s")
    f.add_argument("--method", choices=METHODS, default="cma-es",
                   help="the search, or plain Monte Carlo (the baseline)")
    f.add_argument("--popsize", type=positive_int, default=None,
                   help="CMA-ES's first population (default 4 + 3 ln(dim), at least 8)")
    f.add_argument("--settle-tol", type=float, default=0.01,
                   help="the settling part's tolerance on |z(T) - r| [m]")
    f.add_argument("--threads", type=positive_int, default=1, help="batch engine threads")
    f.add_argument("--json", action="store_true", help="print the whole result as JSON")
    f.add_argument("--out", help="write the result's JSON to this file")
    f.set_defaults(func=cmd_falsify)
