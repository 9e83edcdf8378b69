"""FMUs of the plant and of the closed loop (hssv export-fmu, docs/fmu.md).

FMI 2.0 co-simulation (:func:`write_fmu2`): the CasADi-generated C of the project's graphs
(:mod:`hssv_casadi.model.functions`: the closed loop's RK4 steps ``hssv_step_pd*``, the same
Functions ``make codegen`` writes, and the plant's ``hssv_fmu_plant_step``) inside the
hand-written FMI 2.0 wrapper ``codegen/flight/fmi2/hssv_fmi2.c``, whose ``fmi2DoStep`` flies
the project's fixed-step RK4 at the step ``dt`` from the grid time ``t0 + k dt`` as the
compiled simulator does; modelDescription.xml with units; the binary built with gcc for
linux64; the sources in ``sources/``; zipped.

FMI 3.0 model exchange (:func:`write_fmu3_plant`): the plant with its servo limits as a
CasADi :class:`casadi.DaeBuilder`, exported by ``DaeBuilder.export_fmu`` and built with gcc.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import casadi as ca
import numpy as np

from ..base import vectors as layout
from ..base.errors import FmuBuildError, ParameterError
from ..base.files import atomic_write_bytes, repository_root
from ..model import actuators, vehicle
from ..model.coefficients import derive, unpack
from ..model.functions import (DEFAULT_OPTIONS, PLANT_INPUTS, PLANT_SIGNALS, STEP_MODES, build,
                               fmu_plant_step)
from ..base.validation import MAX_MAGNITUDE, MIN_POSITIVE
from ..model.coefficients import PD_INDEX
from ..model.params import RAW_ENTRY_RULES, SIGMA_BELOW, Params
from ..runtime.checks import bound_vector, check_run

#: The FMU kinds: the plant with its servos, the closed loop with its controller.
KINDS = ("plant", "closed-loop")
#: The model identifiers (the binary's and the .fmu's names) of each kind.
MODEL_IDENTIFIERS = {"plant": "hssv_plant", "closed-loop": "hssv_closed_loop"}
#: The hand-written sources of the FMI 2.0 wrapper (the headers are the standard's).
FMI2_DIR = repository_root() / "codegen" / "flight" / "fmi2"
FMI2_SOURCES = ("hssv_fmi2.c", "fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
#: gcc flags. The generated C as the simulator's (make build: -ffp-contract=off keeps
#: compiled == symbolic, no fused multiply-add; -ffinite-math-only as CFLAGS_GEN), without
#: -march=native so that the binary runs on any x86-64; the wrapper without
#: -ffinite-math-only (its divergence test must see NaN and Inf). Symbols hidden but the
#: fmi2 functions, so that two FMUs in one process do not bind each other's hssv_derive.
CFLAGS_GEN = ("-O2", "-fPIC", "-ffp-contract=off", "-ffinite-math-only", "-fvisibility=hidden",
              "-DCASADI_SYMBOL_EXPORT=")
CFLAGS_WRAPPER = ("-O2", "-fPIC", "-ffp-contract=off", "-fvisibility=hidden", "-std=c99",
                  "-Wall", "-Wextra", "-Werror")
#: The plant FMU's parameters: the vehicle's, the servos' (its limits_on switches the angle
#: and rate limits; lag_on is fixed at 1, its servo angles are states).
PLANT_PARAMS = tuple(n for n, _ in layout.VEHICLE_FIELDS) + (
    "omega_a", "delta_max", "rate_max", "limits_on")
#: The codes of the single-entry rules in the C (hssv_fmi2.c check_params), by rule of
#: :data:`~hssv_casadi.model.params.RAW_ENTRY_RULES`; 0: any number within the magnitude.
RULE_CODES = {"nonnegative": 1, "positive": 2, "flag": 3, "sign": 4, "nonzero": 5}
#: The closed loop's signals renamed as FMU outputs (their names are states' names).
SIGNAL_OUTPUT_NAMES = {"delta_c": "delta_c_applied", "delta_f": "delta_f_applied"}
#: What a variable name of a raw parameter means, for the modelDescription.
_UNITS = dict(layout.VEHICLE_FIELDS + layout.ACTUATOR_FIELDS + layout.LADRC_SCALAR_FIELDS
              + layout.EXOGENOUS_FIELDS)
_BASE = ("kg", "m", "s", "rad")


def unit_exponents(unit: str) -> dict[str, int] | None:
    """The SI base-unit exponents of a unit string of :mod:`hssv_casadi.base.vectors` ("m/s^2",
    "kg/m^3", "rad/s", "N", "1/s"); None for "-" (dimensionless, no unit attribute).

    >>> unit_exponents("kg/m^3")
    {'kg': 1, 'm': -3}
    """
    if unit in ("-", ""):
        return None
    if unit == "N":
        return {"kg": 1, "m": 1, "s": -2}
    parts = unit.split("/")
    out: dict[str, int] = {}
    for i, part in enumerate(parts):
        if part == "1":
            continue
        base, _, power = part.partition("^")
        if base not in _BASE:
            raise ValueError(f"internal: unit {unit!r}: {base!r} is not one of {_BASE}")
        out[base] = out.get(base, 0) + (int(power) if power else 1) * (1 if i == 0 else -1)
    return {k: v for k, v in out.items() if v}


def unit_name(exps: dict[str, int] | None) -> str | None:
    """A canonical unit name of exponents ("m/s^2", "rad/m", "s"); None when dimensionless."""
    if not exps:
        return None
    num = [b if exps[b] == 1 else f"{b}^{exps[b]}" for b in _BASE if exps.get(b, 0) > 0]
    den = [b if exps[b] == -1 else f"{b}^{-exps[b]}" for b in _BASE if exps.get(b, 0) < 0]
    return ("".join(num) if len(num) == 1 else ".".join(num) or "1") + \
        ("/" + (den[0] if len(den) == 1 else "(" + ".".join(den) + ")") if den else "")


def _ratio(top: str, bottom: str) -> str | None:
    """The unit of top per bottom (a gain's), as a canonical name."""
    a, b = unit_exponents(top) or {}, unit_exponents(bottom) or {}
    out = {k: a.get(k, 0) - b.get(k, 0) for k in _BASE}
    return unit_name({k: v for k, v in out.items() if v})


def param_unit(name: str, params: Params) -> str | None:
    """The unit of the raw parameter ``name`` (None: dimensionless or a mixture)."""
    if name in _UNITS:
        return unit_name(unit_exponents(_UNITS[name]))
    feedback_units = dict(zip(layout.FEEDBACK_STATES,
                              layout.PLANT_STATE_UNITS + layout.INPUT_UNITS))
    if name.startswith("K["):
        return _ratio("rad", feedback_units[layout.FEEDBACK_STATES[int(name[4:-1])]])
    if name.startswith("x_ref["):
        return unit_name(unit_exponents(feedback_units[name[6:-1]]))
    if name.startswith("delta_ff["):
        return "rad"
    return None   # c_y, g_u, aw: their units are the LADRC's Y's, a mixture in general


@dataclass(frozen=True)
class Variable:
    """One Real variable of an FMU: its value reference is its position in the list."""

    name: str
    causality: str        # output, input, parameter
    variability: str      # continuous, fixed
    start: float | None
    unit: str | None
    description: str
    feedthrough: bool = False   # an output that depends on the inputs at the same time


@dataclass(frozen=True)
class Fmu2Spec:
    """What one FMI 2.0 FMU holds: its kind, variables (value reference = index), the raw
    parameter vector it starts from and the index of each exposed raw parameter."""

    kind: str
    variables: tuple[Variable, ...]
    p_default: tuple[float, ...]
    p_exposed: tuple[int, ...]
    n_states: int
    n_signals: int
    n_inputs: int
    signal_index: tuple[int, ...]
    bounds: tuple[float, ...]
    state_names: tuple[str, ...]
    dt: float

    def first(self, causality: str, prefix: str = "") -> int:
        """The value reference of the first variable of ``causality`` named ``prefix``..."""
        return next(i for i, v in enumerate(self.variables)
                    if v.causality == causality and v.name.startswith(prefix))


def _check_dt(params: Params, dt: float) -> float:
    """The simulator's refusals of a step (RK4's stability for the fastest mode, the reference
    sinusoid's phase step): the FMU steps at dt, so it refuses what simulate refuses."""
    dt, _ = check_run(params.to_vector(), dt=dt, t_final=dt, t0=0.0,
                      ladrc_order=params.ladrc.order)
    return dt


def _unit(u: str) -> str | None:
    return unit_name(unit_exponents(u))


def fmu2_spec(kind: str, params: Params, x0=None, dt: float = 1.0e-4) -> Fmu2Spec:
    """The variables of the ``kind`` FMU (:data:`KINDS`) with the start values of ``params``
    (vehicle, servos; for the closed loop the controller, reference and disturbance), the
    initial state ``x0`` (plant: 6 states [z, w, q, theta, delta_c, delta_f] or the 4 plant
    states, servos at zero; closed loop: 4 states or the full closed-loop state) and the RK4
    step ``dt`` [s].

    Raises
    ------
    ParameterError
        An unknown kind, a no_lag plant (its servo angles are states), a bad x0 or dt.
    """
    if kind not in KINDS:
        raise ParameterError("kind", kind, f"one of {KINDS}")
    if not isinstance(params, Params):
        raise ParameterError("params", type(params).__name__, "a hssv_casadi.Params")
    if params.ladrc.order != DEFAULT_OPTIONS.ladrc_order:
        raise ParameterError("Ladrc.order", params.ladrc.order,
                             f"{DEFAULT_OPTIONS.ladrc_order} (the order the graphs are built for)")
    dt = _check_dt(params, dt)
    p = params.to_vector()
    names = layout.param_names()
    if kind == "plant":
        if params.actuators.mode == "no_lag":
            raise ParameterError("Actuators.mode", "no_lag",
                                 "'limited' or 'ideal' for the plant FMU (its servo angles "
                                 "are states; no_lag has none)")
        states = layout.FEEDBACK_STATES
        sig_names = PLANT_SIGNALS
        sig_index = tuple(range(len(PLANT_SIGNALS)))
        exposed = tuple(names.index(n) for n in PLANT_PARAMS)
    else:
        states = layout.cl_states(params.ladrc.order)
        sig_names = layout.SIGNALS
        sig_index = tuple(range(len(layout.SIGNALS)))
        exposed = tuple(range(len(names)))
    n = len(states)
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if x0.shape not in ((len(layout.PLANT_STATES),), (n,)) or not np.all(np.isfinite(x0)):
        raise ParameterError("x0", x0.tolist(), f"{len(layout.PLANT_STATES)} or {n} finite "
                                                f"numbers over {states}")
    x0 = np.concatenate([x0, np.zeros(n - x0.size)])
    row = params.ladrc.output_row if params.ladrc.enabled else None
    variables = []
    for s in states:
        variables.append(Variable(s, "output", "continuous", None,
                                  _unit(layout.units(s, row)), f"state {s}"))
    for s in sig_names:
        variables.append(Variable(SIGNAL_OUTPUT_NAMES.get(s, s), "output", "continuous", None,
                                  _unit(layout.units(s, row)),
                                  f"signal {s} at the communication point",
                                  feedthrough=kind == "plant" and "rate" in s))
    if kind == "plant":
        for u, unit, what in zip(PLANT_INPUTS, ("rad", "rad", "m/s^2"),
                                 ("cavitator command", "fin command",
                                  "extra acceleration on w'")):
            variables.append(Variable(u, "input", "continuous", 0.0, _unit(unit),
                                      f"{what}, held over a communication step"))
    for s, v in zip(states, x0):
        variables.append(Variable(f"x0_{s}", "parameter", "fixed", float(v),
                                  _unit(layout.units(s, row)), f"initial {s}"))
    for i in exposed:
        variables.append(Variable(names[i], "parameter", "fixed", float(p[i]),
                                  param_unit(names[i], params), f"raw parameter {names[i]} "
                                  f"(docs/model.md; Params.to_vector order)"))
    variables.append(Variable("dt", "parameter", "fixed", dt, "s",
                              "the RK4 step; a communication step is a whole number of them"))
    bounds = tuple(float(b) for b in bound_vector(states, None))   # the simulator's
    return Fmu2Spec(kind, tuple(variables), tuple(float(v) for v in p), exposed, n,
                    len(sig_names), len(PLANT_INPUTS) if kind == "plant" else 0, sig_index,
                    bounds, tuple(states), dt)


def _c_array(ctype: str, name: str, values) -> str:
    vals = ", ".join(repr(float(v)) if ctype == "double" else str(int(v)) for v in values)
    return f"static const {ctype} {name}[] = {{{vals or '0'}}};"


def _config_h(spec: Fmu2Spec, guid: str, fns: list[ca.Function], mode: str) -> str:
    names = layout.param_names()
    starts = [0.0 if v.start is None else v.start for v in spec.variables]
    rule = [0] * len(names)
    for r, entries in RAW_ENTRY_RULES.items():
        for n in entries:
            rule[names.index(n)] = RULE_CODES[r]
    # no_lag has no actuator states: the gains and the output row on them must be zero
    no_lag_zero = [names.index(f"K[{i},{j}]") for i in range(len(layout.INPUTS))
                   for j in range(len(layout.PLANT_STATES), len(layout.FEEDBACK_STATES))]
    no_lag_zero += [names.index(f"c_y[{u}]") for u in layout.INPUTS]
    lines = [
        "/* Written by hssv_casadi/flight/fmu.py for this FMU: do not edit. */",
        "#ifndef HSSV_FMU_CONFIG_H", "#define HSSV_FMU_CONFIG_H",
        "#define HSSV_FMU_KIND_PLANT 1", "#define HSSV_FMU_KIND_CL 2",
        f"#define HSSV_FMU_KIND {1 if spec.kind == 'plant' else 2}",
        f'#define HSSV_FMU_GUID "{guid}"',
        f"#define HSSV_FMU_NX {spec.n_states}",
        f"#define HSSV_FMU_NSIG {spec.n_signals}",
        f"#define HSSV_FMU_NSIG_ALL {max(spec.signal_index) + 1}",
        f"#define HSSV_FMU_NU {spec.n_inputs}",
        f"#define HSSV_FMU_NPX {len(spec.p_exposed)}",
        f"#define HSSV_FMU_N_NOLAG_ZERO {len(no_lag_zero)}",
        f"#define HSSV_MAX_MAGNITUDE {MAX_MAGNITUDE!r}",
        f"#define HSSV_MIN_POSITIVE {MIN_POSITIVE!r}",
        f"#define HSSV_SIGMA_BELOW {SIGMA_BELOW!r}",
        f"#define HSSV_P_SIGMA {names.index('sigma')}",
        f"#define HSSV_PD_GAP {PD_INDEX['gap']}",
        f"#define HSSV_FMU_NR {len(spec.variables)}",
        f"#define HSSV_NP {layout.N_PARAMS}",
        f"#define HSSV_NPD {fns[0].size1_out(0)}",
        f"#define HSSV_P_LIMITS_ON {names.index('limits_on')}",
        f"#define HSSV_P_LAG_ON {names.index('lag_on')}",
        f"#define HSSV_FMU_MODE_STEP hssv_step_pd_{mode}",
        f"#define HSSV_FMU_MODE_LIMITS_ON {int(STEP_MODES[mode][0])}",
        f"#define HSSV_FMU_MODE_LAG_ON {int(STEP_MODES[mode][1])}",
        "#define HSSV_FMU_VR_X 0",
        f"#define HSSV_FMU_VR_SIG {spec.n_states}",
        f"#define HSSV_FMU_VR_U {spec.n_states + spec.n_signals}",
        f"#define HSSV_FMU_VR_X0 {spec.first('parameter', 'x0_')}",
        f"#define HSSV_FMU_VR_PX {spec.first('parameter', 'x0_') + spec.n_states}",
        f"#define HSSV_FMU_VR_DT {len(spec.variables) - 1}",
        f"#define HSSV_FMU_SZ_ARG {max(f.sz_arg() for f in fns)}",
        f"#define HSSV_FMU_SZ_RES {max(f.sz_res() for f in fns)}",
        f"#define HSSV_FMU_SZ_IW {max(f.sz_iw() for f in fns) + 1}",
        f"#define HSSV_FMU_SZ_W {max(f.sz_w() for f in fns) + 1}",
        _c_array("double", "hssv_fmu_start", starts),
        _c_array("double", "hssv_fmu_p_default", spec.p_default),
        _c_array("int", "hssv_fmu_p_index", spec.p_exposed),
        _c_array("int", "hssv_fmu_p_rule", rule),
        _c_array("int", "hssv_fmu_no_lag_zero", no_lag_zero),
        "static const char *const hssv_fmu_p_names[] = {"
        + ", ".join(f'"{n}"' for n in names) + "};",
        _c_array("int", "hssv_fmu_sig_index", spec.signal_index),
        _c_array("double", "hssv_fmu_bound", spec.bounds),
        "static const char *const hssv_fmu_state_names[] = {"
        + ", ".join(f'"{s}"' for s in spec.state_names) + "};",
        "#endif", ""]
    return "\n".join(lines)


def _model_description(spec: Fmu2Spec, guid: str, model_id: str, description: str,
                       sources: list[str], stop_time: float, step: float) -> str:
    units = sorted({v.unit for v in spec.variables if v.unit})
    out = ['<?xml version="1.0" encoding="UTF-8"?>',
           f'<fmiModelDescription fmiVersion="2.0" modelName="{model_id}" guid="{guid}"',
           f'  description={quoteattr(description)}',
           f'  generationTool="hssv_casadi (CasADi {ca.__version__})"',
           '  variableNamingConvention="flat" numberOfEventIndicators="0">',
           f'  <CoSimulation modelIdentifier="{model_id}" '
           'canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" '
           'canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions='
           '"false" canGetAndSetFMUstate="false" canSerializeFMUstate="false" '
           'providesDirectionalDerivative="false">',
           '    <SourceFiles>'] + \
          [f'      <File name="{s}"/>' for s in sources if s.endswith(".c")] + \
          ['    </SourceFiles>', '  </CoSimulation>', '  <UnitDefinitions>']
    for u in units:
        exps = _parse_canonical(u)
        attrs = " ".join(f'{k}="{v}"' for k, v in exps.items())
        out.append(f'    <Unit name="{u}"><BaseUnit {attrs}/></Unit>')
    out += ['  </UnitDefinitions>',
            f'  <DefaultExperiment startTime="0.0" stopTime="{stop_time!r}" '
            f'stepSize="{step!r}"/>', '  <ModelVariables>']
    for vr, v in enumerate(spec.variables):
        attrs = [f'name={quoteattr(v.name)}', f'valueReference="{vr}"',
                 f'description={quoteattr(v.description)}', f'causality="{v.causality}"',
                 f'variability="{v.variability}"']
        if v.causality == "parameter":
            attrs.append('initial="exact"')
        elif v.causality == "output":
            attrs.append('initial="calculated"')
        real = []
        if v.start is not None:
            real.append(f'start="{v.start!r}"')
        if v.unit:
            real.append(f'unit="{v.unit}"')
        out.append(f'    <ScalarVariable {" ".join(attrs)}><Real {" ".join(real)}/>'
                   '</ScalarVariable>')
    inputs = [i + 1 for i, v in enumerate(spec.variables) if v.causality == "input"]
    out += ['  </ModelVariables>', '  <ModelStructure>', '    <Outputs>']
    for i, v in enumerate(spec.variables):
        if v.causality == "output":
            deps = " ".join(map(str, inputs)) if v.feedthrough else ""
            out.append(f'      <Unknown index="{i + 1}" dependencies="{deps}"/>')
    out += ['    </Outputs>', '    <InitialUnknowns>']
    for i, v in enumerate(spec.variables):
        if v.causality == "output":
            out.append(f'      <Unknown index="{i + 1}"/>')
    out += ['    </InitialUnknowns>', '  </ModelStructure>', '</fmiModelDescription>', '']
    return "\n".join(out)


def _unit_definitions(units, indent: str) -> str:
    """The UnitDefinitions element of canonical unit names (:func:`unit_name`)."""
    rows = [f"{indent}<UnitDefinitions>"]
    for u in units:
        attrs = " ".join(f'{k}="{v}"' for k, v in _parse_canonical(u).items())
        rows.append(f'{indent}  <Unit name="{u}"><BaseUnit {attrs}/></Unit>')
    return "\n".join(rows + [f"{indent}</UnitDefinitions>"])


def _parse_canonical(name: str) -> dict[str, int]:
    """The exponents of a canonical unit name written by :func:`unit_name`."""
    num, _, den = name.partition("/")
    out: dict[str, int] = {}
    for sign, part in ((1, num), (-1, den.strip("()"))):
        for tok in filter(None, part.split(".")):
            if tok == "1":
                continue
            base, _, power = tok.partition("^")
            out[base] = sign * (int(power) if power else 1)
    return out


def _run_parallel(cmds: list[tuple[list[str], Path]]) -> None:
    """Run the compiler commands (argv, cwd), as many at once as the machine has cores;
    the first that fails raises, with its output."""
    width = max(1, os.cpu_count() or 1)
    running: list[tuple[list[str], subprocess.Popen]] = []
    queue = list(cmds)
    failed = None
    while queue or running:
        while queue and len(running) < width and failed is None:
            cmd, cwd = queue.pop(0)
            running.append((cmd, subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE,
                                                  stderr=subprocess.STDOUT, text=True)))
        if failed is not None:
            queue.clear()
        cmd, proc = running.pop(0)
        out, _ = proc.communicate()
        if proc.returncode != 0 and failed is None:
            failed = FmuBuildError(f"{' '.join(cmd)} failed ({proc.returncode}): "
                                   f"{(out or '').strip()[:2000]}")
    if failed is not None:
        raise failed


def build_fmus(builds) -> list[Path]:
    """Drive FMU builds (:func:`fmu2_build`, :func:`fmu3_plant_build`) together: each writes
    its sources, then their compiler commands run in parallel, stage by stage (compile, then
    link); the files written, in order.

    Parameters
    ----------
    builds : iterable of generator
        The builds, each started by :func:`fmu2_build` or :func:`fmu3_plant_build`.

    Returns
    -------
    list of Path
        The .fmu files written.
    """
    builds = list(builds)
    done: dict[int, Path] = {}
    stage = {}
    try:
        for i, b in enumerate(builds):   # every source written first (and checked)
            stage[i] = next(b)
        while stage:
            _run_parallel([c for cmds in stage.values() for c in cmds])
            nxt = {}
            for i in stage:
                try:
                    nxt[i] = next(builds[i])
                except StopIteration as stop:
                    done[i] = stop.value
            stage = nxt
    finally:
        for b in builds:
            b.close()
    return [done[i] for i in range(len(builds))]


def _generate_c(kind: str, mode: str, tmp: Path) -> list[ca.Function]:
    """The generated C of the kind's graphs into tmp/hssv_fmu_gen.{c,h}: hssv_derive, and the
    closed loop's steps (the Functions make codegen writes: the same C) or the plant's;
    ``mode`` the servo mode of the export (:data:`STEP_MODES`)."""
    fns = build(DEFAULT_OPTIONS)
    chosen = [fns["hssv_derive"]]
    if kind == "plant":
        chosen.append(fmu_plant_step(DEFAULT_OPTIONS))
    else:
        # the general step (any servo flags the FMU's user sets) and the one specialised for
        # the export's servo mode (the simulator's pick for it)
        chosen += [fns["hssv_step_pd"], fns[f"hssv_step_pd_{mode}"]]
    gen = ca.CodeGenerator("hssv_fmu_gen.c", {"with_header": True, "verbose": False})
    for f in chosen:
        gen.add(f)
    gen.generate(str(tmp) + os.sep)
    return chosen


def _guid(*texts: str) -> str:
    h = hashlib.sha256("".join(texts).encode()).hexdigest()
    return "{" + str(uuid.UUID(h[:32])) + "}"


def _zip(entries: dict[str, bytes]) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, entries[name])
    return buf.getvalue()


def _gcc() -> str:
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise FmuBuildError("no C compiler (gcc) found: the FMU's binary is built with it")
    return cc


def write_fmu2(kind: str, params: Params, path, *, x0=None, dt: float = 1.0e-4,
               stop_time: float = 2.0, step: float = 1.0e-3) -> Path:
    """Write the FMI 2.0 co-simulation FMU of ``kind`` (:data:`KINDS`) to ``path``.

    Parameters
    ----------
    kind : str
        "plant" (the plant with its servos, inputs the commands and an extra acceleration)
        or "closed-loop" (the loop of ``params``: plant, servos, controller, reference,
        disturbance; no inputs).
    params : Params
        The start values of the FMU's parameters.
    path : str or Path
        The .fmu file to write (atomically).
    x0 : sequence of float, optional
        The initial state (start values of the ``x0_*`` parameters); default zero.
    dt : float
        The RK4 step [s] inside fmi2DoStep (the simulator's default 1e-4 s).
    stop_time, step : float
        The DefaultExperiment's stop time and communication step [s].

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ParameterError
        Bad input, before any work (:func:`fmu2_spec`).
    FmuBuildError
        gcc failed.
    """
    return build_fmus([fmu2_build(kind, params, path, x0=x0, dt=dt, stop_time=stop_time,
                                  step=step)])[0]


def fmu2_build(kind: str, params: Params, path, *, x0=None, dt: float = 1.0e-4,
               stop_time: float = 2.0, step: float = 1.0e-3):
    """:func:`write_fmu2` as a build for :func:`build_fmus` (a generator: it yields its
    compiler commands stage by stage and returns the file written). The inputs are checked
    when it is created, before any work."""
    spec = fmu2_spec(kind, params, x0, dt)
    cc = _gcc()
    return _fmu2_stages(spec, kind, params, Path(path), cc, stop_time, step)


def _fmu2_stages(spec, kind, params, path, cc, stop_time, step):
    model_id = MODEL_IDENTIFIERS[kind]
    what = ("the HSSV plant with its servos (angle and rate limits) and the planing force"
            if kind == "plant" else
            "the HSSV closed loop: plant, servos, controller, reference, disturbance")
    description = f"{what}; fixed-step RK4 at dt inside fmi2DoStep (hssv_casadi, docs/fmu.md)"
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        fns = _generate_c(kind, params.actuators.mode, tmp)
        gen_c = (tmp / "hssv_fmu_gen.c").read_text()
        wrapper = {n: (FMI2_DIR / n).read_text() for n in FMI2_SOURCES}
        sources = ["hssv_fmi2.c", "hssv_fmu_gen.c", "hssv_fmu_gen.h", "hssv_fmu_config.h",
                   *FMI2_SOURCES[1:]]
        guid = _guid(model_id, gen_c, *wrapper.values(),
                     repr([(v.name, v.start, v.unit) for v in spec.variables]), repr(spec))
        config = _config_h(spec, guid, fns, params.actuators.mode)
        (tmp / "hssv_fmu_config.h").write_text(config)
        for n, text in wrapper.items():
            (tmp / n).write_text(text)
        yield [([cc, *CFLAGS_GEN, "-c", "hssv_fmu_gen.c", "-o", "gen.o"], tmp),
               ([cc, *CFLAGS_WRAPPER, "-I.", "-c", "hssv_fmi2.c", "-o", "fmi2.o"], tmp)]
        yield [([cc, "-shared", "-o", f"{model_id}.so", "gen.o", "fmi2.o", "-lm"], tmp)]
        md = _model_description(spec, guid, model_id, description, sources, stop_time, step)
        entries = {"modelDescription.xml": md.encode(),
                   f"binaries/linux64/{model_id}.so": (tmp / f"{model_id}.so").read_bytes()}
        for s in sources:
            entries[f"sources/{s}"] = (tmp / s).read_bytes()
        return atomic_write_bytes(path, _zip(entries))


# ---- FMI 3.0 model exchange through CasADi's DaeBuilder ----------------------------------

#: The FMI 3.0 model-exchange plant's and closed loop's identifiers.
ME_MODEL_IDENTIFIER = "hssv_plant_me"
ME_CL_MODEL_IDENTIFIER = "hssv_closed_loop_me"
#: The FMI 3.0 headers (the standard's, 2-clause BSD), which CasADi's exporter includes.
FMI3_DIR = repository_root() / "codegen" / "flight" / "fmi3"


def plant_rhs_function(options=DEFAULT_OPTIONS) -> ca.Function:
    """(x[6], u[3], p[N_PARAMS]) -> (x'[6], Fp [N], h' [-]): the plant with its servos of
    ``hssv_fmu_plant_step``'s right-hand side (``vehicle.plant_rhs``, ``actuators.servo_parts``
    over the coefficients :func:`derive` makes of the raw vector), for the DaeBuilder."""
    order = options.ladrc_order
    nx, nu = len(layout.PLANT_STATES), len(layout.INPUTS)
    x6 = ca.SX.sym("x", nx + nu)
    u = ca.SX.sym("u", len(PLANT_INPUTS))
    p = ca.SX.sym("p", layout.N_PARAMS)
    c = unpack(derive(p, order), order)
    x, delta = x6[:nx], x6[nx:]
    _, _, rate = actuators.servo_parts(delta, u[:nu], c)
    x_dot = vehicle.plant_rhs(x, delta, c, u[nu])
    fp, h = vehicle.planing_signals(x, c)
    return ca.Function("hssv_plant_servo_rhs", [x6, u, p], [ca.vertcat(x_dot, rate), fp, h],
                       ["x", "u", "p"], ["x_dot", "Fp", "h"])


def plant_dae(params: Params) -> ca.DaeBuilder:
    """The plant with its servos (angle and rate limits) and the planing force as a
    :class:`casadi.DaeBuilder`: states [z, w, q, theta, delta_c, delta_f] (start values zero),
    inputs :data:`~hssv_casadi.model.functions.PLANT_INPUTS`, the vehicle's and the servos'
    raw entries :data:`PLANT_PARAMS` as named constants (the values of ``params``; the rest of
    the raw vector, which the plant does not read, folded in, with lag_on = 1), outputs the
    planing force and the immersion.

    Constants, not tunable parameters: CasADi's FMI 3.0 wrapper checks nothing of a value an
    importer sets, and a negative V or a body outside its cavity would fly without a word
    (the FMI 2.0 FMUs refuse them, docs/fmu.md); another vehicle is another export.

    Raises
    ------
    ParameterError
        A no_lag plant (its servo angles are states).
    """
    if params.actuators.mode == "no_lag":
        raise ParameterError("Actuators.mode", "no_lag", "'limited' or 'ideal' for the plant "
                                                         "FMU (its servo angles are states)")
    names = layout.param_names()
    p_val = params.to_vector()
    dae = ca.DaeBuilder(ME_MODEL_IDENTIFIER)
    p = []
    for i, n in enumerate(names):
        if n in PLANT_PARAMS:
            opts = {"start": float(p_val[i]), "description": f"raw parameter {n}"}
            unit = param_unit(n, params)
            if unit:
                opts["unit"] = unit
            p.append(dae.add(n, "local", "constant", opts))
        else:
            p.append(ca.MX(1.0 if n == "lag_on" else float(p_val[i])))
    units = dict(zip(layout.FEEDBACK_STATES, layout.PLANT_STATE_UNITS + layout.INPUT_UNITS))
    xs = [dae.add(s, "local", "continuous", {"start": 0.0, "unit": _unit(units[s]),
                                            "initial": "exact", "description": f"state {s}"})
          for s in layout.FEEDBACK_STATES]
    us = [dae.add(u, "input", "continuous", {"start": 0.0, "unit": _unit(un)})
          for u, un in zip(PLANT_INPUTS, ("rad", "rad", "m/s^2"))]
    x_dot, fp, h = plant_rhs_function()(ca.vertcat(*xs), ca.vertcat(*us), ca.vertcat(*p))
    for i, x in enumerate(xs):
        dae.eq(dae.der(x), x_dot[i])
    dae.eq(dae.add("planing_force", "output", "continuous", {"unit": "kg.m/s^2"}), fp)
    dae.eq(dae.add("immersion", "output", "continuous", {}), h)
    return dae


def _exact_starts(xml: str, dae: ca.DaeBuilder) -> str:
    """modelDescription.xml with every start value written to 17 significant digits (CasADi
    3.8.2's exporter writes 6, e.g. delta_max 0.349066 for 0.3490658503988659: an importer
    that applies the start values would fly a limit 6e-7 rad off the one compiled in)."""
    for name in dae.c() + dae.p() + dae.x() + dae.u():
        pat = re.compile(r'(name="' + re.escape(name) + r'"[^>]*?start=")[^"]*(")')
        xml, n = pat.subn(lambda m: m.group(1) + repr(float(dae.start(name)[0])) + m.group(2), xml)
        if n != 1:
            raise FmuBuildError(f"internal: the start of {name!r} in the exported "
                                f"modelDescription.xml ({n} matches)")
    # CasADi 3.8.2 names its helper variables __assign__der(z)__, which the "structured"
    # convention it declares does not allow (FMPy's validate_fmu says so): the names are
    # legal under "flat", which is what they are
    if xml.count('variableNamingConvention="structured"') != 1:
        raise FmuBuildError("internal: the exported modelDescription.xml's naming convention")
    xml = xml.replace('variableNamingConvention="structured"', 'variableNamingConvention="flat"')
    # CasADi writes the unit attributes but no UnitDefinitions, which FMI requires
    units = sorted(set(re.findall(r'unit="([^"]+)"', xml)))
    return xml.replace("<ModelVariables>", _unit_definitions(units, "    ")
                       + "\n    <ModelVariables>", 1)


def write_fmu3_plant(params: Params, path) -> Path:
    """Write the FMI 3.0 model-exchange FMU of the plant (:func:`plant_dae`) with CasADi's
    ``DaeBuilder.export_fmu``, its binary built with gcc for x86_64-linux, to ``path``.

    Parameters
    ----------
    params : Params
        The start values of the vehicle's and the servos' parameters.
    path : str or Path
        The .fmu file to write (atomically).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ParameterError
        A no_lag plant.
    FmuBuildError
        CasADi's exporter or gcc failed.
    """
    return build_fmus([fmu3_plant_build(params, path)])[0]


def fmu3_plant_build(params: Params, path):
    """:func:`write_fmu3_plant` as a build for :func:`build_fmus` (the model is built and
    checked when it is created)."""
    dae = plant_dae(params)
    return _fmu3_stages(dae, ME_MODEL_IDENTIFIER, Path(path), _gcc())


def closed_loop_dae(params: Params, x0=None) -> ca.DaeBuilder:
    """The closed loop of ``params`` (plant, servos, state feedback, LESO/LADRC with its
    anti-windup, reference and disturbance: ``hssv_cl_rhs``, the graph the simulator's RK4
    steps) as a :class:`casadi.DaeBuilder`: the closed-loop states (start values ``x0``: 4
    plant states or the full state; default zero), every raw parameter a named constant (the
    values of ``params``), the 14 signals as outputs (``delta_c_applied``, ``delta_f_applied`` for
    the applied angles). Time enters through the reference and the pulse. The raw parameters
    are named constants, for the reason :func:`plant_dae` gives.

    Raises
    ------
    ParameterError
        A bad x0, a LADRC order the graphs are not built for.
    """
    if params.ladrc.order != DEFAULT_OPTIONS.ladrc_order:
        raise ParameterError("Ladrc.order", params.ladrc.order,
                             f"{DEFAULT_OPTIONS.ladrc_order} (the order the graphs are built for)")
    spec = fmu2_spec("closed-loop", params, x0)    # the same variables, units and checks
    by_name = {v.name: v for v in spec.variables}
    dae = ca.DaeBuilder(ME_CL_MODEL_IDENTIFIER)
    t = dae.add("time", "independent", "continuous", {})

    def opts(v, **extra):
        out = {"description": v.description, **extra}
        if v.unit:
            out["unit"] = v.unit
        return out

    p = ca.vertcat(*[dae.add(n, "local", "constant", opts(by_name[n], start=by_name[n].start))
                     for n in layout.param_names()])
    xs = [dae.add(s, "local", "continuous",
                  opts(by_name[s], start=by_name[f"x0_{s}"].start, initial="exact"))
          for s in spec.state_names]
    x_dot, sig = build(DEFAULT_OPTIONS)["hssv_cl_rhs"](ca.vertcat(*xs), ca.DM.zeros(3, 1), t, p)
    for i, x in enumerate(xs):
        dae.eq(dae.der(x), x_dot[i])
    for i, s in enumerate(layout.SIGNALS):
        name = SIGNAL_OUTPUT_NAMES.get(s, s)
        dae.eq(dae.add(name, "output", "continuous", opts(by_name[name])), sig[i])
    return dae


def fmu3_closed_loop_build(params: Params, path, x0=None):
    """The FMI 3.0 model-exchange FMU of :func:`closed_loop_dae` as a build for
    :func:`build_fmus` (checked when it is created)."""
    dae = closed_loop_dae(params, x0)
    return _fmu3_stages(dae, ME_CL_MODEL_IDENTIFIER, Path(path), _gcc())


def _fmu3_stages(dae, model_id, path, cc):
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        cwd = os.getcwd()
        os.chdir(tmp)   # the exporter writes into the current folder
        try:
            files = dae.export_fmu({"no_warning": True, "with_serialization": False})
        except RuntimeError as exc:
            raise FmuBuildError(f"DaeBuilder.export_fmu failed: {exc}") from None
        finally:
            os.chdir(cwd)
        files = dict(files)
        sources = [f for f in files if f.endswith(".c")]
        objects = [f"{Path(c).stem}.o" for c in sources]
        so = f"{model_id}.so"
        yield [([cc, *CFLAGS_GEN, f"-I{FMI3_DIR}", "-c", c, "-o", o], tmp)
               for c, o in zip(sources, objects)]
        yield [([cc, "-shared", "-o", so, *objects, "-lm"], tmp)]
        entries = {arc.removeprefix("./"): (tmp / local).read_bytes()
                   for local, arc in files.items()}
        entries["modelDescription.xml"] = _exact_starts(
            entries["modelDescription.xml"].decode(), dae).encode()
        entries[f"binaries/x86_64-linux/{so}"] = (tmp / so).read_bytes()
        return atomic_write_bytes(path, _zip(entries))
