"""hssv_casadi: compiled CasADi models and controllers for the high-speed supercavitating vehicle."""

from .errors import LibraryError, ParameterError, SimulationDiverged
from .functions import BuildOptions, plant_rhs
from .params import Actuators, Disturbance, Ladrc, Params, Reference, Vehicle

__all__ = [
    "Actuators", "BuildOptions", "Disturbance", "Ladrc", "LibraryError", "ParameterError",
    "Params", "Reference", "SimulationDiverged", "Vehicle", "load_compiled", "load_run",
    "plant_rhs", "save_run",
]


def load_compiled(*args, **kwargs):
    """Load the compiled library (see :func:`hssv_casadi.runtime.load_compiled`)."""
    from .runtime import load_compiled as _load

    return _load(*args, **kwargs)


def load_run(folder):
    """Read a saved run back (see :func:`hssv_casadi.runs.load_run`)."""
    from .runs import load_run as _load

    return _load(folder)


def save_run(folder, result, summary=None, **kwargs):
    """Save a run with its provenance (see :func:`hssv_casadi.runs.save_run`)."""
    from .runs import save_run as _save

    return _save(folder, result, summary, **kwargs)
