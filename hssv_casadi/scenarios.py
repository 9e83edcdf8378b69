"""The paper's simulation scenarios (MODEL.md section 9) as importable functions.

All start from rest with the actuators at zero (no trim feed-forward: gravity acts from
t = 0), x0 = [z = 0.05 m, 0, 0, 0], t in [0, 2] s, dt = 1e-4 s.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from .analysis.linearize import plant_jacobians
from .analysis.placement import PAPER_POLES, PLACEMENT_METHODS, place_scipy, robust_place
from .errors import ParameterError, SimulationDiverged
from .params import Actuators, Params, Vehicle

X0 = (0.05, 0.0, 0.0, 0.0)
T_FINAL = 2.0
DT = 1.0e-4


def pole_placement_gain(vehicle: Vehicle | None = None, poles=PAPER_POLES,
                        method: str = "robust") -> np.ndarray:
    """K (2x4, delta = +K x) placing ``poles`` on the plant linearised at level flight.

    ``method``: "robust" (the minimum-kappa_F design of
    :func:`hssv_casadi.analysis.placement.robust_place`, the default), or scipy's "YT" or
    "KNV0" (the baselines).
    """
    if method not in PLACEMENT_METHODS:
        raise ParameterError("method", method, f"one of {PLACEMENT_METHODS}")
    A, B = plant_jacobians(Params(vehicle=vehicle or Vehicle()))
    if method == "robust":
        return np.array(robust_place(A, B, poles).K)
    K, _ = place_scipy(A, B, poles, method=method)
    return K


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One simulation: parameters, initial state and horizon."""

    name: str
    params: Params
    x0: tuple = X0
    t_final: float = T_FINAL
    dt: float = DT
    description: str = ""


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
        res = model.simulate(scenario.params, x0=scenario.x0, t_final=scenario.t_final,
                             dt=scenario.dt)
    except SimulationDiverged as exc:
        res = exc.partial
        summary = dict(res.summary) if res is not None else {}
        summary["diverged_at_s"] = exc.time_s
        return Outcome(scenario, res, exc, summary)
    summary = dict(res.summary)
    summary["diverged_at_s"] = None
    return Outcome(scenario, res, None, summary)


def pole_placement(mode: str = "limited", vehicle: Vehicle | None = None) -> Scenario:
    """Figures 2-4: the pole-placement loop alone."""
    K = pole_placement_gain(vehicle)
    params = Params(vehicle=vehicle or Vehicle(), actuators=Actuators(mode=mode), K=K)
    return Scenario(name=f"pp_{mode}", params=params,
                    description=f"pole placement (YT, poles {PAPER_POLES}), {mode} actuators")


def with_actuators(s: Scenario, mode: str) -> Scenario:
    return dataclasses.replace(s, name=s.name.rsplit("_", 1)[0] + f"_{mode}",
                               params=dataclasses.replace(s.params, actuators=Actuators(mode=mode)))
