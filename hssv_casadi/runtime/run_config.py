"""One run configuration (Drake's ``SimulatorConfig`` is the model): what a closed-loop run
does, apart from the loop's parameters, with its defaults in one place. The single run, the
batch, sweeps, the MPC loop and the CLI take a :class:`RunConfig` (or its fields as keyword
arguments, which override the given config's), so a new run option is one field here."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ..base import validation
from ..base.errors import ParameterError
from ..model.params import ACTUATOR_MODES, Params
from .checks import step_count

#: The paper's start: 5 cm of depth offset, the rest at zero [z, w, q, theta].
DEFAULT_X0 = (0.05, 0.0, 0.0, 0.0)


@dataclass(frozen=True, kw_only=True)
class RunConfig:
    """What one run does: where it starts, how long, the step, what it records and which
    model options it flies.

    Parameters
    ----------
    x0 : sequence of float
        The 4 plant states [z, w, q, theta] (servos and observer at zero) or the loop's full
        state [m, m/s, rad/s, rad, ...]. A batch takes one row a run instead.
    t_final : float
        End time [s], > ``t0``.
    dt : float
        RK4 step [s], > 0; must divide ``t_final - t0`` and resolve the fastest mode.
    t0 : float
        Start time [s].
    record_every : int
        Keep every k-th step of a single run's trajectory (k divides the number of steps).
    bounds : dict or None
        State name -> sane bound on |x| overriding the defaults (divergence detection).
    profile : Profile, KnotTable, dict or None
        Speed, cavitation-number and depth profiles (docs/envelope.md); None: constant.
    locate_switches : bool
        Split RK4 steps at jumps and corners of the right-hand side (docs/envelope.md §4).
    cavity_memory : bool
        The immersion from the cavity laid down one delay L/V earlier (docs/envelope.md §5).
    servos : str or None
        Override of the loop's servo mode (one of ``ACTUATOR_MODES``); None keeps the
        ``Params``' own (``Params.actuators.mode``).
    """

    x0: tuple = DEFAULT_X0
    t_final: float = 2.0
    dt: float = 1.0e-4
    t0: float = 0.0
    record_every: int = 1
    bounds: dict | None = None
    profile: object = None
    locate_switches: bool = False
    cavity_memory: bool = False
    servos: str | None = None

    def __post_init__(self) -> None:
        # the same checks, and messages, as every run path (runtime.checks); x0 and the
        # bounds' names are checked against the loop's states when it runs
        step_count(self.dt, self.t_final, self.t0)
        validation.integer("record_every", self.record_every, lo=1)
        validation.flag("locate_switches", self.locate_switches)
        validation.flag("cavity_memory", self.cavity_memory)
        if self.bounds is not None and not isinstance(self.bounds, dict):
            raise ParameterError("bounds", self.bounds, "a dict of state name -> bound")
        if self.servos is not None and self.servos not in ACTUATOR_MODES:
            raise ParameterError("servos", self.servos, f"None or one of {ACTUATOR_MODES}")
        if isinstance(self.x0, (str, bytes)):
            raise ParameterError("x0", self.x0, "a sequence of initial states")

    @classmethod
    def of(cls, config: "RunConfig | None" = None, **overrides) -> "RunConfig":
        """``config`` (default: the defaults) with ``overrides`` (field name -> value); an
        unknown name is refused by name, before any work."""
        if config is not None and not isinstance(config, cls):
            raise ParameterError("config", config, "a RunConfig or None")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ParameterError("run option", unknown[0], f"one of {sorted(names)}")
        base = config or cls()
        return dataclasses.replace(base, **overrides) if overrides else base

    def params_for(self, params: Params) -> Params:
        """``params`` with this config's servo mode (unchanged when ``servos`` is None)."""
        if self.servos is None or params.actuators.mode == self.servos:
            return params
        return dataclasses.replace(params, actuators=dataclasses.replace(params.actuators,
                                                                         mode=self.servos))


__all__ = ["RunConfig", "DEFAULT_X0"]
