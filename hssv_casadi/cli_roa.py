"""``hssv roa``: circle criterion, Riccati ROA estimate and its check by simulation."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def cmd_roa(args) -> int:
    if args.limits:
        return cmd_roa_limits(args)
    if args.controller or args.objective or args.planing:
        from .errors import ParameterError

        raise ParameterError("--controller/--objective/--planing", "given",
                             "only with --limits (the servo-limit certificates)")
    if args.t_final is None:
        args.t_final = 4.0
    from .io import _jsonable, atomic_write_json, atomic_write_text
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
        from .batch import load_batch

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
        print(json.dumps(_jsonable(out), indent=2))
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
    r.add_argument("--t-final", type=float, default=None,
                   help="simulated horizon [s] (default 4; 10 with --limits)")
    r.add_argument("--out", help="folder for fig06/fig07 PNGs, roa.md, roa_summary.json")
    r.add_argument("--json", action="store_true", help="print the numbers as JSON")
    _register_limits(r)
    r.set_defaults(func=cmd_roa)


# --- hssv roa --limits: certified regions with the servo limits (docs/saturation.md) ------
def _register_limits(r) -> None:
    from .analysis.saturation import OBJECTIVES, PLANING_MODES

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
                   help="decay rate certified on the region [1/s] (default 0)")


def cmd_roa_limits(args) -> int:
    import dataclasses
    import time

    from . import saturation_checks as sc
    from .errors import ParameterError
    from .io import _jsonable, atomic_write_json, atomic_write_text
    from .params import Vehicle

    if args.gain is not None:
        raise ParameterError("--gain", args.gain, "--gain-file with --limits")
    if args.samples < 0 or args.grid < 0:
        raise ParameterError("--samples/--grid", (args.samples, args.grid), "integers >= 0")
    vehicle = Vehicle(V=args.speed, sigma=args.sigma, convention=args.convention)
    t_final = sc.T_FINAL if args.t_final is None else float(args.t_final)
    if not t_final > 0:
        raise ParameterError("--t-final", args.t_final, "a horizon > 0 [s]")
    if args.gain_file and args.controller:
        raise ParameterError("--controller", args.controller, "not with --gain-file")
    if args.gain_file:
        loops = [(args.gain_file, sc.gain_file_loop(args.gain_file, vehicle))]
    elif args.controller:
        if args.controller not in sc.SHIPPED:
            raise ParameterError("--controller", args.controller, f"one of {sc.SHIPPED}")
        loops = sc.shipped_loops(vehicle, (args.controller,))
    else:
        loops = sc.shipped_loops(vehicle)
    model = None
    if args.samples > 0 or args.grid > 0:
        from .batch import load_batch

        model = load_batch()
    planing = args.planing or "both"
    t0 = time.perf_counter()
    studies = []
    for name, loop in loops:
        st = sc.design_study(name, loop, objective=args.objective or "logdet",
                             alpha=args.decay, sector=planing in ("sector", "both"),
                             n_samples=args.samples, grid=args.grid, seed=args.seed,
                             model=model, t_final=t_final, strict=False)
        if planing == "sector":
            st = dataclasses.replace(st, certificates={"sector": st.certificates["sector"]})
        studies.append(st)
    out = {"designs": [s.as_dict() for s in studies], "elapsed_s": time.perf_counter() - t0,
           "limits": {"delta_max_deg": float(np.degrees(loops[0][1].params.actuators.delta_max)),
                      "rate_max_deg_s": float(np.degrees(loops[0][1].params.actuators.rate_max))}}
    if args.out:
        from .saturation_report import markdown, write_figures

        d = Path(args.out)
        figs = write_figures(studies, d)
        atomic_write_json(d / "roa_limits.json", out)
        atomic_write_text(d / "roa_limits.md", markdown(studies, figs))
        print(f"wrote {d / 'roa_limits.md'}, {d / 'roa_limits.json'} and {len(figs)} figures",
              file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(_jsonable(out), indent=2))
    elif not args.out:
        from .saturation_report import text_table

        print(text_table(studies))
    bad = [s.name for s in studies for c in s.checks.values() if not c.passed]
    if bad:
        print(f"hssv: certificate bug: certified starts did not converge for {bad}",
              file=sys.stderr)
        return 3
    return 0
