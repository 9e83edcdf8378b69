"""A sweep from a TOML file (``hssv sweep CONFIG.toml``; examples in sweeps/).

Tables and keys (every unknown key is refused by name)::

    [sweep]        study = "roa" | "monte_carlo" | "custom"; t_final, dt, chunk_size,
                   threads (C threads a chunk), engine, settling, workers, x0 = [z, w, q, theta]
    [controller]   kind = "pole_placement" | "gain" | "open_loop"; K (for "gain");
                   actuators = "limited" | "ideal" | "no_lag"
    [base]         "group.field" = value: fixed changes to the default Params
    [samples]      kind = "grid" | "random" | "lhs"; n, seed (random, lhs)
    [samples.parameters]
                   "name" = {low, high, n} (grid), {values = [...]} (grid),
                            {low, high} or {rel = 0.1} (random, lhs: value * (1 +- rel))
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import numpy as np

from ..controllers import pole_placement_gain
from ..errors import ParameterError
from ..params import ACTUATOR_MODES, Actuators, Params
from .editing import with_fields
from .names import check_name, relative_range
from .samplers import Grid, LatinHypercube, RandomUniform
from .sweep import Sweep

_KEYS = {
    "": {"sweep", "controller", "base", "samples"},
    "sweep": {"study", "t_final", "dt", "chunk_size", "threads", "engine", "settling",
              "workers", "x0"},
    "controller": {"kind", "K", "actuators"},
    "samples": {"kind", "n", "seed", "parameters"},
}
STUDIES = ("roa", "monte_carlo", "custom")


def _check_keys(table: dict, where: str) -> None:
    allowed = _KEYS[where]
    for k in table:
        if k not in allowed:
            raise ParameterError(f"[{where}] key {k!r}" if where else f"table [{k}]", k,
                                 f"one of {sorted(allowed)}")


def _apply_base(params: Params, base: dict) -> Params:
    for name, v in base.items():
        if name != "actuators.mode":
            check_name(name, "[base] key")
        if name.startswith("x0."):
            raise ParameterError(f"[base] key {name!r}", v, "a Params field; set x0 in [sweep]")
    return with_fields(params, base)


def _samples(spec: dict, base: Params):
    _check_keys(spec, "samples")
    kind = spec.get("kind", "grid")
    params = spec.get("parameters")
    if not isinstance(params, dict) or not params:
        raise ParameterError("[samples.parameters]", params, "a table of at least one name")
    if kind == "grid":
        axes = {}
        for name, r in params.items():
            check_name(name, "[samples.parameters] name")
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
            extra = set(r) - {"low", "high", "rel"}
            if extra:
                raise ParameterError(f"[samples.parameters] {name!r} key {sorted(extra)[0]!r}",
                                     r, "keys low, high or rel")
            if "rel" in r:
                if name.startswith("x0."):
                    raise ParameterError(f"{name!r} rel", r["rel"], "low and high for x0")
                rel = float(r["rel"])
                if not 0.0 < rel < 1.0:
                    raise ParameterError(f"[samples.parameters] {name!r} rel", r["rel"],
                                         "a fraction in (0, 1)")
                ranges[name] = relative_range(base, name, rel)
            else:
                ranges[name] = (r.get("low"), r.get("high"))
        cls = LatinHypercube if kind == "lhs" else RandomUniform
        return cls(ranges, n=spec.get("n", 0), seed=spec.get("seed", 0))
    raise ParameterError("[samples] kind", kind, "one of ('grid', 'random', 'lhs')")


def load_config(path: str | Path) -> tuple[str, Sweep, int]:
    """(study, Sweep, workers) from a TOML file; every key checked before any work."""
    path = Path(path)
    try:
        cfg = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError("CONFIG", str(path), f"a readable TOML file ({exc})") from None
    _check_keys(cfg, "")
    sw = cfg.get("sweep", {})
    _check_keys(sw, "sweep")
    ctl = cfg.get("controller", {})
    _check_keys(ctl, "controller")
    study = sw.get("study", "custom")
    if study not in STUDIES:
        raise ParameterError("[sweep] study", study, f"one of {STUDIES}")
    mode = ctl.get("actuators", "limited")
    if mode not in ACTUATOR_MODES:
        raise ParameterError("[controller] actuators", mode, f"one of {ACTUATOR_MODES}")
    params = _apply_base(Params(actuators=Actuators(mode=mode)), cfg.get("base", {}))
    kind = ctl.get("kind", "pole_placement")
    if kind == "pole_placement":
        K = pole_placement_gain(params.vehicle)
    elif kind == "gain":
        if "K" not in ctl:
            raise ParameterError("[controller] K", None, "a 2x4 or 2x6 gain with kind = 'gain'")
        K = ctl["K"]
    elif kind == "open_loop":
        K = np.zeros((2, 4))
    else:
        raise ParameterError("[controller] kind", kind,
                             "one of ('pole_placement', 'gain', 'open_loop')")
    params = dataclasses.replace(params, K=K)
    samples = _samples(cfg.get("samples", {}), params)
    kw = {k: sw[k] for k in ("t_final", "dt", "chunk_size", "threads", "engine", "settling",
                             "x0") if k in sw}
    workers = sw.get("workers", 1)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ParameterError("[sweep] workers", workers, "an integer >= 1")
    return study, Sweep(base=params, samples=samples, **kw), workers
