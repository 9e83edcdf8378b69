"""The space a worst-case search explores (docs/falsification.md §1): the +-10 % box of the
Monte Carlo's plant parameters, optionally the servos' bandwidth and limits, the start and a
pulse disturbance; each point a unit-cube coordinate, decoded to one run's Params and start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..base import vectors as layout
from ..base.errors import ParameterError
from ..model.params import Params
from ..sweeps.editing import apply_sample
from ..sweeps.names import base_value, relative_range
from .monte_carlo import MC_PARAMETERS

#: Servo fields the search may vary, relative to the design's servos (``servo_rel``).
SERVO_PARAMETERS: tuple[str, ...] = ("actuators.omega", "actuators.delta_max",
                                     "actuators.rate_max")
#: The start's range when the search varies it: z0 [m], w0 [m/s] (q0, theta0 stay at the
#: base start). +-10 cm and +-0.5 m/s: twice the paper's 5 cm step, a third of the nominal
#: planing onset (1.64 m/s).
START_RANGES: dict[str, tuple[float, float]] = {"x0.z": (-0.10, 0.10), "x0.w": (-0.5, 0.5)}
#: The pulse on w' when the search varies it: amplitude [m/s^2], start [s], width [s]. The
#: default LADRC survives a 35 m/s^2 pulse of 0.05 s (README); the box reaches 20 m/s^2 for
#: up to 0.1 s (twice the impulse), starting in the first second of the run.
PULSE_RANGES: dict[str, tuple[float, float]] = {"disturbance.amplitude": (-20.0, 20.0),
                                                "disturbance.start": (0.0, 1.0),
                                                "disturbance.width": (0.0, 0.1)}


@dataclass(frozen=True)
class SearchSpace:
    """A box of named run settings around a design's Params.

    Attributes
    ----------
    base : Params
        The design flown (its gain designed at the nominal vehicle), the box's centre.
    names : tuple of str
        The varied settings (sweep names: ``"vehicle.m"``, ``"x0.z"``, ...).
    low, high : tuple of float
        Each setting's range (SI).
    x0 : tuple of float
        The plant start [z, w, q, theta] the ``x0.*`` settings override.
    """

    base: Params
    names: tuple[str, ...]
    low: tuple[float, ...]
    high: tuple[float, ...]
    x0: tuple[float, ...] = (0.05, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not isinstance(self.base, Params):
            raise ParameterError("space.base", self.base, "a hssv_casadi.Params")
        if not (len(self.names) == len(self.low) == len(self.high) >= 1):
            raise ParameterError("space.names", self.names, "one low and high a name, >= 1")
        for n, lo, hi in zip(self.names, self.low, self.high):
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
                raise ParameterError(f"space[{n!r}]", (lo, hi), "finite low <= high")
        if len(self.x0) != len(layout.PLANT_STATES):
            raise ParameterError("space.x0", self.x0, "the 4 plant states [z, w, q, theta]")

    @property
    def dim(self) -> int:
        """The number of varied settings."""
        return len(self.names)

    def decode(self, u) -> np.ndarray:
        """(n, dim) settings (SI) of unit-cube points ``u`` (n, dim), clipped to [0, 1]."""
        u = np.clip(np.atleast_2d(np.asarray(u, float)), 0.0, 1.0)
        if u.shape[1] != self.dim:
            raise ParameterError("u", f"shape {u.shape}", f"(n, {self.dim}) unit-cube points")
        lo, hi = np.array(self.low), np.array(self.high)
        return lo + u * (hi - lo)

    def runs(self, values: np.ndarray) -> tuple[list[Params], np.ndarray]:
        """The Params and closed-loop starts of the settings ``values`` (n, dim)."""
        cl = layout.cl_states(self.base.ladrc.order)
        x_base = np.zeros(len(cl))
        x_base[:len(self.x0)] = self.x0
        params, starts = [], []
        for row in np.atleast_2d(values):
            p, x = apply_sample(self.base, x_base, self.names, row)
            params.append(p)
            starts.append(x)
        return params, np.vstack(starts)

    def as_dict(self, row) -> dict[str, float]:
        """One run's settings by name (SI)."""
        return {n: float(v) for n, v in zip(self.names, row)}

    def deviations(self, row) -> dict[str, float]:
        """One run's settings as deviations from the base [%] (parameters of the base; the
        start and pulse have no base value to be relative to and are left out)."""
        out = {}
        for n, v in zip(self.names, row):
            if n.startswith(("x0.", "disturbance.")):
                continue
            ref = base_value(self.base, n)
            out[n] = 100.0 * (float(v) / ref - 1.0)
        return out


def search_space(base: Params, rel: float = 0.10, *, servo_rel: float | None = None,
                 starts: bool = False, pulse: bool = False,
                 x0=(0.05, 0.0, 0.0, 0.0)) -> SearchSpace:
    """The box: +-``rel`` of :data:`~hssv_casadi.studies.monte_carlo.MC_PARAMETERS` around
    ``base`` (as the Monte Carlo samples it), +-``servo_rel`` of the servos' bandwidth and
    limits (None: not varied), the start (:data:`START_RANGES`) and the pulse
    (:data:`PULSE_RANGES`) when asked.

    Parameters
    ----------
    base : Params
        The design flown.
    rel : float, optional
        The plant box's half-width, a fraction in (0, 1).
    servo_rel : float, optional
        The servo box's half-width, a fraction in (0, 1), or None.
    starts, pulse : bool, optional
        Vary the start's z0 and w0 / the pulse disturbance.
    x0 : sequence of float, optional
        The plant start [m, m/s, rad/s, rad] (the ``x0.*`` settings override z0 and w0).

    Returns
    -------
    SearchSpace
        The box.

    Raises
    ------
    ParameterError
        A fraction outside (0, 1).
    """
    for name, v in (("rel", rel), ("servo_rel", servo_rel)):
        if v is None and name == "servo_rel":
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 < v < 1.0:
            raise ParameterError(name, v, "a fraction in (0, 1)")
    names, lo, hi = [], [], []
    groups = [(MC_PARAMETERS, rel)] + ([(SERVO_PARAMETERS, servo_rel)] if servo_rel else [])
    for group, r in groups:
        for n in group:
            a, b = relative_range(base, n, r)
            names.append(n)
            lo.append(a)
            hi.append(b)
    for flag, ranges in ((starts, START_RANGES), (pulse, PULSE_RANGES)):
        if flag:
            for n, (a, b) in ranges.items():
                names.append(n)
                lo.append(a)
                hi.append(b)
    return SearchSpace(base=base, names=tuple(names), low=tuple(lo), high=tuple(hi),
                       x0=tuple(float(v) for v in x0))
