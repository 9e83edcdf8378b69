"""The paper's simulation scenarios (docs/model.md §9) as importable functions.

All start from rest with the actuators at zero (no trim feed-forward: gravity acts from
t = 0), x0 = [z = 0.05 m, 0, 0, 0], t in [0, 2] s, dt = 1e-4 s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from ..runtime.run_config import RunConfig
from ..control import controllers as C
from ..control.controllers import pole_placement_gain
from ..base.errors import SimulationDiverged
from ..base.paper import PAPER_POLES
from ..model.params import Actuators, Disturbance, Params, Reference, Vehicle

X0 = (0.05, 0.0, 0.0, 0.0)
T_FINAL = 2.0
DT = 1.0e-4


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One simulation: parameters, initial state and horizon."""

    name: str
    params: Params
    x0: tuple = X0
    t_final: float = T_FINAL
    dt: float = DT
    description: str = ""
    #: the design it runs (a controller's name) and, if any, the variant of its inputs
    #: ("dist": the pulse disturbance): what reports group by, never parsed out of ``name``
    design: str = ""
    variant: str = ""
    profile: object = None
    """None, or the :class:`hssv_casadi.model.profiles.KnotTable` the run flies (docs/envelope.md)."""
    sensors: object = None
    """None (ideal sensors), or the :class:`hssv_casadi.model.sensors.SensorSuite` a sampled
    controller reads (docs/sensors.md; ``hssv simulate`` designs its Kalman filter)."""
    noise_seed: int = 0
    """The sensor noise's seed."""

    def run_config(self, **options) -> RunConfig:
        """The scenario's run (x0, horizon, step, profile) as a
        :class:`~hssv_casadi.runtime.run_config.RunConfig`, with ``options`` (its other
        fields: record_every, cavity_memory, ...) on top."""
        return RunConfig.of(RunConfig(x0=tuple(self.x0), t_final=self.t_final, dt=self.dt,
                                      profile=self.profile), **options)


@dataclass(frozen=True)
class Outcome:
    """A scenario's result: the trajectory (partial if it diverged) and the metrics."""

    scenario: Scenario
    result: object               # SimResult or None
    diverged: SimulationDiverged | None = None
    summary: dict = field(default_factory=dict)


def run(scenario: Scenario, model) -> Outcome:
    """Simulate a scenario; a divergence is reported in the outcome, not raised."""
    try:
        res = model.simulate(scenario.params, scenario.run_config())
    except SimulationDiverged as exc:
        res = exc.partial
        summary = dict(res.summary) if res is not None else {}
        summary["diverged_at_s"] = exc.time_s
        return Outcome(scenario, res, exc, summary)
    summary = dict(res.summary)
    summary["diverged_at_s"] = None
    return Outcome(scenario, res, None, summary)


def pole_placement(mode: str = "limited", vehicle: Vehicle | None = None,
                   method: str = "robust") -> Scenario:
    """Figures 2-4: the pole-placement loop alone (named ``pp_<mode>`` for the robust design,
    ``pp-yt_<mode>`` for scipy's YT, the gain of docs/model.md's independent check)."""
    K = pole_placement_gain(vehicle, method=method)
    params = Params(vehicle=vehicle or Vehicle(), actuators=Actuators(mode=mode), K=K)
    prefix = "pp" if method == "robust" else f"pp-{method.lower()}"
    return Scenario(name=f"{prefix}_{mode}", params=params,
                    description=f"pole placement ({method}, poles {PAPER_POLES}), "
                                f"{mode} actuators", design=prefix)


# --- LADRC scenarios (Figures 10-18) and the design comparison ----------------------------
#: Figures 16-18: a pulse on w' of 10 m/s^2 (about 1 g) on [1.0 s, 1.1 s): by itself it would
#: add 1 m/s to w, about 60 % of the planing onset (1.64 m/s). Chosen here (the paper is
#: silent); docs/ladrc.md.
DISTURBANCE = Disturbance(amplitude=10.0, start=1.0, width=0.1)
#: Figure 11: the reference of the depth LADRC (Y = z [m]) steps by 0.05 m at t = 1 s (the
#: paper's "unit step" is in units of its own Y; a 1 m depth step is not a small-signal test).
STEP_REFERENCE = Reference(step=0.05, step_time=1.0)
#: Figure 12: a sinusoidal depth reference, 0.02 m at 2 rad/s (a third of omega_c = 6 rad/s).
SIN_REFERENCE = Reference(sin_amp=0.02, sin_omega=2.0)


def controller_scenario(controller, mode: str = "limited", *, disturbance=None,
                        reference=None, vehicle: Vehicle | None = None, name: str | None = None,
                        description: str = "", variant: str = "") -> Scenario:
    """A scenario for a :class:`hssv_casadi.control.controllers.Controller`."""
    params = Params(vehicle=vehicle or Vehicle(), actuators=Actuators(mode=mode),
                    K=controller.K, ladrc=controller.ladrc,
                    disturbance=disturbance or Disturbance(), reference=reference or Reference(),
                    delta_ff=tuple(getattr(controller, "delta_ff", (0.0, 0.0))),
                    x_ref=tuple(getattr(controller, "x_ref", (0.0,) * 6)),
                    anti_windup=tuple(map(tuple, getattr(controller, "anti_windup",
                                                         ((0.0,) * 4, (0.0,) * 4)))))
    return Scenario(name=name or f"{controller.name}_{mode}", params=params,
                    description=description or f"{controller.description}, {mode} actuators",
                    design=controller.name, variant=variant)


def design_comparison(vehicle: Vehicle | None = None, disturbance=None) -> list[Scenario]:
    """The headline runs: every design x (ideal, limited) x (r = 0, the pulse disturbance)."""
    designs = [C.pole_placement(vehicle), C.ladrc(vehicle), C.pole_placement_slow(vehicle),
               C.lqr_rate(vehicle), C.ladrc(vehicle, preset="paper"),
               C.ladrc(vehicle, preset="paper-model-b"), C.saturation_lmi(vehicle),
               C.ladrc_anti_windup(vehicle)]
    out = []
    for c in designs:
        for variant, dist in (("", Disturbance()), ("dist", disturbance or DISTURBANCE)):
            for mode in ("ideal", "limited"):
                suffix = f"_{variant}" if variant else ""
                out.append(controller_scenario(c, mode, disturbance=dist, vehicle=vehicle,
                                               name=f"{c.name}{suffix}_{mode}",
                                               variant=variant))
    return out


#: Pulse amplitudes [m/s^2] tried by :func:`largest_pulse_survived`.
PULSE_GRID = tuple(float(a) for a in range(5, 85, 5))


def largest_pulse_survived(controller, model, grid=PULSE_GRID, mode: str = "limited"):
    """The largest pulse amplitude of ``grid`` (at DISTURBANCE's start and width) for which
    the loop does not diverge, stopping at the first divergence; None if the first fails."""
    best = None
    for amp in grid:
        dist = dataclasses.replace(DISTURBANCE, amplitude=float(amp))
        if run(controller_scenario(controller, mode, disturbance=dist), model).diverged:
            break
        best = float(amp)
    return best


def off_design_speed(controller, V: float, mode: str = "limited") -> Scenario:
    """The controller as designed (at the default vehicle) flying at speed V [m/s]."""
    return controller_scenario(controller, mode, vehicle=Vehicle(V=V),
                               name=f"{controller.name}_V{V:g}_{mode}")
