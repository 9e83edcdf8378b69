"""The MPC's closed loop with the controller in C (docs/mpc.md "The MPC in C").

``generated/libhssv_mpc_flight.so`` (``make build``) holds the default MPC exported as flight
code (:mod:`hssv_casadi.flight.mpc_export`), the generated plant and the closed loop of
``codegen/flight/mpc_closed_loop.c``: many runs a call on threads. Here: its checks and
loading (:func:`load_flight_mpc`, refusing what :func:`~hssv_casadi.control.mpc.mpc_compiled.
check_manifest` refuses, and a controller whose numbers differ from the exported ones), one
run (:func:`simulate_mpc_c`, the Python loop's checks and its SimResult) and many
(:func:`run_many`). Ctrl-C stops a call within one period of each thread
(:func:`~hssv_casadi.runtime.interrupt.call_interruptible`).
"""

from __future__ import annotations

import ctypes
import dataclasses
from functools import lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from ..base import schema, vectors as layout
from ..codegen import identity as codegen_info
from ..base.errors import LibraryError, ParameterError, SimulationDiverged
from ..control.mpc import mpc_loop as L
from ..control.mpc.mpc_loop import MpcOptions, make_controller
from ..model.params import Ladrc, Params
from ..runtime import artifacts, load_compiled
from ..runtime.checks import (bound_vector, check_budget, check_run, check_servo_start,
                              prepare_x0)
from ..runtime.interrupt import call_interruptible
from ..runtime.library import default_library_dir
from ..runtime.run_config import RunConfig
from . import mpc_export as X

REBUILD = "make build"
STOP_FLAG = "hssv_mpc_flight_stop"
#: The controller's status codes (docs/flight-code.md §1).
OK, CAPPED, FALLBACK = 0, 1, 2
STATUS_NAMES = {0: "OK", 1: "CAPPED", 2: "FALLBACK", -1: "ERR_ARG", -2: "ERR_PARAM",
                -3: "ERR_INPUT", -4: "ERR_EVAL"}


class MpcParams(ctypes.Structure):
    """``hssv_mpc_params`` of the generated header (codegen/flight/mpc_controller.h)."""

    _fields_ = [("delta_max", ctypes.c_double), ("rate_max", ctypes.c_double),
                ("omega", ctypes.c_double), ("backoff", ctypes.c_double),
                ("target_limit", ctypes.c_double), ("u_trim", ctypes.c_double * 2),
                ("B_wq_inv", ctypes.c_double * 4), ("estimator_gain", ctypes.c_double),
                ("max_depth_error", ctypes.c_double), ("offset_free", ctypes.c_int),
                ("Ts", ctypes.c_double), ("qp_tol", ctypes.c_double)]

    @classmethod
    def of(cls, prm: dict) -> "MpcParams":
        """The struct of :func:`hssv_casadi.flight.mpc_export.default_params`' dict."""
        return cls(prm["delta_max"], prm["rate_max"], prm["omega"], prm["backoff"],
                   prm["target_limit"], (ctypes.c_double * 2)(*prm["u_trim"]),
                   (ctypes.c_double * 4)(*prm["B_wq_inv"]), prm["estimator_gain"],
                   prm["max_depth_error"], prm["offset_free"], prm["Ts"],
                   prm["qp_feasibility_tol"])


_SHA = schema.Text(max_chars=64)
#: mpc_flight_manifest.json as mpc_export.write_generated writes it.
FLIGHT_MANIFEST = schema.Table({
    "manifest_version": schema.Const(X.MANIFEST_VERSION),
    "casadi_version": schema.Text(max_chars=64), "graph_sha256": _SHA, "c_sha256": _SHA,
    "h_sha256": _SHA, "build_id": _SHA, "ocp_sha256": _SHA,
    "qp_max_iter": schema.Integer(1, 10000),
    "sources_sha256": schema.Table({}, other=schema.Unread()),
    "values": schema.Table({}, other=schema.Unread()),
    "params": schema.Table({}, other=schema.Unread()),
    "functions": schema.Table({}, other=schema.Unread())},
    required=("manifest_version", "casadi_version", "graph_sha256", "c_sha256", "h_sha256",
              "build_id", "ocp_sha256", "qp_max_iter", "sources_sha256"),
    what="a JSON object")


def _refuse(path: Path, why: str) -> LibraryError:
    return LibraryError(f"{path}: {why}. Rebuild it with `{REBUILD}` (in the repository root).")


@lru_cache(maxsize=2)
def _default_controller_facts() -> tuple[str, str]:
    ctl = controller_for(Params(), MpcOptions())
    parts = X.rti_parts(ctl.ocp, X.DEFAULT_PREFIX, X.QP_MAX_ITER)
    fns = (parts.prep, parts.qp, parts.post)
    return (codegen_info.graph_hash({f.name(): f for f in fns}, [f.name() for f in fns]),
            _fingerprint(ctl))


def check_manifest(directory: Path) -> dict:
    """Read and check the flight MPC's manifest in ``directory``.

    Parameters
    ----------
    directory : pathlib.Path
        The folder of the generated code (``mpc_flight_manifest.json``, ``flight_mpc/``).

    Returns
    -------
    dict
        The manifest.

    Raises
    ------
    LibraryError
        Missing or unreadable manifest, another version or CasADi version, a stale graph or
        OCP, generated C or hand-written sources that do not match (naming the file and the
        command that rebuilds it).
    """
    mpath = directory / X.MANIFEST
    if not mpath.is_file():
        raise _refuse(mpath, "no generated flight MPC (manifest missing)")
    m = artifacts.read_json_object(mpath, "flight MPC manifest")
    if m.get("manifest_version") != X.MANIFEST_VERSION or isinstance(m.get("manifest_version"),
                                                                     bool):
        raise _refuse(mpath, f"manifest version {m.get('manifest_version')!r}, expected "
                             f"{X.MANIFEST_VERSION}")
    if m.get("casadi_version") != ca.__version__:
        raise _refuse(mpath, f"generated with CasADi {m.get('casadi_version')}, this "
                             f"environment has {ca.__version__}")
    artifacts.check_schema(mpath, m, FLIGHT_MANIFEST, "flight MPC manifest")
    graph, ocp = _default_controller_facts()
    if m["graph_sha256"] != graph:
        raise _refuse(mpath, "stale: the MPC's graph changed since the code was generated")
    if m["ocp_sha256"] != ocp or m["qp_max_iter"] != X.QP_MAX_ITER:
        raise _refuse(mpath, "stale: the MPC's OCP numbers or iteration cap changed since the "
                             "code was generated")
    c_path = directory / X.FLIGHT_DIR / X.SOURCE
    if artifacts.sha_text(c_path) != m["c_sha256"]:
        raise _refuse(c_path, "the generated C does not match its manifest (missing or edited)")
    h_path = directory / X.FLIGHT_DIR / X.HEADER
    if artifacts.sha_text(h_path) != m["h_sha256"]:
        raise _refuse(h_path, "the generated header does not match its manifest")
    for name, sha in m["sources_sha256"].items():
        src = X.SOURCE_DIR / name
        if src.parent.is_dir() and artifacts.sha_text(src) != sha:   # a source checkout
            raise _refuse(src, "changed since the flight MPC was generated")
    return m


class FlightMpc:
    """The loaded closed-loop library of the flight MPC (checked before ``dlopen``)."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self.manifest = check_manifest(directory)
        lib_path = directory / X.LIB_NAME
        if not lib_path.is_file():
            raise _refuse(lib_path, "no compiled flight MPC library")
        artifacts.check_library_file(lib_path, self.manifest, "build_id", "flight MPC library")
        try:
            lib = ctypes.CDLL(str(lib_path.resolve()))
            lib.hssv_mpc_flight_build_id.restype = ctypes.c_char_p
            built = lib.hssv_mpc_flight_build_id().decode()
        except (OSError, AttributeError) as exc:
            raise _refuse(lib_path, f"not a hssv_casadi flight MPC library ({exc})") from None
        if built != self.manifest["build_id"]:
            raise _refuse(lib_path, f"foreign or stale flight MPC library: built from "
                                    f"{built[:16]}, the generated code is "
                                    f"{self.manifest['build_id'][:16]}")
        self._lib = lib
        self.nx, self.ns = lib.hssv_mpc_flight_nx(), lib.hssv_mpc_flight_ns()
        self.nw = lib.hssv_mpc_flight_nw()
        lib.hssv_mpc_flight_workspace_bytes.restype = ctypes.c_long
        self.workspace_bytes = int(lib.hssv_mpc_flight_workspace_bytes())
        D = ctypes.POINTER(ctypes.c_double)
        I = ctypes.POINTER(ctypes.c_int)
        lib.hssv_mpc_flight_batch.restype = ctypes.c_int
        lib.hssv_mpc_flight_batch.argtypes = [
            ctypes.c_long, D, D, D, D, ctypes.POINTER(MpcParams), ctypes.c_double,
            ctypes.c_long, ctypes.c_long, ctypes.c_long, ctypes.c_int, ctypes.c_int,
            ctypes.c_int, D, D, D, I, D, D, D, I]
        lib.hssv_mpc_flight_step.restype = ctypes.c_int
        lib.hssv_mpc_flight_step.argtypes = [ctypes.c_void_p, ctypes.c_int, D, ctypes.c_double,
                                             D, D, I]

    def batch(self, x0, p, bound, z_ref, mp: MpcParams, *, dt: float, n_periods: int,
              spp: int, every: int, threads: int = 1) -> dict:
        """One call of ``hssv_mpc_flight_batch`` (inputs already checked): the runs' rows,
        commands, statuses, solve times, info and return codes."""
        n = x0.shape[0]
        rows = n_periods * spp // every + 1
        out = {"x": np.zeros((n, rows, self.nx)), "sig": np.zeros((n, rows, self.ns)),
               "cmds": np.zeros((n, n_periods, 2)),
               "status": np.zeros((n, n_periods), np.intc),
               "solve_s": np.zeros((n, n_periods, 2)), "info": np.zeros((n, 6)),
               "x_fail": np.zeros((n, self.nx)), "rc": np.zeros(n, np.intc)}
        args = [np.ascontiguousarray(a, float) for a in (x0, p, bound, z_ref)]
        D = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))   # noqa: E731
        I = lambda a: a.ctypes.data_as(ctypes.POINTER(ctypes.c_int))      # noqa: E731
        i_ff = layout.param_names().index(f"delta_ff[{layout.INPUTS[0]}]")
        i_xref = layout.param_names().index(f"x_ref[{layout.FEEDBACK_STATES[0]}]")
        rc = call_interruptible(self._lib, STOP_FLAG, lambda: self._lib.hssv_mpc_flight_batch(
            n, *(D(a) for a in args), ctypes.byref(mp), float(dt), int(n_periods), int(spp),
            int(every), i_ff, i_xref, int(threads), D(out["x"]), D(out["sig"]),
            D(out["cmds"]), I(out["status"]), D(out["solve_s"]), D(out["info"]),
            D(out["x_fail"]), I(out["rc"])))
        if rc == -3:
            raise KeyboardInterrupt("the C MPC loops were stopped")
        if rc != 0:
            raise RuntimeError(f"hssv_mpc_flight_batch failed with status {rc}")
        return out

    def new_workspace(self) -> ctypes.Array:
        """A workspace buffer for :meth:`step` (8-byte aligned)."""
        return (ctypes.c_double * (self.workspace_bytes // 8 + 1))()

    def step(self, ws, y, z_ref: float, reset: bool = False) -> tuple:
        """One ``hssv_mpc_step`` (timed inside C): (status, u, wall seconds, QP return code);
        its thread CPU seconds in :attr:`last_cpu_s`."""
        y = np.ascontiguousarray(y, float)
        u = np.zeros(2)
        sec = np.zeros(2)
        qrc = ctypes.c_int(0)
        st = self._lib.hssv_mpc_flight_step(
            ctypes.cast(ws, ctypes.c_void_p), int(bool(reset)),
            y.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), float(z_ref),
            u.ctypes.data_as(ctypes.POINTER(ctypes.c_double)),
            sec.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), ctypes.byref(qrc))
        self.last_cpu_s = float(sec[1])
        return int(st), u, float(sec[0]), int(qrc.value)


@lru_cache(maxsize=4)
def _load(directory: str) -> FlightMpc:
    return FlightMpc(Path(directory))


def load_flight_mpc(directory=None) -> FlightMpc:
    """The checked flight MPC library of ``directory`` (default ``generated/``).

    Parameters
    ----------
    directory : str or os.PathLike, optional
        The folder of ``libhssv_mpc_flight.so`` and its manifest.

    Returns
    -------
    FlightMpc
        The loaded library.

    Raises
    ------
    LibraryError
        Missing, stale or foreign generated code or library (with ``make build``).
    """
    directory = Path(directory) if directory is not None else default_library_dir()
    return _load(str(directory.resolve()))


_CONTROLLERS: dict = {}


def controller_for(params: Params, options: MpcOptions | None = None):
    """The Python controller the C flies (its OCP for the checks and the result), built once
    a prediction model and options (:func:`~hssv_casadi.control.mpc.make_controller`) and
    given each plant's loop parameters as make_controller gives them. Pure RTI only (what the
    flight code exports); :func:`_check_exported` refuses numbers other than the exported."""
    options = options or MpcOptions()
    if not isinstance(options, MpcOptions):
        raise ParameterError("mpc options", options, "a hssv_casadi.control.mpc.MpcOptions")
    if options.solver != "rti" or options.cascade:
        raise ParameterError("mpc solver", "cascade" if options.cascade else options.solver,
                             "the pure RTI MPC (what the flight code exports)")
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    if params.actuators.mode == "no_lag":
        raise ParameterError("Actuators.mode", "no_lag",
                             "'limited' or 'ideal' (the MPC's prediction has the servo lag)")
    opts = X._symbolic(options)
    model = options.model or params
    key = (repr(model), repr(dataclasses.replace(opts, model=None)))
    if key not in _CONTROLLERS:
        if len(_CONTROLLERS) > 8:
            _CONTROLLERS.clear()
        base = make_controller(model, opts)
        _CONTROLLERS[key] = (base, X.ocp_fingerprint(base))
    base, _ = _CONTROLLERS[key]
    lp = dataclasses.replace(params, K=base.K_in, ladrc=Ladrc(order=params.ladrc.order),
                             x_ref=tuple(base.ocp.x_trim), delta_ff=(0.0, 0.0))
    return dataclasses.replace(base, loop_params=lp)


def _fingerprint(ctl) -> str:
    for base, fp in _CONTROLLERS.values():
        if base.ocp is ctl.ocp and base.options == ctl.options and \
                base.ocp.params.actuators == ctl.loop_params.actuators:
            return fp
    return X.ocp_fingerprint(ctl)


def _check_exported(ctl, lib: FlightMpc) -> MpcParams:
    if _fingerprint(ctl) != lib.manifest["ocp_sha256"]:
        raise ParameterError("mpc options", "another OCP than the exported one",
                             "the OCP the flight library was generated for (the default "
                             "MpcOptions, the nominal prediction model, the plant's servo "
                             "limits equal to the model's): export another with "
                             "hssv_casadi.flight.mpc_export.export_mpc")
    return MpcParams.of(X.default_params(ctl))


def _prepared(params, cfg: RunConfig, ctl, model):
    """The Python loop's checks (simulate_mpc and run_periods), in its order: x0, steps,
    bounds, the LADRC order, check_run, the servo start."""
    for name, off in (("t0", cfg.t0 == 0.0), ("profile", cfg.profile is None),
                      ("locate_switches", not cfg.locate_switches),
                      ("cavity_memory", not cfg.cavity_memory), ("servos", cfg.servos is None)):
        if not off:
            raise ParameterError(name, getattr(cfg, name), "its default with the MPC loop")
    dt, n_steps, spp = L.period_steps(ctl.options.period, cfg.dt, cfg.t_final,
                                      cfg.record_every, 8 * (model.nx + model.ns))
    names = model.cl_states
    x = prepare_x0(cfg.x0, names)
    bound = bound_vector(names, cfg.bounds)
    lp = ctl.loop_params
    if lp.ladrc.order != model.options.ladrc_order:
        raise ParameterError("Ladrc.order", lp.ladrc.order,
                             f"{model.options.ladrc_order}, the library's")
    check_run(lp.to_vector(), dt=dt, t_final=n_steps * dt, t0=0.0,
              ladrc_order=model.options.ladrc_order)
    check_servo_start(x, names, lp.actuators.delta_max)
    return x, bound, dt, n_steps, spp, int(cfg.record_every), names


def _run_result(out: dict, i: int, ctl, names, dt, every, spp):
    """(SimResult, or SimulationDiverged with the partial run) of run ``i`` of a batch."""
    rc = int(out["rc"][i])
    info = out["info"][i]
    n_rows, n_periods = int(info[0]), int(info[5])
    if rc not in (0, 1):
        raise RuntimeError(f"the C MPC loop failed (code {rc}, controller status "
                           f"{STATUS_NAMES.get(int(out['status'][i][n_periods]), '?')})")
    st = out["status"][i][:n_periods] & 0xFF
    retried = (out["status"][i][:n_periods] >> 8) & 1
    ok = (st == OK) | (st == CAPPED)
    times = out["solve_s"][i][:n_periods, 0]
    statuses = [(j * spp * dt, f"{STATUS_NAMES[int(s)].lower()} (C)")
                for j, s in enumerate(st) if s == FALLBACK][:L.MAX_FAILURES_KEPT]
    ctl.d_hat = np.array(info[3:5], float)
    res = L._result([out["x"][i][:n_rows]], [out["sig"][i][:n_rows]], ctl.loop_params, names,
                    dt, every, out["cmds"][i][:n_periods], times, ok, statuses, ctl)
    res.extra["mpc"].update({"qp": "qrqp", "functions": "flight C",
                             "capped_solves": int(np.count_nonzero(st == CAPPED)),
                             "retried_solves": int(np.count_nonzero(retried)),
                             "qp_max_iter": X.QP_MAX_ITER})
    res.extra["mpc_solve_cpu_seconds"] = np.array(out["solve_s"][i][:n_periods, 1])
    if rc == 1:
        state = dict(zip(names, (float(v) for v in out["x_fail"][i])))
        return SimulationDiverged(float(info[2]), state, "the compiled plant left its bounds "
                                  "under MPC (C)", partial=res if res.time.size > 1 else None)
    return res


def run_many(plants, x0s, options: MpcOptions | None = None, config: RunConfig | None = None,
             *, threads: int = 2, model=None, library=None, **run_options) -> list:
    """Closed loops of the C MPC on many plants in one call on ``threads`` threads.

    Parameters
    ----------
    plants : sequence of Params
        The plants flown (the MPC predicts with ``options.model`` or each plant's own
        vehicle; the numbers must be the exported ones, see :func:`controller_for`).
    x0s : sequence
        One initial state each (as RunConfig.x0).
    options : MpcOptions, optional
        The MPC; default ``MpcOptions()``.
    config : RunConfig, optional
        The run (t_final, dt, record_every, bounds; the same for every plant).
    threads : int, optional
        Worker threads (1 to 64); the results do not depend on it.
    model, library : optional
        The compiled plant (for its state names and checks) and the flight library.
    **run_options
        RunConfig fields overriding ``config``'s.

    Returns
    -------
    list
        A SimResult each, or the SimulationDiverged of a run that left its bounds (its
        ``partial`` the run so far).

    Raises
    ------
    ParameterError
        What :func:`hssv_casadi.control.mpc.simulate_mpc` refuses, before any run; another OCP
        than the exported one; a record that does not fit the memory budget.
    LibraryError
        The flight library missing or stale.
    """
    plants = list(plants)
    x0s = list(x0s)
    if len(plants) != len(x0s) or not plants:
        raise ParameterError("x0s", len(x0s), f"one initial state a plant ({len(plants)})")
    if isinstance(threads, bool) or not isinstance(threads, int) or not 1 <= threads <= 64:
        raise ParameterError("threads", threads, "an integer from 1 to 64")
    cfg0 = RunConfig.of(config, **run_options)
    model = model or load_compiled()
    lib = library or load_flight_mpc()
    ctls, xs, ps, bounds = [], [], [], []
    mp = None
    for plant, x0 in zip(plants, x0s):
        ctl = controller_for(plant, options)
        this = _check_exported(ctl, lib)
        if mp is None:
            mp = this
        elif bytes(this) != bytes(mp):
            raise ParameterError("plants", "servo limits differ between plants",
                                 "one set of limits a call (the fallback's projection)")
        cfg = dataclasses.replace(cfg0, x0=x0)
        x, bound, dt, n_steps, spp, every, names = _prepared(plant, cfg, ctl, model)
        p = ctl.loop_params.to_vector()
        ctls.append(ctl), xs.append(x), ps.append(p), bounds.append(bound)
    rows = n_steps // every + 1
    check_budget("t_final", cfg0.t_final, len(plants) * rows, 8 * (model.nx + model.ns),
                 "the recorded rows of the C MPC runs of one call", "fewer runs a call, a "
                 "shorter horizon or a larger record_every")
    z_ref = np.array([c.depth_target() for c in ctls])
    out = lib.batch(np.array(xs), np.array(ps), np.array(bounds), z_ref, mp, dt=dt,
                    n_periods=n_steps // spp, spp=spp, every=every, threads=threads)
    return [_run_result(out, i, ctls[i], names, dt, every, spp) for i in range(len(plants))]


def simulate_mpc_c(params: Params, options: MpcOptions | None = None,
                   config: RunConfig | None = None, *, model=None, library=None,
                   **run_options):
    """:func:`hssv_casadi.control.mpc.simulate_mpc` with the controller in C: the same
    checks, the same SimResult (``extra["mpc"]["functions"] == "flight C"``).

    Parameters
    ----------
    params : Params
        The plant flown.
    options : MpcOptions, optional
        The MPC (the exported one: see :func:`controller_for`).
    config : RunConfig, optional
        The run.
    model, library : optional
        The compiled plant and the flight library.
    **run_options
        RunConfig fields overriding ``config``'s.

    Returns
    -------
    SimResult
        The run.

    Raises
    ------
    SimulationDiverged
        The plant left its bounds (``partial`` the run so far).
    """
    r = run_many([params], [RunConfig.of(config, **run_options).x0], options, config,
                 threads=1, model=model, library=library, **run_options)[0]
    if isinstance(r, SimulationDiverged):
        raise r
    return r
