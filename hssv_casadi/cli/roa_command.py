"""``hssv roa``: circle criterion, Riccati ROA estimate and its check by simulation."""

from __future__ import annotations

import json
import contextlib
import io
import sys

from ..analysis.saturation.saturation_lmi import OBJECTIVES, PLANING_MODES
from ..base.errors import ParameterError
from ..base.files import jsonable
from ..jobs.roa_job import roa_limits_study_and_write, roa_robust, roa_study_and_write
from ..model.params import Params
from .common import (check_trim, nonnegative_int, read_gain, redesign_note, servo_args, servos,
                     vehicle, vehicle_args)
from .commands import help_of


def cmd_roa(args) -> int:
    """``hssv roa``: the region of attraction of a gain, checked by simulation.

    The circle-criterion and Riccati estimates, written to ``--out`` or printed as JSON;
    ``--limits`` goes to :func:`cmd_roa_limits`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv roa``.

    Returns
    -------
    int
        0.

    Raises
    ------
    ParameterError
        An option of the servo-limit certificates given without ``--limits``.
    """
    if args.limits:
        return cmd_roa_limits(args)
    if args.controller or args.objective or args.planing or args.hull or args.sos \
            or args.sos_iterations is not None or args.robust or args.rel is not None \
            or args.box is not None:
        raise ParameterError("--controller/--objective/--planing/--hull/--sos/--sos-iterations"
                             "/--robust/--rel/--box",
                             "given",
                             "only with --limits (the servo-limit certificates)")
    if args.t_final is None:
        args.t_final = 4.0
    # with the vehicle: a gain file designed at another operating point is noted, as by
    # `hssv simulate`
    K = read_gain(args, vehicle(args))
    check_trim(Params(vehicle=vehicle(args)))
    if K is None:
        redesign_note(args, "the pole-placement K")
    run = roa_study_and_write(K, vehicle(args), y_max=args.y_max, samples=args.samples,
                              grid=args.grid, seed=args.seed, t_final=args.t_final,
                              out=args.out, actuators=servos(args))
    if args.out:
        print(f"wrote {run.markdown_path}, {run.summary_path} and {len(run.figures)} figures",
              file=sys.stderr if args.json else sys.stdout)
    if args.json or not args.out:
        print(json.dumps(jsonable(run.summary), indent=2))
    return 0


def register(subparsers) -> None:
    """Add ``hssv roa`` to the ``hssv`` command."""
    r = subparsers.add_parser("roa", help=help_of("roa"))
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
    r.add_argument("--t-final", type=float, default=None,
                   help="simulated horizon [s] (default 4; 10 with --limits)")
    servo_args(r)
    r.add_argument("--out", help="folder for fig06/fig07 PNGs, roa.md, roa_summary.json")
    r.add_argument("--json", action="store_true", help="print the numbers as JSON")
    _register_limits(r)
    r.set_defaults(func=cmd_roa)


# --- hssv roa --limits: certified regions with the servo limits (docs/saturation.md) ------
def _register_limits(r) -> None:
    g = r.add_argument_group("with the servo limits (--limits, docs/saturation.md)")
    g.add_argument("--limits", action="store_true",
                   help="certified regions with the 20 deg / 600 deg/s servo limits about the "
                        "level trim (LMI, generalized sector condition), checked by simulation")
    g.add_argument("--controller", help="a shipped design (pp, pp-slow, lqr-rate, ladrc; "
                                        "default: all four, or the --gain-file's law)")
    g.add_argument("--objective", choices=OBJECTIVES, default=None,
                   help="logdet (volume, default), axes or box (scale of z 3 m, w 1.5 m/s, "
                        "theta 5 deg)")
    g.add_argument("--planing", choices=PLANING_MODES + ("both",), default=None,
                   help="slab below the planing onset, the planing sector, or both (default)")
    g.add_argument("--decay", type=float, default=0.0,
                   help="decay rate certified on the region [1/s]")
    g.add_argument("--hull", action="store_true",
                   help="also the convex hull of three ellipsoids stretched along z, w, theta "
                        "(composite quadratic Lyapunov function; docs/saturation.md §7)")
    g.add_argument("--sos", action="store_true",
                   help="also a quartic region by sum of squares along z, w, theta (about a "
                        "minute a design; docs/saturation.md §8)")
    g.add_argument("--robust", action="store_true",
                   help="the region certified for every vehicle of a box of (m, L, n, V, "
                        "sigma, Cx0) at once, checked on the worst vehicles (docs/robust.md)")
    g.add_argument("--rel", type=float, default=None,
                   help="with --robust: the box +-REL about the vehicle (default 0.10)")
    g.add_argument("--box", default=None,
                   help="with --robust: a TOML box file (rel = ..., m = [low, high], ...)")
    g.add_argument("--robust-samples", type=nonnegative_int, default=4,
                   help="with --robust: starts on 0.99 x the boundary per worst vehicle "
                        "(0: no simulation check)")
    g.add_argument("--sos-iterations", type=nonnegative_int, default=None,
                   help="alternations of the sector auxiliaries after the first quartic "
                        "certificate (default 3; 0 is about four times faster)")


def cmd_roa_limits(args) -> int:
    """``hssv roa --limits``: certified regions of the loop with both servo limits.

    The LMI, hull and SOS certificates, each checked by simulation.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv roa --limits``.

    Returns
    -------
    int
        0, or 3 when certified starts did not converge.

    Raises
    ------
    ParameterError
        ``--gain`` given (only ``--gain-file`` with ``--limits``), or negative counts.
    """
    if args.gain is not None:
        raise ParameterError("--gain", args.gain, "--gain-file with --limits")
    if args.robust:
        return cmd_roa_robust(args)
    if args.rel is not None or args.box is not None:
        raise ParameterError("--rel/--box", "given", "only with --robust")
    if args.samples < 0 or args.grid < 0:
        raise ParameterError("--samples/--grid", (args.samples, args.grid), "integers >= 0")
    notes = io.StringIO()   # said once the study ran: a refused command prints one line
    with contextlib.redirect_stderr(notes):
        if args.gain_file:   # the operating-point note of `hssv simulate` (the job reads the law)
            read_gain(args, vehicle(args))
        flown = servos(args)   # the gain file's limits unless the servo options say others
    run = roa_limits_study_and_write(
        vehicle(args), gain_file=args.gain_file, controller=args.controller,
        objective=args.objective, decay=args.decay, planing=args.planing,
        samples=args.samples, grid=args.grid, seed=args.seed, t_final=args.t_final,
        out=args.out, hull=args.hull, sos=args.sos, sos_iterations=args.sos_iterations,
        actuators=flown)
    sys.stderr.write(notes.getvalue())
    studies, out = run.studies, run.data
    if args.out:
        print(f"wrote {run.markdown_path}, {run.summary_path} and {len(run.figures)} figures",
              file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(jsonable(out), indent=2))
    elif not args.out:
        print(run.text)
    bad = [s.name for s in studies for c in s.checks.values() if not c.passed]
    if bad:
        print(f"hssv: certificate bug: certified starts did not converge for {bad}",
              file=sys.stderr)
        return 3
    return 0


def cmd_roa_robust(args) -> int:
    """``hssv roa --limits --robust``: regions certified for every vehicle of a box.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options.

    Returns
    -------
    int
        0, or 3 when a start on 0.99 x a robust region's boundary did not converge.
    """
    if args.gain_file or args.hull or args.sos or args.planing not in (None, "slab"):
        raise ParameterError("--gain-file/--hull/--sos/--planing", "given",
                             "not with --robust (shipped designs, slab planing)")
    run = roa_robust(vehicle(args), controller=args.controller, rel=args.rel,
                     box_file=args.box, objective=args.objective, decay=args.decay,
                     samples=args.robust_samples, seed=args.seed)
    print(json.dumps(jsonable(run.data), indent=2) if args.json else run.text)
    if not run.passed:
        print("hssv: certificate bug: robust-certified starts did not converge",
              file=sys.stderr)
        return 3
    return 0
