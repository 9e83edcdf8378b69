"""Parameters: frozen, keyword-only dataclasses with the defaults of docs/model.md.

Everything is SI and radians. Every value is checked at construction and a bad one raises
:class:`~hssv_casadi.base.errors.ParameterError` naming the field, the value and what is allowed,
before any work starts. Use :func:`dataclasses.replace` for variants::

    >>> import dataclasses, hssv_casadi as hc
    >>> p = hc.Params(vehicle=hc.Vehicle(V=80.0))
    >>> p2 = dataclasses.replace(p, actuators=hc.Actuators(mode="ideal"))
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..base import vectors as layout
from ..base import validation
from ..base.errors import ParameterError
from . import cavity

CONVENTIONS = {"consistent": 1.0, "published": -1.0}
ACTUATOR_MODES = ("limited", "ideal", "no_lag")


def _finite(name: str, value: object) -> float:
    return validation.real(name, value)


#: ``value`` as a float if it is a finite real number > 0 (validation.positive), else a
#: ParameterError naming ``name``: the one check of "finite and > 0" other modules use.
check_positive = validation.positive
_nonnegative = validation.nonnegative


def _row(name: str, value: object, length: int) -> tuple[float, ...]:
    a = validation.real_array(name, value, ((length,),), f"a sequence of {length} numbers")
    return tuple(float(v) for v in a)


def _blame(obj: object, names: tuple[str, ...]) -> tuple[str, object, str]:
    """(field, value, context) for a refusal that involves several fields: the first of
    ``names`` the user set (else the first), and the values of the others."""
    set_ = validation.changed_fields(obj, names) or [names[0]]
    first = set_[0]
    cls = type(obj).__name__
    others = ", ".join(f"{n} = {getattr(obj, n)!r}" for n in names if n != first)
    return f"{cls}.{first}", getattr(obj, first), others


@dataclass(frozen=True, kw_only=True)
class Vehicle:
    """Physical parameters of the vehicle and the flow (docs/model.md §2, Table 1)."""

    g: float = 9.81
    """Gravity [m/s^2], >= 0."""
    m: float = 2.0
    """Density ratio body/water [-], > 0."""
    L: float = 1.8
    """Length, cavitator to transom [m], > 0."""
    n: float = 0.5
    """Fin effectiveness [-], >= 0."""
    Rn: float = 0.0191
    """Cavitator radius [m], > 0."""
    R: float = 0.0508
    """Body radius [m], > 0."""
    V: float = 75.0
    """Forward speed [m/s], > 0."""
    sigma: float = 0.03
    """Cavitation number [-], > 0 and such that the cavity formulas are real."""
    Cx0: float = 0.82
    """Disk drag coefficient at sigma = 0 [-], > 0."""
    rho: float = 1000.0
    """Water density [kg/m^3], > 0."""
    convention: str = "consistent"
    """Sign convention of the rigid-body equations: "consistent" (s = +1, the physically
    consistent default) or "published" (s = -1, as usually quoted; docs/model.md §3)."""

    def __post_init__(self) -> None:
        _nonnegative("Vehicle.g", self.g)
        _nonnegative("Vehicle.n", self.n)
        for name in ("m", "L", "Rn", "R", "V", "sigma", "Cx0", "rho"):
            check_positive(f"Vehicle.{name}", getattr(self, name))
        if not isinstance(self.convention, str) or self.convention not in CONVENTIONS:
            raise ParameterError("Vehicle.convention", self.convention,
                                 f"one of {tuple(CONVENTIONS)}")
        if 1.92 / self.sigma - 3.0 <= 0.0:
            raise ParameterError("Vehicle.sigma", self.sigma,
                                 "sigma < 0.64 (a positive cavity half-length)")
        # The cavity must reach past the transom with a real radius there: conditions on
        # (L, Rn, sigma) together, so the refusal names the one the user set.
        k1 = cavity.cavity_k1(self.L, self.Rn, self.sigma)
        if k1 <= 0.0:
            name, value, others = _blame(self, ("L", "Rn", "sigma"))
            raise ParameterError(name, value,
                                 f"a cavity half-length shorter than the body: "
                                 f"K1 = L/Lk - 1 = {k1:.6g} must be > 0 (with {others})")
        try:
            rad = cavity.cavity_k2_radicand(self.L, self.Rn, self.sigma)
        except OverflowError:
            rad = -math.inf
        if not rad > 0.0:
            name, value, others = _blame(self, ("L", "Rn", "sigma"))
            raise ParameterError(name, value,
                                 f"a real cavity radius at the transom: the K2 radicand "
                                 f"{rad:.6g} must be > 0 (with {others})")
        rc = self.cavity_radius
        if rc <= self.R:
            name, value, others = _blame(self, ("R", "L", "Rn", "sigma"))
            raise ParameterError(name, value,
                                 f"a body inside its cavity: R < Rc = {rc:.6g} m (with {others})")
        # Every derived quantity the model uses must be a finite number (no overflow).
        for prop in ("mass", "inertia_nose", "inertia_cg", "C", "C_cav", "cavity_radius_rate",
                     "planing_onset_w"):
            try:
                v = float(getattr(self, prop))
            except (OverflowError, ZeroDivisionError):
                v = math.inf
            if not math.isfinite(v):
                name, value, _ = _blame(self, ("V", "rho", "m", "L", "R", "Rn", "Cx0", "sigma"))
                raise ParameterError(name, value, f"values whose derived {prop} is finite "
                                                  f"(it is {v})")

    # Derived quantities (docs/model.md §2) -------------------------------------------
    @property
    def s(self) -> float:
        """The convention sign s (+1 consistent, -1 published)."""
        return CONVENTIONS[self.convention]

    @property
    def mass(self) -> float:
        """M = 7/9 m rho pi R^2 L [kg]."""
        return 7.0 / 9.0 * self.m * self.rho * math.pi * self.R**2 * self.L

    @property
    def x_cg(self) -> float:
        """Cavitator to centre of gravity, 17/28 L [m]."""
        return 17.0 / 28.0 * self.L

    @property
    def inertia_nose(self) -> float:
        """Pitch inertia about the cavitator [kg m^2]."""
        return (self.m * self.rho * math.pi * self.R**2 * self.L
                * (11.0 / 60.0 * self.R**2 + 133.0 / 405.0 * self.L**2))

    @property
    def inertia_cg(self) -> float:
        """Pitch inertia about the centre of gravity [kg m^2]."""
        return self.inertia_nose - self.mass * self.x_cg**2

    @property
    def C(self) -> float:
        """C = 1/2 Cx0 (1 + sigma) (Rn/R)^2 [-]."""
        return 0.5 * self.Cx0 * (1.0 + self.sigma) * (self.Rn / self.R) ** 2

    @property
    def C_cav(self) -> float:
        """Cavitator effectiveness 1/2 rho V^2 pi Rn^2 Cx0 (1+sigma) [N/rad]."""
        return 0.5 * self.rho * self.V**2 * math.pi * self.Rn**2 * self.Cx0 * (1.0 + self.sigma)

    @property
    def cavity_radius(self) -> float:
        """Rc at the transom [m]."""
        return float(cavity.cavity_radius(self.L, self.Rn, self.sigma))

    @property
    def cavity_radius_rate(self) -> float:
        """Rc_dot [m/s]."""
        return float(cavity.cavity_radius_rate(self.L, self.Rn, self.sigma, self.V))

    @property
    def planing_onset_w(self) -> float:
        """``|w|`` above which the transom touches the cavity wall [m/s]."""
        gap = (self.cavity_radius - self.R) / self.R
        return gap * self.R * self.V / self.L


@dataclass(frozen=True, kw_only=True)
class Actuators:
    """Cavitator and fin servos: omega/(s + omega) with angle and rate limits (docs/model.md §5).

    The paper gives no numeric limits; 20 deg and 600 deg/s are labelled defaults.
    """

    mode: str = "limited"
    """"limited" (lag with angle and rate limits), "ideal" (lag, no limits) or "no_lag"
    (the command is applied directly)."""
    omega: float = 300.0
    """Servo bandwidth [rad/s], > 0."""
    delta_max: float = math.radians(20.0)
    """Angle limit [rad], > 0 (used in "limited" mode; the reference for metrics always)."""
    rate_max: float = math.radians(600.0)
    """Rate limit [rad/s], > 0 (used in "limited" mode; the reference for metrics always)."""

    def __post_init__(self) -> None:
        if not isinstance(self.mode, str) or self.mode not in ACTUATOR_MODES:
            raise ParameterError("Actuators.mode", self.mode, f"one of {ACTUATOR_MODES}")
        check_positive("Actuators.omega", self.omega)
        check_positive("Actuators.delta_max", self.delta_max)
        check_positive("Actuators.rate_max", self.rate_max)


@dataclass(frozen=True, kw_only=True)
class Ladrc:
    """Linear ADRC outer loop with its linear extended state observer (docs/model.md §6).

    The LESO observes ``Y = output_row . [x, delta]`` and the extra command
    ``u = K_o (r_hat - z_hat)`` is added to the actuator commands as ``input_row * u``.
    """

    enabled: bool = False
    """Whether u is added to the commands (the observer runs either way)."""
    order: int = 2
    """Relative order p (a structural option: the compiled library is built for one p)."""
    b: float = 10.0
    """High-frequency gain b of the assumed model y^(p) = b u + f [-], != 0."""
    omega_c: float = 6.0
    """Controller bandwidth [rad/s], > 0."""
    omega_o: float = 8.0
    """Observer bandwidth [rad/s], > 0."""
    output_row: tuple[float, ...] = (0.0,) * len(layout.FEEDBACK_STATES)
    """c_Y over [z, w, q, theta, delta_c, delta_f]: Y = c_Y . [x, delta]."""
    input_row: tuple[float, ...] = (1.0, 0.0)
    """g_u over [delta_c, delta_f]: the commands get g_u * u (paper: the cavitator only)."""

    def __post_init__(self) -> None:
        validation.flag("Ladrc.enabled", self.enabled)
        validation.integer("Ladrc.order", self.order, lo=1, hi=6,
                           allowed="an integer from 1 to 6")
        validation.nonzero("Ladrc.b", self.b)
        check_positive("Ladrc.omega_c", self.omega_c)
        check_positive("Ladrc.omega_o", self.omega_o)
        object.__setattr__(self, "output_row",
                           _row("Ladrc.output_row", self.output_row, len(layout.FEEDBACK_STATES)))
        object.__setattr__(self, "input_row",
                           _row("Ladrc.input_row", self.input_row, len(layout.INPUTS)))


@dataclass(frozen=True, kw_only=True)
class Reference:
    """LADRC reference r(t) = step * 1(t >= step_time) + sin_amp sin(sin_omega t)."""

    step: float = 0.0
    """Step amplitude [units of Y]."""
    step_time: float = 0.0
    """Step time [s], >= 0."""
    sin_amp: float = 0.0
    """Sinusoid amplitude [units of Y]."""
    sin_omega: float = 0.0
    """Sinusoid angular frequency [rad/s], >= 0."""

    def __post_init__(self) -> None:
        _finite("Reference.step", self.step)
        _nonnegative("Reference.step_time", self.step_time)
        _finite("Reference.sin_amp", self.sin_amp)
        _nonnegative("Reference.sin_omega", self.sin_omega)


@dataclass(frozen=True, kw_only=True)
class Disturbance:
    """A rectangular pulse added to w' (m/s^2) on [start, start + width)."""

    amplitude: float = 0.0
    """Pulse height [m/s^2]."""
    start: float = 0.0
    """Pulse start [s], >= 0."""
    width: float = 0.0
    """Pulse width [s], >= 0."""

    def __post_init__(self) -> None:
        _finite("Disturbance.amplitude", self.amplitude)
        _nonnegative("Disturbance.start", self.start)
        _nonnegative("Disturbance.width", self.width)


def _gain_matrix(value: object) -> tuple[tuple[float, ...], ...]:
    nu, nf = len(layout.INPUTS), len(layout.FEEDBACK_STATES)
    nx = len(layout.PLANT_STATES)
    if (type(value) is tuple and len(value) == nu
            and all(type(row) is tuple and len(row) == nf
                    and all(type(v) is float and abs(v) <= validation.MAX_MAGNITUDE
                             for v in row)
                    for row in value)):
        return value  # already the stored form (dataclasses.replace of a Params: sweeps)
    a = validation.real_array("Params.K", value, ((nu, nx), (nu, nf)),
                              f"a matrix of shape ({nu}, {nx}) over {layout.PLANT_STATES} or "
                              f"({nu}, {nf}) over {layout.FEEDBACK_STATES}")
    if a.shape == (nu, nx):
        a = np.hstack([a, np.zeros((nu, nf - nx))])
    return tuple(tuple(float(v) for v in row) for row in a)


@dataclass(frozen=True, kw_only=True)
class Params:
    """Everything one closed-loop simulation needs, as runtime parameters of the compiled code.

    The control law is ``delta_cmd = delta_ff + K ([x; delta] - x_ref) + input_row * u_ladrc``
    (paper Eq. 25, sign as printed: plus, with a feed-forward and a set point added so that a
    loop can be flown about a trim; both default to zero, which is the paper's law).
    """

    vehicle: Vehicle = field(default_factory=Vehicle)
    """Vehicle and flow."""
    actuators: Actuators = field(default_factory=Actuators)
    """Servo model and limits."""
    K: object = ((0.0,) * 6, (0.0,) * 6)
    """State-feedback gain [rad per SI unit of state], 2x4 over [z, w, q, theta] or 2x6 with
    the actuator angles; rows [delta_c, delta_f]. Default zero: open loop."""
    ladrc: Ladrc = field(default_factory=Ladrc)
    """LADRC/LESO outer loop (off by default)."""
    reference: Reference = field(default_factory=Reference)
    """LADRC reference."""
    disturbance: Disturbance = field(default_factory=Disturbance)
    """Pulse disturbance on w'."""
    delta_ff: object = (0.0, 0.0)
    """Command feed-forward [rad] over [delta_c, delta_f] (e.g. the trim deflections)."""
    x_ref: object = (0.0,) * 6
    """Set point of the feedback [SI, rad] over [z, w, q, theta] (4 entries, the actuator
    entries then taken as zero) or [z, w, q, theta, delta_c, delta_f] (6)."""
    anti_windup: object = ((0.0,) * 4, (0.0,) * 4)
    """Static anti-windup of the LESO, 2x4: rows [input row z_hat_p, disturbance estimate
    z_hat_{p+1}], columns the dead-zones [angle delta_c, angle delta_f, rate delta_c, rate
    delta_f] (docs/saturation.md §6). Default zero: no anti-windup."""

    def __post_init__(self) -> None:
        for name, cls in (("vehicle", Vehicle), ("actuators", Actuators), ("ladrc", Ladrc),
                          ("reference", Reference), ("disturbance", Disturbance)):
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"Params.{name}", getattr(self, name),
                                     f"a hssv_casadi.{cls.__name__}")
        object.__setattr__(self, "K", _gain_matrix(self.K))
        object.__setattr__(self, "delta_ff",
                           _row("Params.delta_ff", self.delta_ff, len(layout.INPUTS)))
        nf, nx = len(layout.FEEDBACK_STATES), len(layout.PLANT_STATES)
        x_ref = validation.real_array("Params.x_ref", self.x_ref, ((nx,), (nf,)),
                                      f"a sequence of {nx} numbers over {layout.PLANT_STATES} "
                                      f"or {nf} over {layout.FEEDBACK_STATES}")
        if x_ref.shape == (nx,):
            x_ref = np.concatenate([x_ref, np.zeros(nf - nx)])
        object.__setattr__(self, "x_ref", tuple(float(v) for v in x_ref))
        aw = validation.real_array("Params.anti_windup", self.anti_windup,
                                   ((len(layout.AW_ROWS), len(layout.AW_COLUMNS)),),
                                   f"a 2x4 matrix, rows {layout.AW_ROWS}, columns "
                                   f"{layout.AW_COLUMNS}")
        object.__setattr__(self, "anti_windup", tuple(tuple(float(v) for v in r) for r in aw))
        if self.actuators.mode == "no_lag":
            if np.any(self.gain[:, 4:] != 0.0):
                raise ParameterError("Params.K", "non-zero actuator-angle columns",
                                     "zero delta_c, delta_f columns with Actuators(mode='no_lag')")
            if any(v != 0.0 for v in self.ladrc.output_row[4:]):
                raise ParameterError("Ladrc.output_row", self.ladrc.output_row,
                                     "zero delta_c, delta_f entries with Actuators(mode='no_lag')")

    @property
    def gain(self) -> np.ndarray:
        """K as a (2, 6) array over :data:`layout.FEEDBACK_STATES`."""
        return np.array(self.K, dtype=float)

    def to_vector(self) -> np.ndarray:
        """The raw runtime parameter vector ``p`` in :func:`layout.param_names` order."""
        v, a, l, r, d = self.vehicle, self.actuators, self.ladrc, self.reference, self.disturbance
        vals: list[float] = [v.g, v.m, v.L, v.n, v.Rn, v.R, v.V, v.sigma, v.Cx0, v.rho, v.s]
        vals += [a.omega, a.delta_max, a.rate_max,
                 1.0 if a.mode == "limited" else 0.0, 0.0 if a.mode == "no_lag" else 1.0]
        vals += list(self.gain.ravel())
        vals += [1.0 if l.enabled else 0.0, l.b, l.omega_c, l.omega_o]
        vals += list(l.output_row) + list(l.input_row)
        vals += list(self.delta_ff) + list(self.x_ref)
        vals += [v for row in self.anti_windup for v in row]
        vals += [r.step, r.step_time, r.sin_amp, r.sin_omega, d.amplitude, d.start, d.width]
        out = np.array(vals, dtype=float)
        if out.shape != (layout.N_PARAMS,):
            raise RuntimeError(f"internal: Params.to_vector has {out.size} entries, "
                               f"layout.param_names() has {layout.N_PARAMS}")
        return out


# The rules of the constructors above, on raw parameter vectors (Params.to_vector rows): the
# batch path takes such matrices directly, and must refuse what no Params could hold.
_NONNEGATIVE_RAW = ("g", "n", "r_step_time", "r_sin_omega", "d_start", "d_width")
_POSITIVE_RAW = ("m", "L", "Rn", "R", "V", "sigma", "Cx0", "rho", "omega_a", "delta_max",
                 "rate_max", "omega_c", "omega_o")
_FLAGS_RAW = ("limits_on", "lag_on", "ladrc_on")
#: The single-entry rules of :func:`check_vectors`, by rule, for a checker with no Python to
#: call: the FMUs' C (hssv_casadi.flight.fmu) refuses a raw vector an importer sets by these,
#: :data:`SIGMA_BELOW`, the cavity's gap and the no_lag rule (tests/unit/test_fmu_spec.py
#: checks that check_vectors refuses what each rule names).
RAW_ENTRY_RULES: dict[str, tuple[str, ...]] = {
    "nonnegative": _NONNEGATIVE_RAW, "positive": _POSITIVE_RAW, "flag": _FLAGS_RAW,
    "sign": ("s",), "nonzero": ("b",)}
#: sigma stays below this (exclusive): the cavity's half-length is positive there.
SIGMA_BELOW = 0.64


def check_vectors(p: np.ndarray, where: str = "params") -> None:
    """Refuse, naming row and entry, a raw (n, N_PARAMS) matrix with a row that no
    :class:`Params` can produce (the constructors' rules, vectorised: a sweep chunk of
    thousands of rows is checked in microseconds)."""
    names = layout.param_names()
    if p.ndim != 2 or p.shape[1] != len(names):
        raise ParameterError(where, f"array of shape {p.shape}",
                             f"raw vectors of {len(names)} entries (layout.param_names())")
    col = {n: p[:, i] for i, n in enumerate(names)}

    def refuse(mask, name, allowed):
        i = int(np.flatnonzero(mask)[0])
        raise ParameterError(f"{where}[{i}, {name!r}]", float(p[i, names.index(name)])
                             if name in col else None, allowed)

    bad = ~np.isfinite(p) | (np.abs(p) > validation.MAX_MAGNITUDE)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ParameterError(f"{where}[{int(i)}, {names[j]!r}]", float(p[i, j]),
                             f"a finite number with |value| <= {validation.MAX_MAGNITUDE:g}")
    for n in _NONNEGATIVE_RAW:
        if (col[n] < 0).any():
            refuse(col[n] < 0, n, "a number >= 0")
    for n in _POSITIVE_RAW:
        if (col[n] < validation.MIN_POSITIVE).any():
            refuse(col[n] < validation.MIN_POSITIVE, n, "a number > 0")
    for n in _FLAGS_RAW:
        m = (col[n] != 0.0) & (col[n] != 1.0)
        if m.any():
            refuse(m, n, "0 or 1")
    m = np.abs(col["s"]) != 1.0
    if m.any():
        refuse(m, "s", "+1 (consistent) or -1 (published)")
    m = np.abs(col["b"]) < validation.MIN_POSITIVE
    if m.any():
        refuse(m, "b", "a number != 0")
    L, Rn, sigma, R = col["L"], col["Rn"], col["sigma"], col["R"]
    if (sigma >= SIGMA_BELOW).any():
        refuse(sigma >= SIGMA_BELOW, "sigma", f"sigma < {SIGMA_BELOW:g} (a positive cavity "
                                              f"half-length)")
    with np.errstate(all="ignore"):
        k1 = cavity.cavity_k1(L, Rn, sigma)
        if not (k1 > 0).all():
            refuse(~(k1 > 0), "sigma", "a cavity half-length shorter than the body (K1 > 0)")
        rad = cavity.cavity_k2_radicand(L, Rn, sigma)
        if not (rad > 0).all():
            refuse(~(rad > 0), "sigma", "a real cavity radius at the transom (K2 radicand > 0)")
        rc = cavity.cavity_radius(L, Rn, sigma)
    if not (rc > R).all():
        refuse(~(rc > R), "R", "a body inside its cavity (R < Rc)")
    no_lag = col["lag_on"] == 0.0
    if no_lag.any():
        extra = [names.index(f"K[{i},{j}]") for i in (0, 1) for j in (4, 5)]
        extra += [names.index("c_y[delta_c]"), names.index("c_y[delta_f]")]
        m = no_lag & (p[:, extra] != 0).any(axis=1)
        if m.any():
            refuse(m, "lag_on", "lag_on = 1 with non-zero actuator-angle gains or output row "
                                "(no_lag has no actuator states)")


# --- a lossless dict / JSON form ------------------------------------------------------------
#: The groups of a Params and their classes (the dict form has one sub-dict each).
_GROUPS = {"vehicle": Vehicle, "actuators": Actuators, "ladrc": Ladrc,
           "reference": Reference, "disturbance": Disturbance}


def params_to_dict(params: Params) -> dict:
    """``params`` as plain JSON types: one sub-dict a group (every field, SI and radians),
    K as a 2x6 list of rows over :data:`layout.FEEDBACK_STATES`, delta_ff and x_ref as lists.

    Floats are kept exactly (JSON writes Python's shortest round-trip repr), so
    ``params_from_dict(params_to_dict(p)) == p``.
    """
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    out: dict = {}
    for name in _GROUPS:
        group = getattr(params, name)
        out[name] = {f.name: (list(v) if isinstance(v, tuple) else v)
                     for f in dataclasses.fields(group) for v in [getattr(group, f.name)]}
    out["K"] = [list(row) for row in params.K]
    out["delta_ff"] = list(params.delta_ff)
    out["x_ref"] = list(params.x_ref)
    return out


def params_from_dict(data: dict, where: str = "params") -> Params:
    """The Params a :func:`params_to_dict` dict describes; fields left out take their
    defaults, unknown ones are refused by name (a misspelt field never passes silently)."""
    if not isinstance(data, dict):
        raise ParameterError(where, data, "a dict with the groups of a Params")
    known = set(_GROUPS) | {"K", "delta_ff", "x_ref"}
    extra = sorted(set(data) - known)
    if extra:
        raise ParameterError(f"{where}.{extra[0]}", data[extra[0]],
                             f"one of the keys {sorted(known)}")
    kwargs: dict = {}
    for name, cls in _GROUPS.items():
        if name not in data:
            continue
        group = data[name]
        if not isinstance(group, dict):
            raise ParameterError(f"{where}.{name}", group, f"a dict of {cls.__name__} fields")
        fields = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(group) - fields)
        if bad:
            raise ParameterError(f"{where}.{name}.{bad[0]}", group[bad[0]],
                                 f"one of the {cls.__name__} fields {sorted(fields)}")
        kwargs[name] = cls(**{k: (tuple(v) if isinstance(v, list) else v)
                              for k, v in group.items()})
    for name in ("K", "delta_ff", "x_ref"):
        if name in data:
            kwargs[name] = data[name]
    return Params(**kwargs)
