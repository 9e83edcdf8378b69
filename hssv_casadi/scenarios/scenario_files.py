"""Scenario files in TOML (``scenarios/*.toml``): one simulation each, unknown keys refused.

Format (every key optional except ``name``; angles in the file are in degrees, as labelled)::

    name = "fig13_ladrc"
    description = "..."
    controller = "ladrc"          # pp | pp-slow | lqr-rate | paper-k | ladrc | open-loop
    x0 = [0.05, 0.0, 0.0, 0.0]    # [z m, w m/s, q rad/s, theta rad]
    t_final = 2.0                 # [s]
    dt = 1e-4                     # [s]
    [vehicle]      V = 75.0, sigma = 0.03, convention = "consistent"
    [actuators]    mode = "limited", omega = 300.0, delta_max_deg = 20.0, rate_max_deg_s = 600.0
    [ladrc]        preset = "depth", b = ..., omega_c = ..., omega_o = ...
    [reference]    step, step_time, sin_amp, sin_omega
    [disturbance]  amplitude, start, width
    [profile]      speed = "0:50,5:100", sigma = ..., depth = ... (T:VALUE knots or [[t, v], ...]),
                   schedule = "none" | "grid" (docs/envelope.md); the controller (pp, lqr-rate or
                   ladrc) is designed at the profile's first point (none) or on a (V, sigma) grid
                   (grid), with its trim feed-forward, and the run starts at that trim

A key not listed raises :class:`~hssv_casadi.base.errors.ParameterError` naming the key and the
allowed keys, before any work starts.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from ..control import controllers
from ..base.errors import ParameterError
from ..base.files import repository_root
from ..model.params import Actuators, Disturbance, Params, Reference, Vehicle
from .paper_runs import DT, T_FINAL, X0, Scenario
from ..control.scheduling import profile_run

TOP_KEYS = ("name", "description", "controller", "x0", "t_final", "dt", "vehicle",
            "actuators", "ladrc", "reference", "disturbance", "profile")
TABLE_KEYS = {
    "vehicle": ("V", "sigma", "convention"),
    "actuators": ("mode", "omega", "delta_max_deg", "rate_max_deg_s"),
    "ladrc": ("preset", "b", "omega_c", "omega_o"),
    "reference": ("step", "step_time", "sin_amp", "sin_omega"),
    "disturbance": ("amplitude", "start", "width"),
    "profile": ("speed", "sigma", "depth", "schedule"),
}


def _check_keys(where: str, table: dict, allowed: tuple[str, ...]) -> None:
    if not isinstance(table, dict):
        raise ParameterError(where, table, f"a TOML table with keys {allowed}")
    for key in table:
        if key not in allowed:
            name = f"{where}.{key}" if where else key
            raise ParameterError(name, table[key], f"one of the keys {allowed}")


def parse_scenario(data: dict, source: str = "<scenario>") -> Scenario:
    """A :class:`~hssv_casadi.scenarios.paper_runs.Scenario` from a parsed TOML document."""
    _check_keys("", data, TOP_KEYS)
    for tab, allowed in TABLE_KEYS.items():
        if tab in data:
            _check_keys(tab, data[tab], allowed)
    if "name" not in data or not isinstance(data["name"], str):
        raise ParameterError("name", data.get("name"), f"a string (in {source})")
    vehicle = Vehicle(**data.get("vehicle", {}))
    act = dict(data.get("actuators", {}))
    if "delta_max_deg" in act:
        act["delta_max"] = math.radians(float(act.pop("delta_max_deg")))
    if "rate_max_deg_s" in act:
        act["rate_max"] = math.radians(float(act.pop("rate_max_deg_s")))
    actuators = Actuators(**act)
    ctrl_name = data.get("controller", "pp")
    lad_opts = dict(data.get("ladrc", {}))
    if lad_opts and ctrl_name != "ladrc":
        raise ParameterError("ladrc", lad_opts, "a [ladrc] table only with controller = "
                                                "\"ladrc\"")
    if "preset" in lad_opts:
        lad_opts["preset"] = str(lad_opts["preset"])
    ctrl = controllers.by_name(ctrl_name, vehicle, **lad_opts)
    params = Params(vehicle=vehicle, actuators=actuators, K=ctrl.K, ladrc=ctrl.ladrc,
                    reference=Reference(**data.get("reference", {})),
                    disturbance=Disturbance(**data.get("disturbance", {})))
    x0 = data.get("x0", list(X0))
    if not isinstance(x0, list) or len(x0) != 4:
        raise ParameterError("x0", x0, "a list of 4 numbers [z, w, q, theta]")
    t_final = float(data.get("t_final", T_FINAL))
    dt = float(data.get("dt", DT))
    for name, v in (("t_final", t_final), ("dt", dt)):
        if not v > 0:
            raise ParameterError(name, v, "a number > 0")
    x0 = tuple(float(v) for v in x0)
    table = None
    if "profile" in data:
        prof = dict(data["profile"])
        schedule = prof.pop("schedule", "none")
        if lad_opts:
            raise ParameterError("ladrc", lad_opts, "no [ladrc] options with a [profile] (the "
                                                    "scheduled LADRC is the default design)")
        params, table, x0 = profile_run(ctrl_name, prof, params, schedule, x0)
    return Scenario(name=data["name"], params=params, x0=x0, t_final=t_final, dt=dt,
                    description=str(data.get("description", ctrl.description)),
                    profile=table)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate one scenario file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError("scenario file", str(path), "an existing TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError("scenario file", str(path), f"valid TOML ({exc})") from None
    return parse_scenario(data, str(path))


def scenario_dir() -> Path:
    """The repository's ``scenarios/`` folder (next to the package)."""
    return repository_root() / "scenarios"
