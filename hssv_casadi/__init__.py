"""hssv_casadi: compiled CasADi models and controllers for the high-speed supercavitating vehicle.

The public API (everything else is reachable through its module, but may move):

>>> import hssv_casadi as hc
>>> K = hc.pole_placement_gain()              # robust placement of the paper's poles
>>> res = hc.simulate(hc.Params(K=K, actuators=hc.Actuators(mode="ideal")), t_final=0.5)
>>> res.z.shape, res.summary["actuator_mode"]    # named arrays (SI, radians), metrics
((5001,), 'ideal')
>>> A, B = hc.plant_jacobians(hc.Params())   # exact CasADi Jacobians at level flight
>>> A.shape, B.shape
((4, 4), (4, 2))
"""

from . import moved
from .analysis.linear.linearize import linearize, plant_jacobians
from .analysis.linear.minimal import plant_transfer
from .analysis.design.placement import robust_place
from .analysis.linear.trim import trim
from .control.controllers import pole_placement_gain
from .base.errors import (DesignNotAccepted, HssvError, LibraryError, LureError,
                          NoStabilisingSolution, ParameterError, PlacementError, SectorError,
                          SimulationDiverged)
from .model.functions import BuildOptions, plant_rhs
from .model.params import Actuators, Disturbance, Ladrc, Params, Reference, Vehicle
from .runtime import load_batch, load_compiled, simulate
from .runtime.saved_runs import load_run, save_run

moved.install()


def __getattr__(name: str):
    """An old top-level module as an attribute (``hc.controllers``): imported from its new
    place with a DeprecationWarning, as ``import hssv_casadi.controllers`` is."""
    if f"hssv_casadi.{name}" in moved.MOVED:
        import importlib   # optional: only for a moved name, at first use

        return importlib.import_module(f"hssv_casadi.{name}")
    raise AttributeError(f"module 'hssv_casadi' has no attribute {name!r}")


__all__ = [
    # parameters
    "Params", "Vehicle", "Actuators", "Ladrc", "Reference", "Disturbance",
    # the model and its compiled library
    "BuildOptions", "plant_rhs", "load_compiled", "load_batch", "simulate",
    # saved runs
    "save_run", "load_run",
    # analysis and design
    "linearize", "plant_jacobians", "plant_transfer", "trim", "robust_place",
    "pole_placement_gain",
    # errors
    "HssvError", "ParameterError", "LibraryError", "SimulationDiverged", "LureError",
    "SectorError", "PlacementError", "DesignNotAccepted", "NoStabilisingSolution",
]
