"""``hssv simulate``, ``hssv linearize`` and ``hssv reproduce``."""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

from ..control import controllers
from ..control.controllers import CONTROLLERS, DEFAULT_LADRC_PRESET, LADRC_PRESETS
from ..base.errors import ParameterError
from ..base.files import jsonable
from ..control.gain_files import operating_point, read_gain_file
from ..jobs.linearize_job import linearize_at
from ..jobs.simulate_job import simulate_scenario
from ..model.params import ACTUATOR_MODES, Disturbance, Params, Reference
from ..scenarios.scenario_files import load_scenario
from ..scenarios.paper_runs import Scenario
from . import mpc_options as mpc_cli
from .common import (actuators, add_sensor_arguments, check_trim, note_ignored,
                     read_gain_with_source, redesign_note, sensors_spec, servo_args,
                     servo_given, servos, vehicle, vehicle_args)
from .commands import help_of

#: The options --scenario replaces with the scenario file's (each named in a note when given).
SCENARIO_IGNORES = ("speed", "sigma", "convention", "controller", "ladrc_preset", "b",
                    "omega_c", "omega_o", "ref_step", "ref_sin", "gain", "gain_file", "z0",
                    "x0", "disturbance", "t_final", "dt")
#: The default controller of ``hssv simulate``: the recommended design (see its --help).
DEFAULT_CONTROLLER = "ladrc"


def _law_offsets(args) -> dict:
    """delta_ff and x_ref from --gain-file when it has them (`hssv design --saturation`
    writes the law about the trim), else {} (zero: the paper's law)."""
    if not args.gain_file:
        return {}
    gf = read_gain_file(args.gain_file)          # the one reader of gain files
    return {k: getattr(gf, k) for k in ("delta_ff", "x_ref") if getattr(gf, k) is not None}


def _simulate_scenario(args):
    """(Scenario, controller label) from --scenario FILE or the command-line options."""
    if args.scenario:
        sc = load_scenario(args.scenario)
        note_ignored(args, SCENARIO_IGNORES + mpc_cli.MPC_DESTS,
                     f"--scenario {args.scenario} sets the vehicle, controller, start and "
                     f"horizon")
        if args.actuators is not None or servo_given(args):
            # the servo options apply over the file's [actuators] (its limits kept otherwise)
            sc = dataclasses.replace(sc, params=dataclasses.replace(
                sc.params, actuators=actuators(args, args.actuators, sc.params.actuators)))
        return sc, sc.name, {"source": "scenario file", "path": str(args.scenario),
                             "description": sc.description}
    v = vehicle(args)
    if args.controller in mpc_cli.MPC_CONTROLLERS and (args.gain or args.gain_file):
        # the MPC's loop has no gain of the user's (K = 0, or the lqr-rate inner loop of the
        # cascade): a gain given would be dropped, yet recorded as the run's gain
        raise ParameterError("--gain-file" if args.gain_file else "--gain",
                             args.gain_file or args.gain,
                             f"no gain with --controller {args.controller} (its loop has "
                             f"none of the user's: {mpc_cli.GAIN_NOTE})")
    K, gain_info = read_gain_with_source(args, v)
    if args.controller is None:  # a gain of one's own is state feedback unless asked otherwise
        args.controller = "pp" if K is not None else DEFAULT_CONTROLLER
    if args.controller not in mpc_cli.MPC_CONTROLLERS:
        note_ignored(args, mpc_cli.MPC_DESTS, f"the --mpc-* options set the MPC, and "
                     f"--controller {args.controller} is not one")
    opts = {}
    if args.controller == "ladrc":
        opts = {"preset": args.ladrc_preset, "b": args.b, "omega_c": args.omega_c,
                "omega_o": args.omega_o, "K": K}
    elif any(v is not None for v in (args.b, args.omega_c, args.omega_o)) \
            or args.ladrc_preset != controllers.DEFAULT_LADRC_PRESET:
        raise ParameterError("--controller", args.controller,
                             "ladrc when --b, --omega-c, --omega-o or --ladrc-preset is given")
    if args.x0 is not None:
        note_ignored(args, ("z0",), "--x0 gives the whole initial state")
    if args.controller != "ladrc":
        note_ignored(args, ("ref_step", "ref_sin"), f"the reference drives the LADRC only, "
                     f"and --controller {args.controller} has none")
    # the MPC's loop replaces K and the LADRC (hssv_casadi.control.mpc.mpc_loop): the scenario is open loop
    ctrl = controllers.by_name("open-loop" if args.controller in mpc_cli.MPC_CONTROLLERS
                               else args.controller, v, **opts)
    gain = ctrl.K if K is None else K
    if K is None and args.controller not in ("paper-k", "open-loop", *mpc_cli.MPC_CONTROLLERS):
        redesign_note(args, "K and the LADRC's b" if args.controller == "ladrc" else "K")
    x0 = args.x0 if args.x0 is not None else [args.z0, 0.0, 0.0, 0.0]
    dist = Disturbance(amplitude=args.disturbance[0], start=args.disturbance[1],
                       width=args.disturbance[2]) if args.disturbance else Disturbance()
    ref = Reference(step=args.ref_step[0], step_time=args.ref_step[1]) if args.ref_step \
        else Reference()
    if args.ref_sin:
        ref = dataclasses.replace(ref, sin_amp=args.ref_sin[0], sin_omega=args.ref_sin[1])
    params = Params(vehicle=v, actuators=servos(args, args.actuators or "limited"),
                    K=gain, ladrc=ctrl.ladrc, disturbance=dist, reference=ref,
                    anti_windup=ctrl.anti_windup,
                    **{"delta_ff": ctrl.delta_ff, "x_ref": ctrl.x_ref, **_law_offsets(args)})
    if args.speed_profile or args.sigma_profile or args.depth_profile:
        if K is not None or opts.get("b") is not None or opts.get("omega_c") is not None \
                or opts.get("omega_o") is not None \
                or args.ladrc_preset != controllers.DEFAULT_LADRC_PRESET:
            raise ParameterError("--speed-profile", args.speed_profile,
                                 "no --gain, --gain-file, --b, --omega-c, --omega-o or "
                                 "--ladrc-preset with a profile (the scheduled designs are the "
                                 "defaults)")
        # the profile is applied by jobs.simulate_scenario (profile_spec)
        sc = Scenario(name=args.controller, params=params, x0=tuple(x0), t_final=args.t_final,
                      dt=args.dt, description=ctrl.description)
        return sc, args.controller, {"source": "controller", "name": ctrl.name,
                                     "description": ctrl.description}
    if args.schedule != "none":
        raise ParameterError("--schedule", args.schedule, "'none' without a profile")
    if args.controller in mpc_cli.MPC_CONTROLLERS:
        # the run's provenance names the MPC, not the open loop it is flown over
        description = mpc_cli.DESCRIPTIONS[args.controller]
        gain_info = {"source": "controller", "name": args.controller,
                     "designed_at": operating_point(v), "description": description}
    elif gain_info is None:
        designed = None if args.controller in ("paper-k", "open-loop") else operating_point(v)
        gain_info = {"source": "controller", "name": ctrl.name, "designed_at": designed,
                     "description": ctrl.description}
        description = ctrl.description
    else:
        description = (f"{ctrl.description}, K replaced: {gain_info['description']}"
                       if args.controller == "ladrc" else gain_info["description"])
    return Scenario(name=args.controller, params=params, x0=tuple(x0), t_final=args.t_final,
                    dt=args.dt, description=description), args.controller, gain_info


def cmd_simulate(args) -> int:
    """``hssv simulate``: fly a scenario and print its summary; ``--out`` writes the run folder.

    The scenario comes from a file or from the options.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv simulate``.

    Returns
    -------
    int
        0, or 3 when the run diverged.
    """
    sc, label, gain_info = _simulate_scenario(args)
    check_trim(sc.params)
    mpc = sc.mpc if args.scenario else (
        mpc_cli.options(args) if args.controller in mpc_cli.MPC_CONTROLLERS else None)
    run = simulate_scenario(sc, label, gain_info, mpc=mpc, record_every=args.record_every,
                            out=args.out, cavity_memory=args.cavity_memory,
                            locate_switches=args.locate_switches,
                            profile_spec=None if not (args.speed_profile or args.sigma_profile
                                                      or args.depth_profile) else
                            {"speed": args.speed_profile, "sigma": args.sigma_profile,
                             "depth": args.depth_profile, "schedule": args.schedule},
                            sensors_spec=sensors_spec(args), estimator=args.estimator)
    if args.json:
        print(json.dumps(jsonable(run.summary), indent=2))
    else:
        print(run.text)
    if run.written:
        print(f"wrote {args.out}: {', '.join(run.written)}",
              file=sys.stderr if args.json else sys.stdout)
    if run.diverged:
        print(f"hssv: {run.diverged}", file=sys.stderr)
        return 3
    return 0


def cmd_linearize(args) -> int:
    """``hssv linearize``: the plant's A and B at the level trim, and the trim deflections.

    Printed as text (deflections in degrees) or JSON.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv linearize``.

    Returns
    -------
    int
        0.
    """
    params = Params(vehicle=vehicle(args))
    check_trim(params)
    lin = linearize_at(params, args.order)
    out = lin.data
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        np.set_printoptions(precision=6, suppress=True)
        print(f"states {lin.states}, inputs {lin.inputs}\nA =\n{lin.A}\nB =\n{lin.B}")
        print(f"trim: delta_c = {out['trim']['delta_c_deg']:.4f} deg, "
              f"delta_f = {out['trim']['delta_f_deg']:.4f} deg")
    return 0


def register(sub) -> None:
    """Add ``simulate`` and ``linearize``."""
    s = sub.add_parser("simulate", help=help_of("simulate"))
    vehicle_args(s)
    s.add_argument("--scenario", metavar="FILE",
                   help="a scenario TOML file (scenarios/*.toml); other options except "
                        "--actuators, the servo options, --out, --json, --record-every are "
                        "then ignored (a note names those given)")
    s.add_argument("--controller", choices=CONTROLLERS + mpc_cli.MPC_CONTROLLERS,
                   default=None,
                   help="(default: ladrc; with --gain or --gain-file: pp, state feedback with "
                        "that gain) ladrc: the recommended design: the depth LADRC "
                        "(--ladrc-preset depth) over a rate-penalised LQR, which stays within "
                        "the 20 deg / 600 deg/s servo limits; pp: robust placement of the "
                        "paper's poles, which with --actuators limited diverges at 0.29 s "
                        "(the paper's point: its rate demand is twice the servo's); pp-slow: "
                        "slower poles; lqr-rate: LQR with a rate penalty; paper-k: the "
                        "paper's printed K (Eq. 32, does not place its poles); open-loop: no "
                        "feedback. K (and b) are designed at --speed/--sigma; " + mpc_cli.HELP)
    mpc_cli.add_arguments(s)
    s.add_argument("--ladrc-preset", choices=LADRC_PRESETS, default=DEFAULT_LADRC_PRESET,
                   help="depth: this project's anti-saturation design (default); paper: "
                        "the paper's wiring with b = 10; paper-model-b: with the model's b")
    s.add_argument("--b", type=float, help="LADRC gain b (overrides the preset)")
    s.add_argument("--omega-c", type=float, help="LADRC controller bandwidth [rad/s]")
    s.add_argument("--omega-o", type=float, help="LESO bandwidth [rad/s]")
    s.add_argument("--ref-step", type=float, nargs=2, metavar=("AMP", "TIME"),
                   help="LADRC reference step [units of Y] at TIME [s]")
    s.add_argument("--ref-sin", type=float, nargs=2, metavar=("AMP", "OMEGA"),
                   help="LADRC reference sinusoid [units of Y], [rad/s]")
    s.add_argument("--gain", help="K as JSON, 2x4 or 2x6 (replaces the controller's K)")
    s.add_argument("--gain-file", help="JSON file with K (a list, or an object with key K)")
    s.add_argument("--actuators", choices=ACTUATOR_MODES, default=None,
                   help="servo model (default limited, or the scenario file's)")
    servo_args(s)
    s.add_argument("--z0", type=float, default=0.05, help="initial depth offset [m]")
    s.add_argument("--x0", type=float, nargs=4, metavar=("Z", "W", "Q", "THETA"),
                   help="initial plant state [m, m/s, rad/s, rad] (replaces --z0)")
    s.add_argument("--disturbance", type=float, nargs=3, metavar=("AMP", "START", "WIDTH"),
                   help="pulse on w' [m/s^2], start [s], width [s]")
    s.add_argument("--cavity-memory", action="store_true",
                   help="the immersion from the cavity laid down one delay L/V earlier "
                        "(docs/envelope.md §5)")
    s.add_argument("--locate-switches", action="store_true",
                   help="split RK4 steps at the right-hand side's corners and jumps (keeps "
                        "order 4; docs/envelope.md §4)")
    s.add_argument("--speed-profile", metavar="T:V,...",
                   help="speed profile: knots time [s]:V [m/s], linear between, held outside "
                        "(docs/envelope.md)")
    s.add_argument("--sigma-profile", metavar="T:S,...", help="cavitation-number profile")
    s.add_argument("--depth-profile", metavar="T:Z,...",
                   help="depth set point profile [m] of the state feedback (not the LADRC)")
    s.add_argument("--schedule", choices=("none", "grid"), default="none",
                   help="with a profile: none = the controller designed at the profile's first "
                        "point, flown unchanged; grid = designed on a (V, sigma) grid and "
                        "interpolated along the profile (both with the trim feed-forward)")
    add_sensor_arguments(s)
    s.add_argument("--estimator", choices=("kf", "tvkf", "ekf", "leso"), default=None,
                   help="with --sensors: the design's sampled output feedback of "
                        "docs/estimation.md: kf (steady-state Kalman filter, the compiled "
                        "loop), tvkf / ekf (time-varying / extended Kalman filter) and leso "
                        "(the LADRC's discretised LESO) in the Python-hosted sampled loop")
    s.add_argument("--t-final", type=float, default=2.0, help="simulated horizon [s]")
    s.add_argument("--dt", type=float, default=1e-4, help="fixed RK4 step [s]")
    s.add_argument("--record-every", type=int, default=None, metavar="K",
                   help="record every K-th RK4 step (metrics, trajectory.npz and .csv). "
                        "Default: every step for the metrics and the npz, trajectory.csv "
                        "every 1 ms")
    s.add_argument("--out", help="folder for trajectory.npz/.csv, simulation.png, summary.json")
    s.add_argument("--json", action="store_true", help="print the summary as JSON (default: a "
                   "few lines for people; the JSON is summary.json with --out)")
    s.set_defaults(func=cmd_simulate)

    lin = sub.add_parser("linearize", help=help_of("linearize"))
    vehicle_args(lin)
    lin.add_argument("--order", choices=("paper", "benchmark"), default="paper",
                     help="paper: [z, w, q, theta]/[delta_c, delta_f]; benchmark: "
                          "[z, theta, w, q]/[delta_f, delta_c]")
    lin.add_argument("--json", action="store_true", help="print A, B, eigenvalues and trim "
                                                          "as JSON")
    lin.set_defaults(func=cmd_linearize)
