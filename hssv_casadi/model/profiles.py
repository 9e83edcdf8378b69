"""Speed, cavitation-number and depth profiles, and the knot tables the compiled loops fly.

A :class:`Profile` is up to three piecewise-linear tables of (t, value) knots: the speed V(t)
[m/s], the cavitation number sigma(t) [-] and the depth set point z_ref(t) [m] of the state
feedback (``Params.x_ref[z]``). Before its first knot a table holds its first value, after its
last knot its last one; a table left empty keeps the value of the :class:`Params` flown.

What the compiled loops take is a :class:`KnotTable`: the whole raw parameter vector at knot
times, interpolated linearly in time at every RK4 stage (docs/envelope.md §1). A profile
becomes a knot table by :func:`knot_table` (the controller flown unchanged) or by
:mod:`hssv_casadi.control.scheduling` (the controller's gains, b and trim interpolated on a
(V, sigma) design grid along the profile). Every value is checked against the model's domain
(a real cavity longer than the body, V > 0) before any run; a bad one raises
:class:`~hssv_casadi.base.errors.ParameterError` naming the table, the knot and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..base.errors import ParameterError
from .params import Params, Vehicle

#: Most knots of one table of a :class:`Profile`.
MAX_PROFILE_KNOTS = 32
#: Most rows of a :class:`KnotTable` (a profile's knots plus a schedule's grid crossings).
MAX_TABLE_KNOTS = 256
#: Points checked inside each sigma segment (between knots the cavity must stay real too).
SIGMA_CHECKS_PER_SEGMENT = 64
TABLES = ("speed", "sigma", "depth")


def _table(name: str, value) -> tuple[tuple[float, float], ...]:
    """A (t, value) table from "T:V,T:V", a sequence of pairs, or a dict {t: v}."""
    if value is None or (isinstance(value, tuple) and not value):
        return ()
    if isinstance(value, str):
        pairs = []
        for item in value.split(","):
            item = item.strip()
            if not item:
                continue
            parts = item.split(":")
            if len(parts) != 2:
                raise ParameterError(f"profile.{name}", value,
                                     "knots T:VALUE separated by commas, e.g. 0:50,5:100")
            pairs.append(parts)
        value = pairs
    elif isinstance(value, dict):
        value = list(value.items())
    try:
        rows = [(float(t), float(v)) for t, v in value]
    except (TypeError, ValueError):
        raise ParameterError(f"profile.{name}", value,
                             "a sequence of (time [s], value) pairs") from None
    if not rows:
        raise ParameterError(f"profile.{name}", value, "at least one knot")
    if len(rows) > MAX_PROFILE_KNOTS:
        raise ParameterError(f"profile.{name}", f"{len(rows)} knots",
                             f"at most {MAX_PROFILE_KNOTS} knots")
    for i, (t, v) in enumerate(rows):
        if not (math.isfinite(t) and math.isfinite(v)):
            raise ParameterError(f"profile.{name}[{i}]", (t, v), "finite numbers")
        if t < 0.0:
            raise ParameterError(f"profile.{name}[{i}].t", t, "a time >= 0 [s]")
        if i and not t > rows[i - 1][0]:
            raise ParameterError(f"profile.{name}[{i}].t", t,
                                 f"strictly increasing knot times (> {rows[i - 1][0]:g} s)")
    return tuple(rows)


def interp(table, t: float) -> float:
    """The piecewise-linear value of ``table`` at ``t`` (held outside its knots), computed as
    the C loop computes it (codegen/scalar_loop.h)."""
    if len(table) == 1 or t <= table[0][0]:
        return table[0][1]
    if t >= table[-1][0]:
        return table[-1][1]
    for (t0, v0), (t1, v1) in zip(table[:-1], table[1:]):
        if t < t1:
            return v0 if v0 == v1 else v0 + (v1 - v0) * ((t - t0) / (t1 - t0))
    return table[-1][1]


@dataclass(frozen=True, kw_only=True)
class Profile:
    """Piecewise-linear profiles of V [m/s], sigma [-] and the depth set point [m].

    Each table is a tuple of (t [s], value) with strictly increasing t >= 0, at most
    :data:`MAX_PROFILE_KNOTS` knots; accepted as "T:V,T:V,...", a list of pairs or a dict.

    Examples
    --------
    >>> p = Profile(speed="0:50,5:100")
    >>> p.speed_at(2.5, 75.0), p.sigma_at(2.5, 0.03)
    (75.0, 0.03)
    """

    speed: tuple = ()
    sigma: tuple = ()
    depth: tuple = ()

    def __post_init__(self) -> None:
        for name in TABLES:
            object.__setattr__(self, name, _table(name, getattr(self, name)))
        for i, (t, v) in enumerate(self.speed):
            if not v > 0.0:
                raise ParameterError(f"profile.speed[{i}]", v, "a speed > 0 [m/s]")
        for i, (t, v) in enumerate(self.sigma):
            if not v > 0.0:
                raise ParameterError(f"profile.sigma[{i}]", v, "a cavitation number > 0")

    @classmethod
    def from_dict(cls, table: dict, where: str = "[profile]") -> "Profile":
        """From a TOML ``[profile]`` table: keys speed, sigma, depth (strings or pair lists)."""
        if not isinstance(table, dict):
            raise ParameterError(where, table, f"a table with keys {TABLES}")
        for k in table:
            if k not in TABLES:
                raise ParameterError(f"{where}.{k}", table[k], f"one of the keys {TABLES}")
        return cls(**{k: table[k] for k in TABLES if k in table})

    @property
    def active(self) -> bool:
        """Whether any of the three tables (speed, sigma, depth) has knots."""
        return bool(self.speed or self.sigma or self.depth)

    def times(self) -> tuple[float, ...]:
        """Every knot time of the three tables, sorted, without repeats."""
        return tuple(sorted({t for name in TABLES for t, _ in getattr(self, name)}))

    def speed_at(self, t: float, default: float) -> float:
        """The speed at time ``t`` [s]: the table's piecewise-linear value, else ``default``.

        Parameters
        ----------
        t : float
            Time [s] (the value is held outside the knots).
        default : float
            The speed [m/s] when the profile has no speed table.

        Returns
        -------
        float
            V [m/s].
        """
        return interp(self.speed, t) if self.speed else default

    def sigma_at(self, t: float, default: float) -> float:
        """The cavitation number at time ``t`` [s]: the table's value, else ``default``.

        Parameters
        ----------
        t : float
            Time [s] (the value is held outside the knots).
        default : float
            The cavitation number [-] when the profile has no sigma table.

        Returns
        -------
        float
            sigma [-].
        """
        return interp(self.sigma, t) if self.sigma else default

    def depth_at(self, t: float, default: float) -> float:
        """The depth set point at time ``t`` [s]: the table's value, else ``default``.

        Parameters
        ----------
        t : float
            Time [s] (the value is held outside the knots).
        default : float
            The depth set point [m] when the profile has no depth table.

        Returns
        -------
        float
            The depth set point [m], positive down.
        """
        return interp(self.depth, t) if self.depth else default

    def start(self, vehicle: Vehicle) -> Vehicle:
        """The vehicle at the profile's first point (t = 0 and before)."""
        return dataclasses.replace(vehicle, V=self.speed_at(0.0, vehicle.V),
                                   sigma=self.sigma_at(0.0, vehicle.sigma))

    def check(self, vehicle: Vehicle) -> None:
        """Refuse, by name, a profile that leaves the model's domain for ``vehicle``: a sigma
        with no real cavity longer than the body (checked at every knot and at
        :data:`SIGMA_CHECKS_PER_SEGMENT` points between knots), or with the body outside it."""
        ts = sorted(set(self.times()) | {0.0})
        samples = []
        for a, b in zip(ts[:-1], ts[1:]):
            samples += list(np.linspace(a, b, SIGMA_CHECKS_PER_SEGMENT + 1)[:-1])
        samples.append(ts[-1])
        for t in samples:
            V, s = self.speed_at(t, vehicle.V), self.sigma_at(t, vehicle.sigma)
            try:
                Vehicle(**{**_vehicle_fields(vehicle), "V": V, "sigma": s})
            except ParameterError as exc:
                table = "sigma" if self.sigma else "speed"
                raise ParameterError(f"profile.{table} at t = {t:.6g} s",
                                     f"V = {V:.6g} m/s, sigma = {s:.6g}",
                                     f"a vehicle inside the model's domain ({exc})") from None

    def as_dict(self) -> dict:
        """The tables as lists of [t, value] (for summaries and files)."""
        return {name: [list(k) for k in getattr(self, name)] for name in TABLES
                if getattr(self, name)}


def _vehicle_fields(v: Vehicle) -> dict:
    return {f.name: getattr(v, f.name) for f in dataclasses.fields(v)}


def params_at(params: Params, profile: Profile, t: float) -> Params:
    """``params`` with V, sigma and the depth set point of ``profile`` at time ``t``."""
    v = params.vehicle
    vehicle = dataclasses.replace(v, V=profile.speed_at(t, v.V),
                                  sigma=profile.sigma_at(t, v.sigma))
    x_ref = list(params.x_ref)
    x_ref[0] = profile.depth_at(t, x_ref[0])
    return dataclasses.replace(params, vehicle=vehicle, x_ref=x_ref)


@dataclass(frozen=True)
class KnotTable:
    """The raw parameter vector at knot times, interpolated linearly in time by the C loops.

    Attributes
    ----------
    times : (n,) strictly increasing knot times [s]
    params : n :class:`Params`, the parameters at each knot
    profile : the :class:`Profile` the table was built from (for summaries), or None
    schedule : "none" (the controller flown unchanged) or "grid" (scheduled), for summaries
    """

    times: tuple
    params: tuple
    profile: Profile | None = None
    schedule: str = "none"

    def __post_init__(self) -> None:
        times = tuple(float(t) for t in self.times)
        params = tuple(self.params)
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "params", params)
        if not 1 <= len(times) <= MAX_TABLE_KNOTS:
            raise ParameterError("knot table", f"{len(times)} knots",
                                 f"1 to {MAX_TABLE_KNOTS} knots")
        if len(params) != len(times):
            raise ParameterError("knot table", f"{len(params)} parameter sets",
                                 f"one per knot time ({len(times)})")
        for i, t in enumerate(times):
            if not math.isfinite(t) or (i and not t > times[i - 1]):
                raise ParameterError(f"knot table times[{i}]", t,
                                     "finite, strictly increasing times [s]")
        for i, p in enumerate(params):
            if not isinstance(p, Params):
                raise ParameterError(f"knot table params[{i}]", p, "a hssv_casadi.Params")
        first = params[0]
        for i, p in enumerate(params[1:], 1):
            # what the step reads once per step, or the structure, must not vary along a run
            for name in ("actuators", "reference", "disturbance"):
                if getattr(p, name) != getattr(first, name):
                    raise ParameterError(f"knot table params[{i}].{name}", getattr(p, name),
                                         f"the same {name} at every knot")
            if p.ladrc.order != first.ladrc.order or p.ladrc.enabled != first.ladrc.enabled:
                raise ParameterError(f"knot table params[{i}].ladrc", p.ladrc,
                                     "the same LADRC order and on/off at every knot")
            if p.vehicle.convention != first.vehicle.convention:
                raise ParameterError(f"knot table params[{i}].vehicle.convention",
                                     p.vehicle.convention, "one convention at every knot")

    def vectors(self) -> np.ndarray:
        """(n, N_PARAMS) raw parameter vectors, one a knot."""
        return np.vstack([p.to_vector() for p in self.params])

    @property
    def constant(self) -> bool:
        """Every knot holds the same raw vector: the run is the constant-parameter run."""
        v = self.vectors()
        return bool(np.all(v == v[0]))

    def speed(self) -> np.ndarray:
        """The speed V [m/s] at each knot, (n,)."""
        return np.array([p.vehicle.V for p in self.params])

    def sigma(self) -> np.ndarray:
        """The cavitation number sigma [-] at each knot, (n,)."""
        return np.array([p.vehicle.sigma for p in self.params])

    def describe(self) -> dict:
        """What a summary records: the profile's tables, the schedule and the knot count."""
        out = {"schedule": self.schedule, "n_knots": len(self.times)}
        if self.profile is not None:
            out.update(self.profile.as_dict())
        return out


def knot_table(params: Params, profile: Profile) -> KnotTable:
    """The knot table of ``params`` flown along ``profile`` unchanged (V, sigma and the depth
    set point follow the profile; gains, b and the feed-forward stay as in ``params``)."""
    if not isinstance(profile, Profile):
        raise ParameterError("profile", profile, "a hssv_casadi.model.profiles.Profile")
    if profile.depth and params.ladrc.enabled:
        raise ParameterError("profile.depth", profile.depth,
                             "no depth profile with the LADRC on (its depth reference is "
                             "Reference.step / sin_amp)")
    profile.check(params.vehicle)
    times = profile.times() or (0.0,)
    return KnotTable(times, tuple(params_at(params, profile, t) for t in times), profile)


def as_knot_table(params: Params, profile) -> KnotTable | None:
    """None (no profile), or the :class:`KnotTable` of ``profile`` (a Profile, a KnotTable,
    or a dict of tables) for ``params``."""
    if profile is None:
        return None
    if isinstance(profile, KnotTable):
        return profile
    if isinstance(profile, dict):
        profile = Profile.from_dict(profile, "profile")
    if not isinstance(profile, Profile):
        raise ParameterError("profile", profile, "a Profile, a KnotTable, a dict of tables "
                                                 "or None")
    if not profile.active:
        return None
    return knot_table(params, profile)


def check_table(table: KnotTable, params: Params, ladrc_order: int) -> None:
    """A knot table the loop can fly with ``params``: the library's LADRC order at every knot,
    and the actuators and LADRC order of ``params`` (the step checks read those)."""
    for i, p in enumerate(table.params):
        if p.ladrc.order != ladrc_order:
            raise ParameterError(f"knot table params[{i}].ladrc.order", p.ladrc.order,
                                 f"{ladrc_order}, the library's order")
    first = table.params[0]
    if first.actuators != params.actuators or first.ladrc.order != params.ladrc.order:
        raise ParameterError("profile", "a knot table", "the actuators and LADRC order of "
                                                        "params at its knots")
