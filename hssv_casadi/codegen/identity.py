"""What identifies a generated library: the exported Functions and the manifest.

Shared by ``codegen/generate.py`` (which writes the manifest) and
:mod:`hssv_casadi.runtime` (which checks it before it loads the library).
"""

from __future__ import annotations

import hashlib
import json

import casadi as ca

from ..base import vectors as layout
from ..model.functions import BuildOptions

C_BASENAME = "hssv_gen"
LIB_NAME = "libhssv.so"
#: The batch library (codegen/batch_*.c + the vector step translated from the generated C).
BATCH_LIB_NAME = "libhssv_batch.so"
#: The Function the batch engines step (scalar, and translated to vector C).
BATCH_STEP = "hssv_step_pd"
#: Hand-written batch sources under codegen/, part of the batch build id.
BATCH_SOURCES: tuple[str, ...] = ("batch_driver.c", "batch_block.c", "batch_simd.h",
                                  "batch_common.h", "simd_translate.py", "scalar_loop.h",
                                  "hssv_sampled.h")
#: Hand-written sources of the single-trajectory C loop, part of its build id.
DRIVER_SOURCES: tuple[str, ...] = ("sim_driver.c", "scalar_loop.h", "hssv_sampled.h")
#: The generated files (besides the C) whose hashes the manifest records.
GENERATED_FILES: tuple[str, ...] = ("hssv_gen.h", "hssv_config.h", "hssv_step_simd.h",
                                    "hssv_batch_config.h")
#: Suffix of the build record ``make`` writes beside each library after linking it.
BUILD_RECORD_SUFFIX = ".build.json"
#: 2: the hashes of every input (sources under codegen/, generated files, compiler flags).
MANIFEST_VERSION = 2

#: The Functions written to C, in this order.
EXPORTED: tuple[str, ...] = (
    "hssv_derive", "hssv_plant_rhs", "hssv_plant_jac", "hssv_planing", "hssv_cl_rhs",
    "hssv_cl_jac", "hssv_step_pd", "hssv_step_pd_limited", "hssv_step_pd_ideal",
    "hssv_step_pd_no_lag", "hssv_step", "hssv_sim", "hssv_step_prof", "hssv_step_mem",
    "hssv_step_prof_mem",
    # the sampled loop (docs/sensors.md §4): the step with the command held, its servo modes,
    # the noise-free measurement, the generic controller-only Function
    "hssv_step_held", "hssv_step_held_limited", "hssv_step_held_ideal", "hssv_step_held_no_lag",
    "hssv_meas", "hssv_ctrl_linear",
)
#: The sampled loop's Functions, for both C loops (the held step is also translated to vector C).
HELD_STEP = "hssv_step_held"
#: The profile step (coefficients at the three RK4 stage times), for both C loops.
PROFILE_STEP = "hssv_step_prof"


def sha256(text: str) -> str:
    """The SHA-256 hex digest of ``text`` encoded as UTF-8."""
    return hashlib.sha256(text.encode()).hexdigest()


def sha256_bytes(data: bytes) -> str:
    """The SHA-256 hex digest of ``data``."""
    return hashlib.sha256(data).hexdigest()


def graph_hash(fns: dict[str, ca.Function], names=None) -> str:
    """Hash of the serialised graphs of the Functions ``names`` (default: every Function this
    library exports), in that order (deterministic)."""
    h = hashlib.sha256()
    for name in EXPORTED if names is None else names:
        h.update(name.encode())
        h.update(fns[name].serialize().encode())
    return h.hexdigest()


def build_id(c_src: str, driver_src: str) -> str:
    """The identity compiled into the library: hash of the generated C and the driver."""
    return sha256(sha256(c_src) + sha256(driver_src))


def batch_build_id(c_src: str, driver_src: str, step_simd_src: str,
                   batch_sources: dict[str, str]) -> str:
    """Identity of the batch library: the scalar build id, the translated step, the sources."""
    h = build_id(c_src, driver_src) + sha256(step_simd_src)
    for name in sorted(batch_sources):
        h += name + sha256(batch_sources[name])
    return sha256(h)


def describe(f: ca.Function) -> dict:
    """A Function's interface for the manifest: each input's and output's name and shape."""
    return {
        "inputs": [{"name": f.name_in(i), "shape": list(f.size_in(i))} for i in range(f.n_in())],
        "outputs": [{"name": f.name_out(i), "shape": list(f.size_out(i))}
                    for i in range(f.n_out())],
    }


def make_manifest(fns: dict[str, ca.Function], options: BuildOptions, c_src: str,
                  driver_src: str, step_simd_src: str | None = None,
                  batch_sources: dict[str, str] | None = None) -> dict:
    """The manifest of a generated library: what the loader checks before it opens it.

    Parameters
    ----------
    fns : dict of str to casadi.Function
        The Functions built (:func:`hssv_casadi.model.functions.build`); the
        :data:`EXPORTED` ones are hashed and described.
    options : BuildOptions
        The structural options the code was generated with (LADRC order, chunk size).
    c_src : str
        The generated C.
    driver_src : str
        The hand-written single-trajectory C loop.
    step_simd_src : str, optional
        The translated vector step; given, the batch library's hash and build id are
        recorded too.
    batch_sources : dict of str to str, optional
        The hand-written batch sources by file name, part of the batch build id.

    Returns
    -------
    dict
        JSON-ready: versions, options, graph and source hashes, build ids, parameter,
        state and signal order, the exported Functions' interfaces.
    """
    batch = {}
    if step_simd_src is not None:
        batch = {"batch_step_simd_sha256": sha256(step_simd_src),
                 "batch_build_id": batch_build_id(c_src, driver_src, step_simd_src,
                                                  batch_sources or {})}
    return {**batch,
        "manifest_version": MANIFEST_VERSION,
        "casadi_version": ca.__version__,
        "options": {"ladrc_order": options.ladrc_order, "sim_chunk": options.sim_chunk},
        "graph_sha256": graph_hash(fns),
        "c_sha256": sha256(c_src),
        "driver_sha256": sha256(driver_src),
        "build_id": build_id(c_src, driver_src),
        "param_names": list(layout.param_names()),
        "cl_states": list(layout.cl_states(options.ladrc_order)),
        "signals": list(layout.SIGNALS),
        "functions": {name: describe(fns[name]) for name in EXPORTED},
    }


def dump_manifest(manifest: dict) -> str:
    """The manifest as the JSON text of ``manifest.json`` (sorted keys, a final newline)."""
    return json.dumps(manifest, indent=1, sort_keys=True) + "\n"
