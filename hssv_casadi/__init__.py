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

#: public name -> the module that defines it. The names are imported at first use (PEP 562),
#: so that ``import hssv_casadi`` (and the ``hssv`` command's start, docs/architecture.md
#: "A CLI that starts at once") does not pay for python-control, scipy.signal, cvxpy or
#: matplotlib; ``from hssv_casadi import Params`` and ``hc.Params`` work as before.
_PUBLIC: dict[str, str] = {
    "linearize": "analysis.linear.linearize", "plant_jacobians": "analysis.linear.linearize",
    "plant_transfer": "analysis.linear.minimal", "robust_place": "analysis.design.placement",
    "trim": "analysis.linear.trim", "pole_placement_gain": "control.controllers",
    **{name: "base.errors" for name in (
        "DesignNotAccepted", "HssvError", "LibraryError", "LureError", "NoStabilisingSolution",
        "ParameterError", "PlacementError", "SectorError", "SimulationDiverged")},
    "BuildOptions": "model.functions", "plant_rhs": "model.functions",
    **{name: "model.params" for name in (
        "Actuators", "Disturbance", "Ladrc", "Params", "Reference", "Vehicle")},
    "load_batch": "runtime", "load_compiled": "runtime", "simulate": "runtime",
    "load_run": "runtime.saved_runs", "save_run": "runtime.saved_runs",
}

moved.install()


def __getattr__(name: str):
    """A public name, imported from its module at first use; an old top-level module as an
    attribute (``hc.controllers``): imported from its new place with a DeprecationWarning, as
    ``import hssv_casadi.controllers`` is."""
    import importlib   # optional: at first use of a public or moved name

    if name in _PUBLIC:
        value = getattr(importlib.import_module(f"hssv_casadi.{_PUBLIC[name]}"), name)
        globals()[name] = value   # once: later lookups do not come here
        return value
    if f"hssv_casadi.{name}" in moved.MOVED:
        return importlib.import_module(f"hssv_casadi.{name}")
    raise AttributeError(f"module 'hssv_casadi' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The module's names with the public ones not yet imported."""
    return sorted(set(globals()) | set(_PUBLIC))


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

if set(__all__) != set(_PUBLIC):   # one list of the public names, checked at import
    raise RuntimeError("internal: hssv_casadi.__all__ and _PUBLIC differ: "
                       f"{sorted(set(__all__) ^ set(_PUBLIC))}")

