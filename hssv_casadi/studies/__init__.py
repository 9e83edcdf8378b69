"""Everything that runs many simulations: sweeps (names, samplers, Params editing, the build
lock, chunk files, executors, collection), ROA maps, the Monte Carlo, the ROA study and its
checks by simulation, and the shipped studies of ``make reproduce``."""

from ..sweeps.collect import SweepResult, collect
from ..sweeps.editing import apply_sample, with_fields
from ..sweeps.executor import SerialExecutor
from ..sweeps.names import base_value, check_name, parameter_names, relative_range
from ..sweeps.chunk_files import chunk_path
from ..sweeps.samplers import Grid, LatinHypercube, RandomUniform
from ..sweeps.sweep import ChunkTask, Sweep, run_chunk, run_sweep

__all__ = ["ChunkTask", "Grid", "LatinHypercube", "RandomUniform", "SerialExecutor", "Sweep",
           "SweepResult", "apply_sample", "base_value", "check_name", "chunk_path", "collect",
           "parameter_names", "relative_range", "run_chunk", "run_sweep", "with_fields"]
