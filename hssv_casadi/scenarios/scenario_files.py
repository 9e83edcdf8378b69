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

Every key is checked against :data:`SCENARIO` (hssv_casadi/schema.py) before any work
starts: a key not listed, a value of the wrong type (``t_final = true``, ``x0 = "0"``), out
of range (``delta_max_deg = 0``) raises :class:`~hssv_casadi.base.errors.FileFormatError` (a
ParameterError) naming the file, the key, the value and what is allowed.
"""

from __future__ import annotations

import math
from pathlib import Path

from ..control import controllers
from ..base import schema
from ..base.files import repository_root
from ..model.params import (ACTUATOR_MODES, CONVENTIONS, Actuators, Disturbance, Params, Reference,
                            Vehicle)
from ..model.sensors import SENSORS_TABLE, noise_seed_of, parse_sensors_table
from .paper_runs import DT, T_FINAL, X0, Scenario
from ..control.scheduling import SCHEDULES, profile_run

_R = schema.Real()
#: The schema of a scenario file: every key, its type and range; unknown keys refused.
SCENARIO = schema.Table({
    "name": schema.Text(max_chars=200), "description": schema.Text(),
    "controller": schema.Text(controllers.CONTROLLERS),
    "x0": schema.Array(((4,),)),
    "t_final": schema.POSITIVE, "dt": schema.POSITIVE,
    "vehicle": schema.Table({"V": _R, "sigma": _R,
                             "convention": schema.Text(tuple(CONVENTIONS))}),
    "actuators": schema.Table({"mode": schema.Text(ACTUATOR_MODES), "omega": _R,
                               "delta_max_deg": schema.Real(0.0, 90.0, lo_open=True),
                               "rate_max_deg_s": schema.POSITIVE}),
    "ladrc": schema.Table({"preset": schema.Text(controllers.LADRC_PRESETS), "b": _R,
                           "omega_c": _R, "omega_o": _R}),
    "reference": schema.Table({k: _R for k in ("step", "step_time", "sin_amp", "sin_omega")}),
    "disturbance": schema.Table({k: _R for k in ("amplitude", "start", "width")}),
    "sensors": SENSORS_TABLE,
    "profile": schema.Table({"speed": schema.KNOTS, "sigma": schema.KNOTS, "depth": schema.KNOTS,
                             "schedule": schema.Text(SCHEDULES)}),
}, required=("name",), what="a TOML document")
TOP_KEYS = tuple(SCENARIO.fields)
TABLE_KEYS = {k: tuple(v.fields) for k, v in SCENARIO.fields.items()
              if isinstance(v, schema.Table)}


def parse_scenario(data: dict, source: str = "<scenario>") -> Scenario:
    """A :class:`~hssv_casadi.scenarios.paper_runs.Scenario` from a parsed TOML document: every key
    checked against :data:`SCENARIO` (exact types: ``t_final = true`` is not a horizon), then
    the constructors' checks, each refusal naming ``source`` and the key."""
    d = schema.check(SCENARIO, data, source)
    with schema.in_file(source):
        return _build(d, data, source)


def _build(d: dict, raw: dict, source: str) -> Scenario:
    vehicle = Vehicle(**d.get("vehicle", {}))
    act = dict(d.get("actuators", {}))
    if "delta_max_deg" in act:
        act["delta_max"] = math.radians(act.pop("delta_max_deg"))
    if "rate_max_deg_s" in act:
        act["rate_max"] = math.radians(act.pop("rate_max_deg_s"))
    actuators = Actuators(**act)
    ctrl_name = d.get("controller", "pp")
    lad_opts = dict(d.get("ladrc", {}))
    if lad_opts and ctrl_name != "ladrc":
        raise schema.refuse(source, "ladrc", lad_opts, "a [ladrc] table only with controller "
                                                       "= \"ladrc\"")
    ctrl = controllers.by_name(ctrl_name, vehicle, **lad_opts)
    reference = Reference(**d.get("reference", {}))
    disturbance = Disturbance(**d.get("disturbance", {}))
    params = Params(vehicle=vehicle, actuators=actuators, K=ctrl.K, ladrc=ctrl.ladrc,
                    reference=reference, disturbance=disturbance)
    x0 = tuple(float(v) for v in d.get("x0", X0))
    t_final, dt = d.get("t_final", T_FINAL), d.get("dt", DT)
    table = None
    if "profile" in d:
        prof = dict(raw["profile"])           # the knots as written (types checked above)
        schedule = prof.pop("schedule", "none")
        if lad_opts:
            raise schema.refuse(source, "ladrc", lad_opts, "no [ladrc] options with a "
                                "[profile] (the scheduled LADRC is the default design)")
        params, table, x0 = profile_run(ctrl_name, prof, params, schedule, x0)
    suite, seed = None, 0
    if "sensors" in d:
        suite = parse_sensors_table(raw["sensors"], source)
        seed = noise_seed_of(raw["sensors"], source)
    return Scenario(name=d["name"], params=params, x0=x0, t_final=t_final, dt=dt,
                    description=d.get("description", ctrl.description), profile=table,
                    sensors=suite, noise_seed=seed)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate one scenario file (UTF-8 TOML, size and depth bounded)."""
    path = Path(path)
    return parse_scenario(schema.load_toml(path, "scenario file (TOML)"), str(path))


def scenario_dir() -> Path:
    """The repository's ``scenarios/`` folder (next to the package)."""
    return repository_root() / "scenarios"
