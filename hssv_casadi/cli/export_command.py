"""``hssv export``: a design as a self-contained C99 library for a flight computer or a
hardware-in-the-loop rig (docs/flight-code.md).

Examples (shell)::

    hssv export --controller ladrc --out build/flight/ladrc
    hssv export --gains K.json --out build/flight/mine --prefix mine_
    hssv export --controller lqr-rate --estimator ekf --sensors depth+pitch+q+accel --out ekf
"""

from __future__ import annotations

from ..control.controllers import CONTROLLERS
from ..jobs.export_job import ESTIMATORS, export_design
from .commands import help_of
from .common import vehicle, vehicle_args


def register(subparsers) -> None:
    """Add the ``export`` subcommand."""
    e = subparsers.add_parser("export", help=help_of("export"))
    e.add_argument("--controller", help=f"a shipped design: {', '.join(CONTROLLERS)}")
    e.add_argument("--gains", metavar="FILE", help="a gain file (hssv design --out) instead")
    e.add_argument("--out", required=True, metavar="DIR", help="the folder to write")
    e.add_argument("--prefix", help="C prefix of every symbol (default hssv_<design>_)")
    e.add_argument("--period", type=float, default=None,
                   help="controller period [s] the design is discretised at (default 1 ms; "
                        "the MPC: its OCP's 5 ms)")
    e.add_argument("--estimator", choices=ESTIMATORS, default="kf",
                   help="the estimator (control/estimation: kf, tvkf, ekf; a LADRC design "
                        "flies its leso); builtin: flight/sampled_designs.py's filter")
    e.add_argument("--sensors", default="depth+pitch+q",
                   help="the sensor suite the estimator reads (model/sensors.py SUITES)")
    vehicle_args(e)
    e.set_defaults(func=cmd_export)


def cmd_export(args) -> int:
    """Export the design and print what was written."""
    summary = export_design(args.out, controller=args.controller, gains=args.gains,
                            prefix=args.prefix, period=args.period, vehicle=vehicle(args),
                            estimator=args.estimator, sensors=args.sensors)
    print("\n".join(summary.lines()))
    return 0
