"""A sweep from a TOML file (``hssv sweep CONFIG.toml``; examples in sweeps/).

Tables and keys (every key's type and range checked against :data:`SWEEP` with the schema
layer, hssv_casadi/schema.py, before any work; every unknown key is refused by name)::

    [sweep]        study = "roa" | "monte_carlo" | "custom"; t_final, dt, chunk_size,
                   threads (C threads a chunk), engine, settling, workers, x0 = [z, w, q, theta]
    [controller]   kind = one of CONTROLLER_KINDS: "ladrc" | "pp" (= "pole_placement") |
                   "pp-slow" | "lqr-rate" | "sat-lmi" | "paper-k" | "open-loop" (= "open_loop") |
                   "gain";
                   actuators = "limited" | "ideal" | "no_lag";
                   K = [[...], [...]] (2x4 or 2x6; kind = "gain", or to replace a kind's K);
                   gain_file = "K.json" (a JSON list or an object with key K, relative to the
                   TOML file; the same role as K; with kind = "gain" the file is the whole
                   law: its delta_ff, x_ref and recorded servo limits are flown too);
                   kind = "ladrc" only: preset = "depth" | "paper" | "paper-model-b",
                   b, omega_c, omega_o (each overrides the preset; also written
                   ladrc.preset, ladrc.b, ... or as a [controller.ladrc] table);
                   kind = "mpc" | "mpc-cascade" only: a [controller.mpc] table of horizon,
                   period [s], solver (the options of `hssv simulate --mpc-*`); every
                   sample is flown by the MPC predicting with the base Params
                   (docs/batch.md "MPC sweeps")
    [base]         "group.field" = value: fixed changes to the default Params (SI); the servo
                   limits also as "actuators.delta_max_deg" and "actuators.rate_max_deg_s"
                   (degrees, as the scenario TOML's [actuators] and `hssv simulate
                   --delta-max-deg/--rate-max-deg-s`); sampled limits in [samples.parameters]
                   are SI ("actuators.rate_max" [rad/s])
    [samples]      kind = "grid" | "random" | "lhs"; n, seed (random, lhs)
    [profile]      speed, sigma, depth: "T:V,T:V,..." or [[t, v], ...] (docs/envelope.md);
                   every sample flies it with its controller unchanged; schedule = "none" |
                   "grid" (as `hssv simulate --schedule`: the kind, one of pp, lqr-rate,
                   ladrc, sat-lmi with its default settings, designed at the profile's first
                   point or scheduled on the (V, sigma) grid, docs/envelope.md §2)
    [samples.parameters]
                   "name" = {low, high, n} (grid), {values = [...]} (grid),
                            {low, high} or {rel = 0.1} (random, lhs: value * (1 +- rel))
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from ..control import controllers
from ..base import schema, validation
from ..base.errors import ParameterError
from ..control.gain_files import limits_actuators, read_gain_file
from ..model.params import ACTUATOR_MODES, Actuators, Params
from ..model.profiles import Profile
from ..runtime.batch import ENGINES
from ..control.scheduling import SCHEDULES
from ..control.estimation.output_feedback import compiled, output_feedback
from ..model.sensors import SENSORS_TABLE, noise_seed_of, parse_sensors_table
from .editing import with_fields
from .names import check_name, relative_range
from .mpc_chunks import MPC_KINDS, mpc_options
from .samplers import Grid, LatinHypercube, RandomUniform
from .sweep import Sweep

_KEYS = {
    "": {"sweep", "controller", "base", "samples", "profile"},
    "sweep": {"study", "t_final", "dt", "chunk_size", "threads", "engine", "settling",
              "workers", "x0"},
    "controller": {"kind", "K", "gain_file", "actuators", "preset", "b", "omega_c", "omega_o",
                   "ladrc", "mpc"},
    "controller.ladrc": {"preset", "b", "omega_c", "omega_o"},
    "samples": {"kind", "n", "seed", "parameters"},
}
STUDIES = ("roa", "monte_carlo", "custom")


def _table(parent: dict, key: str, where: str) -> dict:
    """``parent[key]`` (default empty) if it is a table; a ParameterError naming it if the
    file gives a scalar or a list where a table belongs."""
    t = parent.get(key, {})
    if not isinstance(t, dict):
        raise ParameterError(where, t, "a table ([...] or {...}), not a "
                                       f"{type(t).__name__}")
    return t


def _check_keys(table: dict, where: str) -> None:
    allowed = _KEYS[where]
    for k in table:
        if k not in allowed:
            raise ParameterError(f"[{where}] key {k!r}" if where else f"table [{k}]", k,
                                 f"one of {sorted(allowed)}")


#: The [base] keys of the servos (SI, as Params has them) ...
SERVO_BASE_KEYS = ("actuators.delta_max", "actuators.rate_max", "actuators.omega")
#: ... and the same in the units of `hssv simulate --delta-max-deg/--rate-max-deg-s` and of
#: the scenario TOML's [actuators]: alias -> (key, to SI)
SERVO_ALIASES = {"actuators.delta_max_deg": ("actuators.delta_max", math.radians),
                 "actuators.rate_max_deg_s": ("actuators.rate_max", math.radians)}


def _servo_aliases(base: dict) -> dict:
    """[base] with the degree aliases of the servo limits in SI (one of the two per key)."""
    out = dict(base)
    for alias, (key, to_si) in SERVO_ALIASES.items():
        if alias in out:
            if key in out:
                raise ParameterError(f"[base] key {alias!r}", out[alias],
                                     f"given once (also {key!r} = {out[key]!r})")
            v = out.pop(alias)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0:
                raise ParameterError(f"[base] key {alias!r}", v, "a number > 0")
            out[key] = to_si(v)
    return out


def _apply_base(params: Params, base: dict) -> Params:
    for name, v in base.items():
        if name != "actuators.mode":
            check_name(name, "[base] key")
        if name.startswith("x0."):
            raise ParameterError(f"[base] key {name!r}", v, "a Params field; set x0 in [sweep]")
        if name.startswith("ladrc."):
            # the controller sets the whole LADRC after [base]: a base value would be lost
            raise ParameterError(f"[base] key {name!r}", v, "LADRC settings in [controller] "
                                 "(kind = \"ladrc\" with preset, b, omega_c, omega_o): they "
                                 "shape the design")
    return with_fields(params, base)


def _read_gain_file(path: Path, vehicle):
    """The gain file (:func:`hssv_casadi.control.gain_files.read_gain_file`: a JSON list, or
    what ``hssv design --out`` writes); a gain designed at another operating point than the
    sweep's base vehicle is used as it is, with the GainOperatingPointWarning of gains."""
    try:
        return read_gain_file(path, vehicle)
    except ParameterError as exc:
        raise ParameterError("[controller] gain_file", str(path),
                             f"a valid gain file ({exc})") from None


def _ladrc_options(ctl: dict) -> dict:
    """preset, b, omega_c, omega_o of a kind = "ladrc" table (flat or under ``ladrc``)."""
    nested = ctl.get("ladrc", {})
    if not isinstance(nested, dict):
        raise ParameterError("[controller] ladrc", nested, "a table of preset, b, omega_c, "
                             "omega_o")
    _check_keys(nested, "controller.ladrc")
    opts = {}
    for key in ("preset", "b", "omega_c", "omega_o"):
        if key in ctl and key in nested:
            raise ParameterError(f"[controller] {key}", ctl[key], f"given once (also "
                                 f"ladrc.{key} = {nested[key]!r})")
        if key in ctl or key in nested:
            opts[key] = ctl.get(key, nested.get(key))
    for key in ("b", "omega_c", "omega_o"):
        v = opts.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ParameterError(f"[controller] {key}", v, "a number")
    return opts


def _named(name: str):
    def build(params: Params, ctl: dict, K) -> Params:
        c = controllers.by_name(name, params.vehicle)
        return c.params(params) if K is None else dataclasses.replace(c.params(params), K=K)
    return build


def _ladrc(params: Params, ctl: dict, K) -> Params:
    return controllers.ladrc(params.vehicle, K=K, **_ladrc_options(ctl)).params(params)


def _gain(params: Params, ctl: dict, K) -> Params:
    if K is None:
        raise ParameterError("[controller] K", None, "a 2x4 or 2x6 gain (K or gain_file) "
                             "with kind = 'gain'")
    return dataclasses.replace(params, K=K)


#: The controllers a sweep TOML names: kind -> builder(params with [base] applied, the
#: [controller] table, K from K/gain_file or None) -> Params with the controller's K and
#: LADRC, designed at the base vehicle (the operating point of the sweep).
#: The extension point for another controller: add its kind here, and its own keys to
#: _KEYS["controller"]. The MPC kinds keep the base Params (the MPC replaces K and LADRC
#: in its own loop); load_config gives the Sweep their MpcOptions (studies/mpc_sweeps.py).
CONTROLLER_KINDS = {
    "ladrc": _ladrc,
    "pp": _named("pp"), "pole_placement": _named("pp"),
    "pp-slow": _named("pp-slow"),
    "lqr-rate": _named("lqr-rate"),
    "paper-k": _named("paper-k"),
    "sat-lmi": _named("sat-lmi"),
    "open-loop": _named("open-loop"), "open_loop": _named("open-loop"),
    "gain": _gain,
    "mpc": lambda params, ctl, K: params,
    "mpc-cascade": lambda params, ctl, K: params,
}
_LADRC_KEYS = ("preset", "b", "omega_c", "omega_o", "ladrc")


def _controller(params: Params, ctl: dict, folder: Path, servo_keys: bool = False) -> Params:
    """The base Params with the [controller]'s K and LADRC (every key checked first);
    ``servo_keys``: [base] sets the servos (then a gain file's recorded limits do not)."""
    kind = ctl.get("kind", "pp")
    if kind not in CONTROLLER_KINDS:
        raise ParameterError("[controller] kind", kind, f"one of {tuple(CONTROLLER_KINDS)}")
    if kind != "ladrc":
        for key in _LADRC_KEYS:
            if key in ctl:
                raise ParameterError(f"[controller] {key}", ctl[key],
                                     "kind = 'ladrc' (the LADRC settings belong to it)")
    if kind not in MPC_KINDS and "mpc" in ctl:
        raise ParameterError("[controller] mpc", ctl["mpc"],
                             "kind = 'mpc' or 'mpc-cascade' (the MPC settings belong to them)")
    if kind in MPC_KINDS:
        for key in ("K", "gain_file"):
            if key in ctl:
                raise ParameterError(f"[controller] {key}", ctl[key], f"no {key} with kind = "
                                     f"{kind!r} (the MPC is the controller)")
    if "K" in ctl and "gain_file" in ctl:
        raise ParameterError("[controller] gain_file", ctl["gain_file"], "K or gain_file, "
                             "not both")
    K = gf = None
    if "gain_file" in ctl:
        gf = _read_gain_file(folder / str(ctl["gain_file"]), params.vehicle)
        K = gf.K
    elif "K" in ctl:
        K = ctl["K"]
    if K is not None and kind in ("open-loop", "open_loop", "paper-k"):
        raise ParameterError("[controller] K", "given", f"no K with kind = {kind!r} (it is "
                             "the kind's own); use kind = 'gain'")
    out = CONTROLLER_KINDS[kind](params, ctl, K)
    if gf is not None and kind == "gain":
        # a gain file is a complete law (docs/batch.md): its offsets about the trim and the
        # servos it was designed for, as `hssv simulate --gain-file` and `hssv roa --limits`
        # fly it; the [base] servo keys, when given, win over the file's limits
        law = {k: getattr(gf, k) for k in ("delta_ff", "x_ref") if getattr(gf, k) is not None}
        if gf.limits is not None and not servo_keys:
            law["actuators"] = limits_actuators(gf.limits, out.actuators)
        out = dataclasses.replace(out, **law)
    return out


def _sample_budget(spec: dict, kind: str, params: dict) -> None:
    """The table of samples the file asks for (n rows of one float a name) within the
    memory budget, refused before it is allocated (n = 10**12 raised a MemoryError from
    numpy, or ran on for ever)."""
    if kind == "grid":
        sizes = [len(r["values"]) if isinstance(r, dict) and isinstance(r.get("values"), list)
                 else r.get("n") if isinstance(r, dict) else None for r in params.values()]
        if not all(isinstance(n, int) and not isinstance(n, bool) for n in sizes):
            return                      # the sampler's own checks name what is missing
        n, name, shown = math.prod(sizes), "[samples.parameters] n", sizes
    else:
        n, name, shown = spec.get("n", 0), "[samples] n", spec.get("n", 0)
        if isinstance(n, bool) or not isinstance(n, int):
            return
    need, budget = n * 8 * len(params), validation.memory_budget()
    if need > budget:
        raise ParameterError(name, shown, f"fewer samples: their table alone needs "
                             f"{need / 2**30:.3g} GiB ({n} samples of {len(params)} names), "
                             f"beyond the memory budget of {budget / 2**30:.3g} GiB "
                             f"($HSSV_MEMORY_BUDGET)")


def _samples(spec: dict, base: Params):
    _check_keys(spec, "samples")
    kind = spec.get("kind", "grid")
    params = spec.get("parameters")
    if not isinstance(params, dict) or not params:
        raise ParameterError("[samples.parameters]", params, "a table of at least one name")
    _sample_budget(spec, kind, params)
    if kind == "grid":
        axes = {}
        for name, r in params.items():
            check_name(name, "[samples.parameters] name")
            r = _table(params, name, f"[samples.parameters] {name!r}")
            extra = set(r) - {"low", "high", "n", "values"}
            if extra:
                raise ParameterError(f"[samples.parameters] {name!r} key {sorted(extra)[0]!r}",
                                     r, "keys low, high, n or values")
            if "values" in r:
                axes[name] = r["values"]
            else:
                axes[name] = Grid.linspace(name, r.get("low"), r.get("high"), r.get("n"))[1]
        return Grid(axes)
    if kind in ("random", "lhs"):
        ranges = {}
        for name, r in params.items():
            check_name(name, "[samples.parameters] name")
            r = _table(params, name, f"[samples.parameters] {name!r}")
            extra = set(r) - {"low", "high", "rel"}
            if extra:
                raise ParameterError(f"[samples.parameters] {name!r} key {sorted(extra)[0]!r}",
                                     r, "keys low, high or rel")
            if "rel" in r:
                if name.startswith("x0."):
                    raise ParameterError(f"{name!r} rel", r["rel"], "low and high for x0")
                rel = validation.real(f"[samples.parameters] {name!r} rel", r["rel"])
                if not 0.0 < rel < 1.0:
                    raise ParameterError(f"[samples.parameters] {name!r} rel", r["rel"],
                                         "a fraction in (0, 1)")
                ranges[name] = relative_range(base, name, rel)
            else:
                ranges[name] = (r.get("low"), r.get("high"))
        cls = LatinHypercube if kind == "lhs" else RandomUniform
        return cls(ranges, n=spec.get("n", 0), seed=spec.get("seed", 0))
    raise ParameterError("[samples] kind", kind, "one of ('grid', 'random', 'lhs')")


_R = schema.Real()
_LADRC_TABLE = {"preset": schema.Text(controllers.LADRC_PRESETS), "b": _R, "omega_c": _R,
                "omega_o": _R}
#: One name of [samples.parameters]: a grid axis {low, high, n} or {values = [...]}, or a
#: random/lhs range {low, high} or {rel = r}; the keys of two forms are not mixed.
RANGE = schema.Table({"low": _R, "high": _R, "n": schema.Integer(1),
                      "values": schema.ListOf(_R, 1, 1_000_000),
                      "rel": schema.Real(0.0, 1.0, lo_open=True, hi_open=True)},
                     exclusive=((("values",), ("low", "high", "n", "rel")),
                                (("rel",), ("low", "high", "n"))),
                     what="a table {low, high, n}, {values = [...]} or {rel = r}")
#: The schema of a sweep TOML: every key, its type and range; unknown keys refused.
SWEEP = schema.Table({
    "sweep": schema.Table({
        "study": schema.Text(STUDIES), "t_final": schema.POSITIVE, "dt": schema.POSITIVE,
        "chunk_size": schema.Integer(1), "threads": schema.Integer(1),
        "engine": schema.Text(ENGINES), "settling": schema.Flag(),
        "workers": schema.Integer(1), "x0": schema.Array(((4,),))}),
    "controller": schema.Table({
        "kind": schema.Text(tuple(CONTROLLER_KINDS)),
        "K": schema.Array(((2, 4), (2, 6))), "gain_file": schema.Text(max_chars=4096),
        "actuators": schema.Text(ACTUATOR_MODES), **_LADRC_TABLE,
        "ladrc": schema.Table(_LADRC_TABLE),
        # [controller.mpc]: the types here, the ranges and the unknown keys by mpc_options
        "mpc": schema.Table({"horizon": schema.Integer(), "period": schema.POSITIVE,
                             "solver": schema.Text()}, other=schema.Unread())},
        exclusive=((("K",), ("gain_file",)),)),
    "base": schema.Table({}, other=schema.OneOf((_R, schema.Text(), schema.Flag()),
                                                "a number, a string or true/false")),
    "samples": schema.Table({"kind": schema.Text(("grid", "random", "lhs")),
                             "n": schema.Integer(1), "seed": schema.Integer(0),
                             "parameters": schema.Table({}, other=RANGE)}),
    "profile": schema.Table({"speed": schema.KNOTS, "sigma": schema.KNOTS,
                             "depth": schema.KNOTS, "schedule": schema.Text(SCHEDULES)}),
    "sensors": SENSORS_TABLE,
}, what="a TOML document")


#: [controller] kind -> the scheduled design it names (scheduling.DESIGNS).
SCHEDULED_KINDS = {"pp": "pp", "pole_placement": "pp", "lqr-rate": "lqr-rate",
                   "ladrc": "ladrc", "sat-lmi": "sat-lmi"}


def _schedule(value, kind: str, ctl: dict) -> tuple[str, str]:
    """(schedule, design) of ``[profile] schedule``: "none" or "grid" (as ``hssv simulate
    --schedule``), for a [controller] kind that is a scheduled design, with its default
    settings (the schedule redesigns it at every grid node)."""
    if value not in SCHEDULES:
        raise ParameterError("[profile] schedule", value, f"one of {SCHEDULES}")
    if kind not in SCHEDULED_KINDS:
        raise ParameterError("[controller] kind", kind, f"one of {tuple(SCHEDULED_KINDS)} "
                             f"with a [profile] schedule (the scheduled designs)")
    for key in ("K", "gain_file", *_LADRC_KEYS):
        if key in ctl:
            raise ParameterError(f"[controller] {key}", ctl[key], "not given with a [profile] "
                                 "schedule (the scheduled designs are the defaults)")
    return value, SCHEDULED_KINDS[kind]


def load_config(path: str | Path, controller: str | None = None,
                sensors: dict | None = None) -> tuple[str, Sweep, int]:
    """(study, Sweep, workers) from a TOML file; every key checked before any work.
    ``controller``: a kind of :data:`CONTROLLER_KINDS` replacing the file's ``[controller]
    kind`` (``hssv sweep --controller``; the table's other keys still apply, and are refused
    where that kind has no use for them). ``sensors``: a ``[sensors]`` table replacing the
    file's (``hssv sweep --sensors``)."""
    path = Path(path)
    cfg = schema.load_toml(path, "sweep config (TOML)")
    schema.check(SWEEP, cfg, path)            # every key's type and range, before any work
    if sensors is not None:
        schema.check(SENSORS_TABLE, sensors, "--sensors", "sensors")
        cfg = {**cfg, "sensors": sensors}
    with schema.in_file(path):
        return _load(cfg, path, controller)


def _load(cfg: dict, path: Path, controller: str | None) -> tuple[str, Sweep, int]:
    sw = _table(cfg, "sweep", "[sweep]")
    ctl = _table(cfg, "controller", "[controller]")
    base = _table(cfg, "base", "[base]")
    samples_spec = _table(cfg, "samples", "[samples]")
    # the [sweep] values, checked here so that a refusal names the key of the file
    for k in ("t_final", "dt"):
        if k in sw:
            validation.positive(f"[sweep] {k}", sw[k])
    for k in ("chunk_size", "threads"):
        if k in sw:
            validation.integer(f"[sweep] {k}", sw[k], lo=1)
    if "settling" in sw:
        validation.flag("[sweep] settling", sw["settling"])
    if "x0" in sw:
        validation.real_array("[sweep] x0", sw["x0"], ((4,),), "[z, w, q, theta]")
    if controller is not None:
        ctl = {**ctl, "kind": controller}
    study = sw.get("study", "custom")
    if study not in STUDIES:
        raise ParameterError("[sweep] study", study, f"one of {STUDIES}")
    mode = ctl.get("actuators", "limited")
    if mode not in ACTUATOR_MODES:
        raise ParameterError("[controller] actuators", mode, f"one of {ACTUATOR_MODES}")
    base = _servo_aliases(base)
    params = _apply_base(Params(actuators=Actuators(mode=mode)), base)
    params = _controller(params, ctl, path.parent,
                         servo_keys=any(k in base for k in SERVO_BASE_KEYS))
    samples = _samples(samples_spec, params)
    kw = {k: sw[k] for k in ("t_final", "dt", "chunk_size", "threads", "engine", "settling",
                             "x0") if k in sw}
    kind = ctl.get("kind", "pp")
    if kind in MPC_KINDS:
        kw["mpc"] = mpc_options(kind, ctl.get("mpc", {}))
    if "profile" in cfg:
        prof = _table(cfg, "profile", "[profile]")
        prof = dict(prof)
        if "schedule" in prof:
            kw["schedule"], kw["design"] = _schedule(prof.pop("schedule"), kind, ctl)
        kw["profile"] = Profile.from_dict(prof, "[profile]")
    if "sensors" in cfg:   # the base's law on the steady-state Kalman filter `hssv simulate
        # --sensors` flies (control/estimation's kf, compiled: docs/estimation.md)
        if params.ladrc.enabled or kind in MPC_KINDS:
            raise ParameterError("[sensors]", cfg["sensors"].get("channels"), "a "
                                 "state-feedback [controller] kind (the LADRC's and the MPC's "
                                 "sampled forms are the estimators')")
        suite = parse_sensors_table(cfg["sensors"], str(path))
        kw["sensors"] = suite
        kw["controller"] = compiled(output_feedback(
            controllers.Controller.of_params(params, kind), suite, "kf", params))
        kw["noise_seed"] = noise_seed_of(cfg["sensors"], str(path))
    workers = sw.get("workers", 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("[sweep] workers", workers, "an integer >= 1")
    return study, Sweep(base=params, samples=samples, **kw), workers
