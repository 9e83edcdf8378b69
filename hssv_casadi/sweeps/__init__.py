"""The generic sweep engine: named parameters and initial states (``names``), sample sets
(``samplers``), Params editing (``editing``), chunks run on any Executor (``sweep``,
``executor``), deterministic chunk files (``chunk_files``), collection in sample order
(``collect``), exports (``export``), the sweep TOML (``sweep_files``), the worker's batch
library (``worker_library``) and the MPC's chunks (``mpc_chunks``); docs/batch.md."""

from .collect import SweepResult, collect
from .editing import apply_sample, with_fields
from .executor import SerialExecutor
from .names import base_value, check_name, parameter_names, relative_range
from .chunk_files import chunk_path
from .samplers import Grid, LatinHypercube, RandomUniform
from .sweep import ChunkTask, Sweep, run_chunk, run_sweep

__all__ = ["ChunkTask", "Grid", "LatinHypercube", "RandomUniform", "SerialExecutor", "Sweep",
           "SweepResult", "apply_sample", "base_value", "check_name", "chunk_path", "collect",
           "parameter_names", "relative_range", "run_chunk", "run_sweep", "with_fields"]
