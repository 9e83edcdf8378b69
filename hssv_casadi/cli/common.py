"""What several commands share: the operating-point options, reading a gain, and the notes
and warnings a command prints on stderr (``hssv: note: ...``, ``hssv: warning: ...``)."""

from __future__ import annotations

import argparse
import math
import sys
import warnings

import numpy as np

from ..base.schema import parse_json
from ..analysis.linear.trim import trim
from ..base.errors import ParameterError
from ..control.gain_files import GAIN_FORM, parse_gain, read_gain_file
from ..model.params import CONVENTIONS, Params, Vehicle


def vehicle_args(ap: argparse.ArgumentParser) -> None:
    """--speed, --sigma, --convention."""
    ap.add_argument("--speed", type=float, default=Vehicle().V,
                    help="forward speed V [m/s] of the operating point")
    ap.add_argument("--sigma", type=float, default=Vehicle().sigma,
                    help="cavitation number sigma [-] of the operating point")
    ap.add_argument("--convention", choices=tuple(CONVENTIONS), default="consistent",
                    help="sign convention of the rigid-body equations: consistent (s = +1, "
                         "physically consistent) or published (s = -1, as usually quoted); "
                         "docs/model.md section 3")


def vehicle(args) -> Vehicle:
    """The Vehicle of --speed, --sigma, --convention."""
    return Vehicle(V=args.speed, sigma=args.sigma, convention=args.convention)


def _gain_json(option: str, shown: str, text: str) -> np.ndarray:
    """K of --gain's JSON text, read as a gain file is (gains.parse_gain)."""
    return parse_gain(parse_json(text, option, f"gain ({GAIN_FORM})"), option).K


def nonnegative_int(text: str) -> int:
    """argparse type: an integer >= 0 (a seed)."""
    v = int(text)
    if v < 0:
        raise ValueError(text)
    return v


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1 (workers, samples, starts, record interval)."""
    v = int(text)
    if v < 1:
        raise ValueError(text)
    return v


def read_gain_with_source(args, v: Vehicle | None = None):
    """(K, how it was made) from --gain-file / --gain, else (None, None): the controller's
    own. With ``v``, a gain file designed at another operating point is used with a note."""
    if args.gain_file:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            gf = read_gain_file(args.gain_file, v)
        for w in caught:
            print(f"hssv: note: {w.message}", file=sys.stderr)
        return gf.K, {**gf.as_dict(), "description": gf.describe()}
    if args.gain:
        return _gain_json("--gain", args.gain, args.gain), {
            "source": "command line (--gain)", "designed_at": None,
            "description": "gain given with --gain"}
    return None, None


def read_gain(args, v: Vehicle | None = None):
    """K from --gain-file / --gain, else None (the controller's own)."""
    return read_gain_with_source(args, v)[0]


def given(args, *dests: str) -> list[str]:
    """The options among ``dests`` given with a value other than their default, as
    ``--option`` names (the defaults: recorded by :func:`hssv_casadi.cli.build_parser`)."""
    defaults = getattr(args, "option_defaults", {})
    return ["--" + d.replace("_", "-") for d in dests
            if d in defaults and getattr(args, d) != defaults[d]]


def note_ignored(args, dests, why: str) -> None:
    """A note naming the options of ``dests`` given although ``why`` makes them unused."""
    names = given(args, *dests)
    if names:
        note(f"{why}: ignoring {', '.join(names)}")


def note(text: str) -> None:
    """One line on stderr: something the user may not expect but nothing wrong."""
    print(f"hssv: note: {text}", file=sys.stderr)


def warn(text: str) -> None:
    """One line on stderr: a result that may not mean what the user thinks."""
    print(f"hssv: warning: {text}", file=sys.stderr)


def redesign_note(args, what: str = "K") -> None:
    """Say that a controller is designed at --speed/--sigma when they are not the defaults."""
    v0 = Vehicle()
    if args.speed != v0.V or args.sigma != v0.sigma:
        note(f"{what} designed at this operating point (V = {args.speed:g} m/s, sigma = "
             f"{args.sigma:g}), not at the nominal V = {v0.V:g} m/s, sigma = {v0.sigma:g}")


def trim_warning(params: Params) -> str | None:
    """The warning text when the level-flight trim needs more fin or cavitator angle than
    the servo limit (a loop at such a point cannot hold level flight with limited servos)."""
    t = trim(params)
    if t.within_limits:
        return None
    lim = math.degrees(params.actuators.delta_max)

    def deg(u: float) -> str:  # enough digits to differ from the limit
        d = 1
        while d < 6 and f"{abs(math.degrees(u)):.{d}f}" == f"{lim:.{d}f}":
            d += 1
        return f"{math.degrees(u):.{d}f}"

    parts = [f"{name} = {deg(u)} deg" for name, u in
             (("delta_c", t.delta_c), ("delta_f", t.delta_f))
             if abs(u) > params.actuators.delta_max]
    v = params.vehicle
    mode = params.actuators.mode
    tail = ("the limited servos cannot hold level flight here" if mode == "limited" else
            f"with {mode} servos the run is not clipped, but a real servo would be")
    return (f"level-flight trim at V = {v.V:g} m/s, sigma = {v.sigma:g} needs "
            f"{' and '.join(parts)}, beyond the {lim:g} deg servo limit: {tail}")


def check_trim(params: Params) -> None:
    """Print :func:`trim_warning` if there is one (an operating point without a trim within
    the limits, or none at all, is the user's call: a warning, not an error)."""
    try:
        text = trim_warning(params)
    except ParameterError as exc:  # no trim at all: the run still shows what happens
        text = f"no level-flight trim at this operating point ({exc})"
    if text:
        warn(text)


def add_sensor_arguments(parser) -> None:
    """--sensors, --sample-rate, --noise-seed (``hssv simulate`` and ``hssv sweep``)."""
    parser.add_argument("--sensors", metavar="CH,CH,...",
                        help="fly the controller's state feedback sampled on a steady-state "
                             "Kalman filter of these channels (depth, pitch, q, accel, delta_c, "
                             "delta_f; default noise from named datasheets, docs/sensors.md)")
    parser.add_argument("--sample-rate", type=float, default=None, metavar="HZ",
                        help="controller and sensor rate with --sensors [Hz] (default 1000)")
    parser.add_argument("--noise-seed", type=int, default=None, metavar="N",
                        help="the sensor noise's seed with --sensors (default 0)")


def sensors_spec(args) -> dict | None:
    """The ``[sensors]`` table --sensors, --sample-rate and --noise-seed describe (checked by
    the job as a scenario file's), or None without --sensors."""
    if args.sensors is None:
        for opt, v in (("--sample-rate", args.sample_rate), ("--noise-seed", args.noise_seed)):
            if v is not None:
                raise ParameterError(opt, v, "given with --sensors")
        return None
    spec = {"channels": args.sensors}
    if args.sample_rate is not None:
        spec["rate_hz"] = args.sample_rate
    if args.noise_seed is not None:
        spec["noise_seed"] = args.noise_seed
    return spec
