"""hssv_casadi: compiled CasADi models and controllers for the high-speed supercavitating vehicle."""

from .errors import LibraryError, ParameterError, SimulationDiverged
from .functions import BuildOptions, plant_rhs
from .params import Actuators, Disturbance, Ladrc, Params, Reference, Vehicle
from .runtime import load_compiled, simulate

__all__ = [
    "Actuators", "BuildOptions", "Disturbance", "Ladrc", "LibraryError", "ParameterError",
    "Params", "Reference", "SimulationDiverged", "Vehicle", "load_compiled", "plant_rhs",
]
