"""The compiled library at run time: loading and identity checks (``library``, ``identity``),
the one check of a run's inputs (``checks``), single runs (``simulate``, ``results``) and
thousands of runs in one C call (``batch``)."""

from .batch import BatchModel, BatchResult, load_batch
from .checks import DEFAULT_BOUNDS, check_run
from .library import CompiledModel, load_compiled
from .results import SimResult
from .single_run import simulate

__all__ = ["BatchModel", "BatchResult", "CompiledModel", "DEFAULT_BOUNDS", "SimResult",
           "check_run", "load_batch", "load_compiled", "simulate"]
