"""The console command ``hssv`` (also ``python -m hssv_casadi``)."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from . import layout
from .errors import LibraryError, ParameterError, SimulationDiverged
from .io import _jsonable, atomic_write_csv, atomic_write_json, atomic_write_npz
from .params import ACTUATOR_MODES, CONVENTIONS, Actuators, Disturbance, Params, Vehicle


def _vehicle_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--speed", type=float, default=Vehicle().V, help="V [m/s]")
    ap.add_argument("--sigma", type=float, default=Vehicle().sigma, help="cavitation number")
    ap.add_argument("--convention", choices=tuple(CONVENTIONS), default="consistent")


def _vehicle(args) -> Vehicle:
    return Vehicle(V=args.speed, sigma=args.sigma, convention=args.convention)


def _gain(args, vehicle: Vehicle) -> np.ndarray:
    if args.gain_file:
        data = json.loads(Path(args.gain_file).read_text())
        return np.asarray(data["K"] if isinstance(data, dict) else data, dtype=float)
    if args.gain:
        return np.asarray(json.loads(args.gain), dtype=float)
    if args.controller == "open-loop":
        return np.zeros((2, 4))
    from .scenarios import pole_placement_gain

    return pole_placement_gain(vehicle)


def cmd_simulate(args) -> int:
    from .plots import overview_figure, save
    from .runtime import load_compiled

    vehicle = _vehicle(args)
    x0 = args.x0 if args.x0 is not None else [args.z0, 0.0, 0.0, 0.0]
    dist = Disturbance(amplitude=args.disturbance[0], start=args.disturbance[1],
                       width=args.disturbance[2]) if args.disturbance else Disturbance()
    params = Params(vehicle=vehicle, actuators=Actuators(mode=args.actuators),
                    K=_gain(args, vehicle), disturbance=dist)
    model = load_compiled()
    diverged = None
    try:
        res = model.simulate(params, x0=x0, t_final=args.t_final, dt=args.dt,
                             record_every=args.record_every)
    except SimulationDiverged as exc:
        diverged, res = exc, exc.partial
    summary = dict(res.summary) if res is not None else {}
    summary["diverged_at_s"] = diverged.time_s if diverged else None
    summary["controller"] = args.controller
    summary["K"] = params.gain.tolist()
    summary["vehicle"] = {"V": vehicle.V, "sigma": vehicle.sigma, "convention": vehicle.convention}
    if args.out:
        out = Path(args.out)
        if res is not None:
            cols = [res.time] + [res.states[:, i] for i in range(res.states.shape[1])] \
                + [res.signals[:, i] for i in range(res.signals.shape[1])]
            header = ["t"] + list(res.state_names) + list(layout.SIGNALS)
            atomic_write_npz(out / "trajectory.npz", time=res.time, states=res.states,
                             signals=res.signals, state_names=np.array(res.state_names),
                             signal_names=np.array(layout.SIGNALS))
            atomic_write_csv(out / "trajectory.csv", header, cols)
            save(overview_figure(res, f"HSSV, {args.controller}, {args.actuators} actuators"),
                 out / "simulation.png")
        atomic_write_json(out / "summary.json", summary)
    if args.json:
        print(json.dumps(_jsonable(summary), indent=2))
    elif not args.out:
        print(json.dumps(_jsonable(summary), indent=2))
    if diverged:
        print(f"hssv: {diverged}", file=sys.stderr)
        return 3
    return 0


def cmd_linearize(args) -> int:
    from .analysis.linearize import level_trim, plant_jacobians

    params = Params(vehicle=_vehicle(args))
    A, B = plant_jacobians(params)
    trim = level_trim(params)
    states, inputs = layout.PLANT_STATES, layout.INPUTS
    if args.order == "benchmark":
        A, B = layout.to_benchmark_order(A, B)
        states, inputs = layout.BENCHMARK_STATES, layout.BENCHMARK_INPUTS
    out = {
        "A": A.tolist(), "B": B.tolist(), "states": list(states), "inputs": list(inputs),
        "eigenvalues": {"real": np.linalg.eigvals(A).real.tolist(),
                        "imag": np.linalg.eigvals(A).imag.tolist()},
        "trim": {"delta_c_rad": trim["delta_c"], "delta_f_rad": trim["delta_f"],
                 "delta_c_deg": math.degrees(trim["delta_c"]),
                 "delta_f_deg": math.degrees(trim["delta_f"]),
                 "within_limits": trim["within_limits"]},
        "operating_point": {"V": args.speed, "sigma": args.sigma, "convention": args.convention,
                            "x": [0.0] * 4, "planing": False},
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        np.set_printoptions(precision=6, suppress=True)
        print(f"states {states}, inputs {inputs}\nA =\n{A}\nB =\n{B}")
        print(f"trim: delta_c = {out['trim']['delta_c_deg']:.4f} deg, "
              f"delta_f = {out['trim']['delta_f_deg']:.4f} deg")
    return 0


def cmd_reproduce(args) -> int:
    from .reproduce import reproduce

    path = reproduce(args.out)
    print(f"wrote {path}")
    return 0


#: Modules that add a subcommand: each defines ``register(subparsers)``, which adds its parser
#: and sets ``func`` (one module per subcommand family keeps this file small).
COMMAND_MODULES: tuple[str, ...] = ("hssv_casadi.cli_sweep",)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hssv", description="HSSV models, controllers and the "
                                 "simulations of Bai & Song 2022, compiled with CasADi.")
    sub = ap.add_subparsers(dest="command", required=True)

    s = sub.add_parser("simulate", help="simulate the closed loop; write trajectory, figure, "
                                        "summary")
    _vehicle_args(s)
    s.add_argument("--controller", choices=("pp", "open-loop"), default="pp",
                   help="pp: YT placement of the paper's poles (default)")
    s.add_argument("--gain", help="K as JSON, 2x4 or 2x6 (overrides --controller)")
    s.add_argument("--gain-file", help="JSON file with K (a list, or an object with key K)")
    s.add_argument("--actuators", choices=ACTUATOR_MODES, default="limited")
    s.add_argument("--z0", type=float, default=0.05, help="initial depth offset [m]")
    s.add_argument("--x0", type=float, nargs=4, metavar=("Z", "W", "Q", "THETA"))
    s.add_argument("--disturbance", type=float, nargs=3, metavar=("AMP", "START", "WIDTH"),
                   help="pulse on w' [m/s^2], start [s], width [s]")
    s.add_argument("--t-final", type=float, default=2.0, help="[s]")
    s.add_argument("--dt", type=float, default=1e-4, help="RK4 step [s]")
    s.add_argument("--record-every", type=int, default=1)
    s.add_argument("--out", help="folder for trajectory.npz/.csv, simulation.png, summary.json")
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.set_defaults(func=cmd_simulate)

    lin = sub.add_parser("linearize", help="A, B and level-flight trim at an operating point")
    _vehicle_args(lin)
    lin.add_argument("--order", choices=("paper", "benchmark"), default="paper",
                     help="paper: [z, w, q, theta]/[delta_c, delta_f]; benchmark: "
                          "[z, theta, w, q]/[delta_f, delta_c]")
    lin.add_argument("--json", action="store_true")
    lin.set_defaults(func=cmd_linearize)

    r = sub.add_parser("reproduce", help="the paper's scenarios: figures, tables, report")
    r.add_argument("--out", default="results")
    r.set_defaults(func=cmd_reproduce)

    import importlib

    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, LibraryError) as exc:
        print(f"hssv: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
