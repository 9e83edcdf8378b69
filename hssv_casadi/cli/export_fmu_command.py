"""``hssv export-fmu --out DIR``: the plant and the closed loop as FMUs (docs/fmu.md)."""

from __future__ import annotations

from ..control import controllers
from ..control.controllers import CONTROLLERS
from ..base.errors import ParameterError
from ..control.gain_files import read_gain_file
from ..jobs.export_fmu_job import FMI_VERSIONS, KINDS, export_fmus
from ..model.params import ACTUATOR_MODES, Params
from ..scenarios.paper_runs import Scenario
from ..scenarios.scenario_files import load_scenario
from .commands import help_of
from .common import (note_ignored, read_gain_with_source, servo_args, servos, vehicle,
                     vehicle_args)

#: The options --scenario replaces with the scenario file's.
SCENARIO_IGNORES = ("speed", "sigma", "convention", "controller", "gain", "gain_file", "z0",
                    "dt",
                    "actuators", "t_final")
#: The closed loop exported when no --controller is given: the recommended design.
DEFAULT_CONTROLLER = "ladrc"


def register(subparsers) -> None:
    """Add ``hssv export-fmu`` to the ``hssv`` command."""
    p = subparsers.add_parser("export-fmu", help=help_of("export-fmu"))
    p.add_argument("--out", required=True, help="folder to write the .fmu files into")
    p.add_argument("--kind", choices=KINDS + ("all",), default="all",
                   help="which model: the plant (inputs the servo commands), the closed loop, "
                        "or both")
    p.add_argument("--fmi", choices=FMI_VERSIONS + ("all",), default="all",
                   help="FMI 2.0 co-simulation (RK4 at --dt inside), FMI 3.0 model exchange "
                        "(the importer integrates), or both")
    p.add_argument("--scenario", help="a scenario TOML: its parameters, x0, dt and horizon")
    p.add_argument("--controller", choices=[c for c in CONTROLLERS], default=None,
                   help=f"the closed loop's controller (default {DEFAULT_CONTROLLER}; with "
                        f"--gain-file: pp, the state feedback with that gain)")
    p.add_argument("--gain", help="K as JSON, 2x4 or 2x6, for the controller's")
    p.add_argument("--gain-file", help="a gain file (hssv design --out) for the controller's K")
    servo_args(p)
    p.add_argument("--actuators", choices=ACTUATOR_MODES, default="limited",
                   help="servo model: limited (angle and rate limits), ideal, no_lag (the "
                        "closed loop only)")
    p.add_argument("--z0", type=float, default=0.05, help="initial depth offset [m]")
    p.add_argument("--dt", type=float, default=1.0e-4,
                   help="the RK4 step inside fmi2DoStep [s]; a communication step is a whole "
                        "number of them")
    p.add_argument("--t-final", type=float, default=2.0,
                   help="the DefaultExperiment's stop time [s]")
    vehicle_args(p)
    p.set_defaults(func=cmd_export_fmu)


def _scenario(args) -> Scenario:
    """The scenario of --scenario FILE or of the options."""
    if args.scenario:
        note_ignored(args, SCENARIO_IGNORES, f"--scenario {args.scenario} sets the vehicle, "
                                             f"controller, start and step")
        return load_scenario(args.scenario)
    v = vehicle(args)
    K, _ = read_gain_with_source(args, v)
    name = args.controller or ("pp" if K is not None else DEFAULT_CONTROLLER)
    if name == "open-loop" and K is not None:
        raise ParameterError("--gain-file" if args.gain_file else "--gain",
                             args.gain_file or args.gain, "no gain with --controller open-loop")
    ctrl = controllers.by_name(name, v, **({"K": K} if name == "ladrc" else {}))
    law = {"delta_ff": ctrl.delta_ff, "x_ref": ctrl.x_ref}
    if args.gain_file:   # a law about the trim (hssv design --saturation) keeps its offsets
        gf = read_gain_file(args.gain_file)
        law.update({k: getattr(gf, k) for k in law if getattr(gf, k) is not None})
    params = Params(vehicle=v, actuators=servos(args, args.actuators),
                    K=ctrl.K if K is None else K, ladrc=ctrl.ladrc,
                    anti_windup=ctrl.anti_windup, **law)
    return Scenario(name=name, params=params, x0=(args.z0, 0.0, 0.0, 0.0),
                    t_final=args.t_final, dt=args.dt, description=ctrl.description)


def cmd_export_fmu(args) -> int:
    """``hssv export-fmu``: write the FMUs and name each.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options of ``hssv export-fmu``.

    Returns
    -------
    int
        0.
    """
    kinds = KINDS if args.kind == "all" else (args.kind,)
    versions = FMI_VERSIONS if args.fmi == "all" else (args.fmi,)
    run = export_fmus(args.out, _scenario(args), kinds, versions)
    for line in run.lines():
        print(line)
    return 0


__all__ = ["register", "cmd_export_fmu"]
