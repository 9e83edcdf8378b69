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
from ..model.sensors import SensorSuite
from .checks import step_count
from .sampled import SampledController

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
    sensors : SensorSuite or None
        What a sampled controller measures (docs/sensors.md); None (the default): ideal
        sensors, no sensor model at all (the continuous loops, bit for bit).
    controller : SampledController or None
        The sampled controller (``hssv_ctrl_<kind>``, its parameters and rate), flown with
        ``sensors``; None: the continuous controller of the ``Params``.
    noise_seed : int
        The sensor noise's seed (the Philox key's first word, docs/sensors.md §3).
    noise_run : int
        The run's index (the key's second word); a batch numbers its runs from it.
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
    sensors: SensorSuite | None = None
    controller: SampledController | None = None
    noise_seed: int = 0
    noise_run: int = 0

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
        if self.sensors is not None and not isinstance(self.sensors, SensorSuite):
            raise ParameterError("sensors", self.sensors, "None or a SensorSuite")
        if self.controller is not None and not isinstance(self.controller, SampledController):
            raise ParameterError("controller", self.controller, "None or a SampledController")
        if (self.sensors is None) != (self.controller is None):
            raise ParameterError("sensors" if self.sensors is None else "controller", None,
                                 "sensors and a sampled controller together (a sampled "
                                 "controller reads the suite; the continuous controllers "
                                 "read the true state)")
        for name in ("noise_seed", "noise_run"):
            validation.integer(name, getattr(self, name), lo=0, hi=2**63 - 1)

    @property
    def sampled(self) -> bool:
        """True when the run flies a sampled controller on a sensor suite."""
        return self.controller is not None

    def refuse_sampled(self, where: str) -> None:
        """Refuse the sampled-controller fields on a path that cannot fly them (by name)."""
        if self.sensors is not None:
            raise ParameterError("sensors", self.sensors.name or "a SensorSuite",
                                 f"None: {where} does not fly sensors and a sampled "
                                 f"controller yet")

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
