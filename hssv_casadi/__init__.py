"""hssv_casadi: compiled CasADi models and controllers for the high-speed supercavitating vehicle."""

from .errors import LibraryError, ParameterError, SimulationDiverged
from .functions import BuildOptions, plant_rhs
from .params import Actuators, Disturbance, Ladrc, Params, Reference, Vehicle

__all__ = [
    "Actuators", "BuildOptions", "Disturbance", "Ladrc", "LibraryError", "ParameterError",
    "Params", "Reference", "SimulationDiverged", "Vehicle", "load_compiled", "plant_rhs",
]


def load_compiled(*args, **kwargs):
    """Load the compiled library (see :func:`hssv_casadi.runtime.load_compiled`)."""
    from .runtime import load_compiled as _load

    return _load(*args, **kwargs)
