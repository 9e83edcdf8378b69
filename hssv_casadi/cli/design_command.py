"""``hssv design``: state-feedback gains by (robust) pole placement at an operating point.

Examples (shell)::

    hssv design --poles -5 -15 -58 -178 --json
    hssv design --poles -5 -15 -58 -178 --out K.json && hssv simulate --gain-file K.json
    hssv design --poles -5 -15 " -20+10j" " -20-10j"      # complex poles: quote with a space
    hssv design --robustness --samples 2000                # +-10 % parameter study
    hssv design --sweep                                    # V = 50..100 m/s, four sigmas
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from ..analysis.design.placement import PLACEMENT_METHODS
from ..analysis.saturation.saturation_lmi import OBJECTIVES, PLANING_MODES, display_intercepts
from ..base.files import jsonable
from ..jobs.design_job import CERTIFICATES, design_gain, saturation_design
from ..base.paper import PAPER_POLES
from ..model.params import Params
from .common import (SERVO_DESTS, actuators, check_trim, nonnegative_int, note_ignored,
                     positive_int, servo_args, vehicle, vehicle_args)
from .commands import help_of


def _pole(text: str) -> complex:
    try:
        return complex(text.strip().replace("i", "j"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"pole {text!r}: expected a real or complex number "
                                         "such as -5 or ' -2+3j'") from None


def register(subparsers) -> None:
    """Add the ``design`` subcommand."""
    d = subparsers.add_parser("design", help=help_of("design"))
    d.add_argument("--poles", type=_pole, nargs="+", default=list(PAPER_POLES),
                   help="closed-loop poles [1/s] (default: the paper's -5 -15 -58 -178); "
                        "complex ones quoted with a leading space: ' -2+3j'")
    vehicle_args(d)
    d.add_argument("--method", choices=PLACEMENT_METHODS, default="robust",
                   help="which gain is written as K (all are computed and compared)")
    d.add_argument("--starts", type=positive_int, default=8, help="random starts of the robust search")
    d.add_argument("--seed", type=nonnegative_int, default=0, help="seed of the random starts")
    d.add_argument("--robustness", action="store_true",
                   help="also sample the physical parameters within +-REL (seeded)")
    d.add_argument("--samples", type=positive_int, default=1000, help="samples for --robustness")
    d.add_argument("--rel", type=float, default=0.1, help="half-width for --robustness")
    d.add_argument("--sweep", action="store_true",
                   help="also design on the grid V = 50..100 m/s x sigma = 0.022..0.034")
    d.add_argument("--json", action="store_true", help="print the result as JSON")
    d.add_argument("--out", help="write the JSON (with key K) to this file, for "
                                 "`hssv simulate --gain-file`")
    _register_saturation(d)
    d.set_defaults(func=cmd_design)


def _print_text(out: dict) -> None:
    K = np.asarray(out["K"])
    print(f"operating point: V = {out['vehicle']['V']} m/s, sigma = {out['vehicle']['sigma']},"
          f" {out['vehicle']['convention']}; trim delta_c = {out['trim']['delta_c_deg']:.4f} "
          f"deg, delta_f = {out['trim']['delta_f_deg']:.4f} deg")
    print(f"K ({out['method']}; rows [delta_c, delta_f], columns [z, w, q, theta], "
          "delta = +K x):")
    for row in K:
        print("  " + "  ".join(f"{v:12.6g}" for v in row))
    poles = ", ".join(f"{complex(re, im):.6g}" for re, im in out["achieved_poles"])
    print(f"robust design: kappa_F = {out['kappa_F']:.6g} (unit columns "
          f"{out['kappa_F_unit']:.6g}), poles {poles}, pole error "
          f"{out['pole_error_rel']:.2g}, {out['iterations']} BFGS iterations "
          f"(start {out['start']}), accepted: {out['accepted']}")
    print("baselines (kappa_F min over column scaling / unit columns):")
    for name, b in out["baselines"].items():
        if b["K"] is None:
            print(f"  {name:14s} {b['note']}")
        else:
            print(f"  {name:14s} {b['kappa_F']:.6g} / {b['kappa_F_unit']:.6g}")
    if "robustness" in out:
        for name, s in out["robustness"].items():
            print(f"robustness {name}: {s['fraction_stable'] * 100:.1f} % of {s['n_valid']} "
                  f"samples stable (+-{s['rel'] * 100:g} % on {', '.join(s['parameters'])}); "
                  f"max eigenvalue shift {s['max_shift']:.4g} 1/s; Bauer-Fike kappa_2 = "
                  f"{s['kappa_2']:.4g}, holds in {s['bauer_fike_holds'] * 100:.0f} %")
    if "sweep" in out:
        print("sweep: V [m/s], sigma, kappa_F robust / YT, trim c/f [deg], stability radius")
        for r in out["sweep"]["rows"]:
            print(f"  {r['V']:6.1f} {r['sigma']:.3f}  {r['kappa_F']:8.4f} / "
                  f"{r['kappa_F_yt']:8.4f}  {r['trim_delta_c_deg']:7.3f} "
                  f"{r['trim_delta_f_deg']:7.3f}  {r['stability_radius']:.4f}")


def cmd_design(args) -> int:
    """``hssv design``: the pole-placement gain, printed and written to ``--out``.

    Optionally with its robustness study and a (V, sigma) sweep; ``--saturation`` goes to
    :func:`cmd_design_saturation`.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv design``.

    Returns
    -------
    int
        0, or 4 when a robust design was not accepted.
    """
    if args.saturation:
        return cmd_design_saturation(args)
    check_trim(Params(vehicle=vehicle(args)))
    if not args.robustness:
        note_ignored(args, ("samples", "rel"), "they set the --robustness study, not asked for")
    note_ignored(args, SERVO_DESTS, "pole placement has no servo limits (--saturation does)")
    out = design_gain(vehicle(args), args.poles, method=args.method, starts=args.starts,
                      seed=args.seed, robustness=args.robustness, rel=args.rel,
                      samples=args.samples, sweep=args.sweep, out_path=args.out)
    if args.out:
        print(f"wrote {args.out}: K ({args.method}) and the design, for `hssv simulate "
              f"--gain-file {args.out}`", file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(jsonable(out), indent=2))
    else:
        _print_text(out)
    if args.method == "robust" and not out["accepted"]:
        print(f"hssv: robust design not accepted: {out['reason']}", file=sys.stderr)
        return 4
    return 0


# --- hssv design --saturation: a state feedback maximising the certified region with the
# servo limits (docs/saturation.md §3) ------------------------------------------------------
def _register_saturation(d) -> None:
    servo_args(d)
    g = d.add_argument_group("with the servo limits (--saturation, docs/saturation.md)")
    g.add_argument("--saturation", action="store_true",
                   help="synthesise K on [x; delta] maximising the certified region with the "
                        "angle and rate limits, about the level trim")
    g.add_argument("--decay", type=float, default=2.0,
                   help="decay-rate floor alpha [1/s]")
    g.add_argument("--region-decay", type=float, default=None,
                   help="decay rate required on the whole region (default: --decay, the strict "
                        "reading; smaller: the linear part keeps --decay)")
    g.add_argument("--objective", choices=OBJECTIVES, default="box",
                   help="box (the box z 3 m, w 1.5 m/s, theta 5 deg, scaled), axes (each of "
                        "those half-widths), or logdet (volume)")
    g.add_argument("--planing", choices=PLANING_MODES, default="slab",
                   help="planing: the ellipsoid kept below the contact onset (slab), or the "
                        "planing force as a sector on --y-max")
    g.add_argument("--y-max", type=float, default=None,
                   help="interval abs(w - w_eq) of the planing sector [m/s]")
    g.add_argument("--certificate", choices=CERTIFICATES, default="ellipsoid",
                   help="ellipsoid (one quadratic Lyapunov function), hull (the convex hull of "
                        "three ellipsoids stretched along z, w, theta; docs/saturation.md §7) or "
                        "sos (a quartic form by sum of squares along z, w, theta, for the box "
                        "law; about a minute; §8)")
    g.add_argument("--check-samples", type=int, default=100,
                   help="simulated starts inside and on 0.99 x the boundary (0: none)")
    g.add_argument("--tradeoff", action="store_true",
                   help="also the certified region against alpha (one synthesis each)")


def cmd_design_saturation(args) -> int:
    """``hssv design --saturation``: an LMI-synthesised law for the loop with both servo limits.

    Prints its gain, its certified region and (optionally) its simulation check.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv design --saturation``.

    Returns
    -------
    int
        0, or 3 when certified starts did not converge in the simulation check.
    """
    out = saturation_design(vehicle(args), decay=args.decay, region_decay=args.region_decay,
                            objective=args.objective, planing=args.planing, y_max=args.y_max,
                            check_samples=args.check_samples, with_tradeoff=args.tradeoff,
                            out_path=args.out, certificate=args.certificate,
                            actuators=actuators(args))
    if args.json:
        print(json.dumps(jsonable(out), indent=2))
    else:
        ic = display_intercepts(out["certificate"]["intercepts"])
        print(f"K (rows [delta_c, delta_f], columns [z, w, q, theta, delta_c, delta_f]; "
              f"delta_cmd = delta_ff + K (x - x_ref)), alpha >= {args.decay:g} 1/s:")
        for row in out["K"]:
            print("  " + "  ".join(f"{v:12.6g}" for v in row))
        print(f"certified intercepts: z {ic['z']:.4g} m, w {ic['w']:.4g} m/s, theta "
              f"{ic['theta_deg']:.4g} deg (targets 3 m, 1.5 m/s, 5 deg); LMI "
              f"{out['certificate']['solver']} {out['certificate']['status']} in "
              f"{out['certificate']['solve_time_s']:.3f} s")
        if "simulation_check" in out:
            c = out["simulation_check"]
            print(f"simulation check: {c['inside']['converged']}/{c['n_inside']} inside, "
                  f"{c['boundary']['converged']}/{c['n_boundary']} on 0.99 x the boundary "
                  f"converged")
    if "simulation_check" in out and not out["simulation_check"]["all_converged"]:
        print("hssv: certificate bug: certified starts did not converge", file=sys.stderr)
        return 3
    return 0


__all__ = ["register", "cmd_design", "cmd_design_saturation"]
