"""Load the compiled library, check that it is this source's, and call its C loop.

The library is refused, with the file and the ``make`` target that rebuilds it, when it is
missing, when its manifest was written by another CasADi version or from another model graph,
when the generated C was edited, or when the library was compiled from other sources.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from functools import cached_property, lru_cache
from pathlib import Path

import casadi as ca
import numpy as np

from .run_config import RunConfig
from ..base import vectors as layout
from ..base.errors import LibraryError, ParameterError, SimulationDiverged
from ..base.files import repository_root
from ..model.functions import BuildOptions, build
from ..model.params import Params
from ..model.profiles import as_knot_table, check_table
from . import artifacts
from ..codegen import identity
from .checks import bound_vector, check_cavity_memory, check_run, prepare_x0, record_count
from .interrupt import call_interruptible
from .results import SimResult
from . import sampled

REBUILD = "make build"
_DEFAULT_DIR = repository_root() / "generated"

_HSSV_OK, _HSSV_DIVERGED, _HSSV_STOPPED = 0, 1, 3
#: Steps of one call of the C loop: a long run is cut into slices of this many steps (bitwise
#: the results of one call, tests/system/test_interrupt.py), so that Ctrl-C (KeyboardInterrupt) is
#: seen between two slices, within a bounded time (about 0.1 s), never only at the end.
SLICE_STEPS = 1 << 18


def default_library_dir() -> Path:
    """``$HSSV_GENERATED_DIR`` if set, else ``generated/`` of the source checkout."""
    env = os.environ.get("HSSV_GENERATED_DIR")
    return Path(env) if env else _DEFAULT_DIR


def _dptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


@dataclass(frozen=True)
class RawRun:
    """What one call of the C loop gives back (arrays owned by Python)."""

    x: np.ndarray          # (n_records, nx)
    signals: np.ndarray    # (n_records, ns)
    status: int
    fail_step: int
    x_fail: np.ndarray


class CompiledModel:
    """The compiled closed loop. Build one with :func:`load_compiled`."""

    def __init__(self, directory: Path, manifest: dict, lib: ctypes.CDLL) -> None:
        self.directory = directory
        self.manifest = manifest
        self.options = BuildOptions(**manifest["options"])
        self._lib = lib
        f = lib.hssv_run
        f.restype = ctypes.c_int
        pd = ctypes.POINTER(ctypes.c_double)
        f.argtypes = [pd, ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                      pd, pd, pd, pd, ctypes.POINTER(ctypes.c_long), pd]
        f = lib.hssv_run_slice
        f.restype = ctypes.c_int
        f.argtypes = [pd, ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                      ctypes.c_long, pd, pd, pd, pd, ctypes.POINTER(ctypes.c_long), pd, pd]
        g = lib.hssv_run_profile
        g.restype = ctypes.c_int
        g.argtypes = [pd, ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                      ctypes.c_int, pd, pd, pd, pd, pd, ctypes.POINTER(ctypes.c_long), pd]
        pm = lib.hssv_run_profile_memory
        pm.restype = ctypes.c_int
        pm.argtypes = [pd, ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                       ctypes.c_int, pd, pd, pd, pd, pd, ctypes.POINTER(ctypes.c_long), pd]
        h = lib.hssv_run_located
        h.restype = ctypes.c_int
        h.argtypes = [pd, ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                      pd, pd, pd, pd, ctypes.POINTER(ctypes.c_long), pd,
                      ctypes.POINTER(ctypes.c_long)]
        lm = lib.hssv_run_located_memory
        lm.restype = ctypes.c_int
        lm.argtypes = h.argtypes
        mem = lib.hssv_run_memory
        mem.restype = ctypes.c_int
        mem.argtypes = [pd, ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                        pd, pd, pd, pd, ctypes.POINTER(ctypes.c_long), pd]
        sm = lib.hssv_run_sampled
        sm.restype = ctypes.c_int
        sm.argtypes = [pd, ctypes.c_double, ctypes.c_double, ctypes.c_long, ctypes.c_long,
                       pd, pd, pd, pd, ctypes.c_uint64, ctypes.c_uint64, pd, pd, pd,
                       ctypes.POINTER(ctypes.c_long), pd]

        if int(lib.hssv_smp_sc_len()) != sampled.SC_LEN:
            raise LibraryError(f"{directory}: the sampled loop's configuration length differs "
                               f"from this source's; rebuild with `{REBUILD}`")
        self.nx = int(lib.hssv_nx())
        self.ns = int(lib.hssv_ns())

    @property
    def library_path(self) -> Path:
        """The path of the loaded shared library (``libhssv.so`` in ``directory``)."""
        return self.directory / identity.LIB_NAME

    @property
    def cl_states(self) -> tuple[str, ...]:
        """The closed-loop state names of the library, in its order (from the manifest)."""
        return tuple(self.manifest["cl_states"])

    @cached_property
    def functions(self) -> dict[str, ca.Function]:
        """Every exported Function, loaded from the library with ``casadi.external``."""
        path = str(self.library_path)
        return {name: ca.external(name, path) for name in identity.EXPORTED}

    def _buffers(self, n_steps: int, record_every: int) -> tuple:
        """The outputs every C loop fills: recorded states and signals, the state that left
        its bound, and the step it left at (-1: none)."""
        n_rec = n_steps // record_every + 1
        return (np.empty((n_rec, self.nx)), np.empty((n_rec, self.ns)), np.zeros(self.nx),
                ctypes.c_long(-1))

    def run_raw(self, x0: np.ndarray, p: np.ndarray, *, t0: float, dt: float, n_steps: int,
                record_every: int, bound: np.ndarray) -> RawRun:
        """One call of ``hssv_run``: inputs already validated (:func:`.checks.check_run`)."""
        x0 = np.ascontiguousarray(x0, dtype=float)
        p = np.ascontiguousarray(p, dtype=float)
        bound = np.ascontiguousarray(bound, dtype=float)
        xs, sig, x_fail, fail = self._buffers(n_steps, record_every)
        x = x0.copy()
        x_end = np.empty(self.nx)
        k = 0
        status = _HSSV_OK
        while True:  # slices [k, k_last]: Python sees signals (Ctrl-C) between two calls
            k_last = min(n_steps, k + SLICE_STEPS)
            status = self._lib.hssv_run_slice(
                _dptr(x), float(t0), float(dt), k, k_last, int(record_every), _dptr(p),
                _dptr(bound), _dptr(xs), _dptr(sig), ctypes.byref(fail), _dptr(x_fail),
                _dptr(x_end))
            if status != _HSSV_OK or k_last == n_steps:
                break
            x, x_end, k = x_end, x, k_last
        if status not in (_HSSV_OK, _HSSV_DIVERGED):
            raise RuntimeError(f"hssv_run failed with status {status}")
        return RawRun(xs, sig, int(status), int(fail.value), x_fail)

    def _run_whole(self, symbol: str, x0, middle: tuple, *, t0: float, dt: float,
                   n_steps: int, record_every: int, bound, tail: tuple = (),
                   interruptible: bool = True, mid_after_bound: tuple = (),
                   before_fail: tuple = ()) -> RawRun:
        """One call of the loop ``symbol``, whose arguments are
        ``(x0, t0, dt, n_steps, record_every, *middle, bound, xs, signals, &fail, x_fail,
        *tail)``: the buffers, the status check and the Ctrl-C handling the profile, memory
        and located loops share (inputs already validated). ``interruptible=False``: a plain
        call, for a caller making many short calls (Python sees Ctrl-C between them, as
        between run_raw's slices; a helper thread a call would cost more than the call)."""
        x0 = np.ascontiguousarray(x0, dtype=float)
        bound = np.ascontiguousarray(bound, dtype=float)
        xs, sig, x_fail, fail = self._buffers(n_steps, record_every)
        fn = getattr(self._lib, symbol)
        args = (_dptr(x0), float(t0), float(dt), int(n_steps), int(record_every), *middle,
                _dptr(bound), *mid_after_bound, _dptr(xs), _dptr(sig), *before_fail,
                ctypes.byref(fail), _dptr(x_fail), *tail)
        # one C call (the loop keeps state beyond x), stoppable by Ctrl-C: the loop polls
        # hssv_run_stop every few thousand steps (docs/reliability.md)
        status = (call_interruptible(self._lib, "hssv_run_stop", lambda: fn(*args))
                  if interruptible else int(fn(*args)))
        if status == _HSSV_STOPPED:  # the flag was set without a KeyboardInterrupt here
            raise KeyboardInterrupt(f"{symbol} was stopped")
        if status not in (_HSSV_OK, _HSSV_DIVERGED):
            raise RuntimeError(f"{symbol} failed with status {status}")
        return RawRun(xs, sig, int(status), int(fail.value), x_fail)

    @staticmethod
    def _knots(knot_t, knot_p) -> tuple:
        knot_t = np.ascontiguousarray(knot_t, dtype=float)
        knot_p = np.ascontiguousarray(knot_p, dtype=float)
        if knot_p.shape != (knot_t.size, layout.N_PARAMS) or knot_t.size < 1:
            raise ValueError(f"knot table of shape {knot_p.shape} for {knot_t.size} times")
        # the arrays are returned too, so that they live as long as the call
        return (int(knot_t.size), _dptr(knot_t), _dptr(knot_p)), (knot_t, knot_p)

    def run_raw_memory(self, x0: np.ndarray, p: np.ndarray, *, t0: float, dt: float,
                       n_steps: int, record_every: int, bound: np.ndarray) -> RawRun:
        """``hssv_run_memory``: the loop with the cavity's memory (docs/envelope.md §5);
        inputs already validated (dt below the delay L/V)."""
        p = np.ascontiguousarray(p, dtype=float)
        return self._run_whole("hssv_run_memory", x0, (_dptr(p),), t0=t0, dt=dt,
                               n_steps=n_steps, record_every=record_every, bound=bound)

    def run_raw_profile_memory(self, x0: np.ndarray, knot_t: np.ndarray, knot_p: np.ndarray,
                               *, t0: float, dt: float, n_steps: int, record_every: int,
                               bound: np.ndarray) -> RawRun:
        """``hssv_run_profile_memory``: the profile loop with the cavity's memory, the delay
        following the distance travelled (docs/envelope.md §5). Inputs already validated."""
        middle, _keep = self._knots(knot_t, knot_p)
        return self._run_whole("hssv_run_profile_memory", x0, middle, t0=t0, dt=dt,
                               n_steps=n_steps, record_every=record_every, bound=bound)

    def run_raw_located(self, x0: np.ndarray, p: np.ndarray, *, t0: float, dt: float,
                        n_steps: int, record_every: int, bound: np.ndarray,
                        memory: bool = False) -> RawRun:
        """``hssv_run_located``: the loop that splits a step at a jump or a corner of the
        right-hand side (docs/envelope.md §4); with ``memory``, ``hssv_run_located_memory``,
        the same on the memory loop (:meth:`run_raw_memory`, §5; inputs already validated:
        dt below L/V). Returns the RawRun (``fail_step`` as :meth:`run_raw`) and the number
        of split steps."""
        p = np.ascontiguousarray(p, dtype=float)
        splits = ctypes.c_long(0)
        raw = self._run_whole("hssv_run_located_memory" if memory else "hssv_run_located", x0,
                              (_dptr(p),), t0=t0, dt=dt, n_steps=n_steps,
                              record_every=record_every, bound=bound,
                              tail=(ctypes.byref(splits),))
        return raw, int(splits.value)

    def run_raw_profile(self, x0: np.ndarray, knot_t: np.ndarray, knot_p: np.ndarray, *,
                        t0: float, dt: float, n_steps: int, record_every: int,
                        bound: np.ndarray, interruptible: bool = True) -> RawRun:
        """One call of ``hssv_run_profile``: the raw parameters interpolated in the knot table
        (``knot_t`` (n,), ``knot_p`` (n, N_PARAMS)) at every RK4 stage (docs/envelope.md §1).
        Inputs already validated (see :func:`hssv_casadi.simulate`). ``interruptible``: as
        :meth:`_run_whole` (False for the MPC's short period runs)."""
        middle, _keep = self._knots(knot_t, knot_p)
        return self._run_whole("hssv_run_profile", x0, middle, t0=t0, dt=dt,
                               n_steps=n_steps, record_every=record_every, bound=bound,
                               interruptible=interruptible)

    def run_raw_sampled(self, x0: np.ndarray, p: np.ndarray, sc: np.ndarray, pc: np.ndarray,
                        seed: int, run: int, *, t0: float, dt: float, n_steps: int,
                        record_every: int, bound: np.ndarray) -> tuple[RawRun, np.ndarray]:
        """``hssv_run_sampled``: the loop with the sampled controller (docs/sensors.md §4);
        inputs already validated. Returns the RawRun and the per-tick records (the
        measurement read and the controller state after the tick: ny + nxh columns, one row
        every ``sc[1]`` steps)."""
        p = np.ascontiguousarray(p, dtype=float)
        sc = np.ascontiguousarray(sc, dtype=float)
        pc = np.ascontiguousarray(pc, dtype=float)
        aux = np.empty((n_steps // int(sc[1]) + 1, int(sc[0] + sc[3])))   # every tick written
        raw = self._run_whole("hssv_run_sampled", x0, (_dptr(p),), t0=t0, dt=dt,
                              n_steps=n_steps, record_every=record_every, bound=bound,
                              mid_after_bound=(_dptr(sc), _dptr(pc), ctypes.c_uint64(seed),
                                               ctypes.c_uint64(run)),
                              before_fail=(_dptr(aux),),
                              # a run no longer than one of run_raw's slices is one plain
                              # call (Ctrl-C seen after it, within the slices' bound); a
                              # helper thread would cost more than the call
                              interruptible=n_steps > SLICE_STEPS)
        return raw, aux

    def simulate(self, params: Params, config: RunConfig | None = None,
                 **options) -> SimResult:
        """Simulate the closed loop on this library, with fixed-step RK4 in one C call.

        :func:`hssv_casadi.simulate` is this method on the default library.

        Parameters
        ----------
        params : Params
            Vehicle, actuators, controller, reference and disturbance of the run.
        config : RunConfig, optional
            What the run does (x0, t_final, dt, t0, record_every, bounds, profile,
            locate_switches, cavity_memory, servos, sensors, controller, noise_seed,
            noise_run), as in :func:`hssv_casadi.simulate`.
        **options
            Fields of :class:`~hssv_casadi.runtime.run_config.RunConfig` overriding
            ``config``'s.

        Returns
        -------
        SimResult
            The recorded trajectory and its metrics.

        Raises
        ------
        ParameterError
            Bad input, before any work (e.g. a LADRC order the library was not built for).
        SimulationDiverged
            A state left its bound or became NaN/Inf: names the time and the state.
        """
        cfg = RunConfig.of(config, **options)
        if not isinstance(params, Params):
            raise ParameterError("params", params, "a hssv_casadi.Params")
        params = cfg.params_for(params)
        x0, t_final, dt, t0 = cfg.x0, cfg.t_final, cfg.dt, cfg.t0
        record_every, bounds, profile = cfg.record_every, cfg.bounds, cfg.profile
        locate_switches, cavity_memory = cfg.locate_switches, cfg.cavity_memory
        if params.ladrc.order != self.options.ladrc_order:
            raise ParameterError("Ladrc.order", params.ladrc.order,
                                 f"{self.options.ladrc_order}, the order the library was built "
                                 f"for (the only order the compiled loops support)")
        p = params.to_vector()
        dt, n_steps = check_run(p, dt=dt, t_final=t_final, t0=t0,
                                ladrc_order=self.options.ladrc_order)
        record_every = record_count(record_every, n_steps, 8 * (self.nx + self.ns))
        names = self.cl_states
        xinit = prepare_x0(x0, names)
        bound = bound_vector(names, bounds)

        table = as_knot_table(params, profile)
        if table is not None:
            check_table(table, params, self.options.ladrc_order)
        for name, flag in (("locate_switches", locate_switches),
                           ("cavity_memory", cavity_memory)):
            if flag not in (True, False):
                raise ParameterError(name, flag, "True or False")
        varying = table is not None and not table.constant
        if cfg.sampled:
            for name, on in (("profile", varying), ("locate_switches", locate_switches),
                             ("cavity_memory", cavity_memory)):
                if on:
                    raise ParameterError(name, True if name != "profile" else "a varying "
                                         "profile", "off with sensors and a sampled controller "
                                         "(not built together)")
        if locate_switches and varying:
            raise ParameterError("locate_switches", True, "False with a varying profile (not "
                                                          "built together)")
        if table is not None and not varying:
            p = table.params[0].to_vector()     # the profile's V, sigma and set point
        if cavity_memory:   # on the vectors flown (a constant profile's, not params')
            check_cavity_memory([table.vectors() if varying else p], dt, where="profile")
        extra: dict = {}
        kw = dict(t0=float(t0), dt=dt, n_steps=n_steps, record_every=int(record_every),
                  bound=bound)
        if cavity_memory and varying:
            raw = self.run_raw_profile_memory(xinit, np.array(table.times), table.vectors(),
                                              **kw)
            extra["cavity_memory"] = {"delay_s": "following the distance travelled"}
        elif cavity_memory:
            if locate_switches:
                raw, extra["split_steps"] = self.run_raw_located(xinit, p, memory=True, **kw)
            else:
                raw = self.run_raw_memory(xinit, p, **kw)
            extra["cavity_memory"] = {"delay_s": params.vehicle.L / params.vehicle.V}
        elif cfg.sampled:
            sc = sampled.sampler_config(cfg.sensors, cfg.controller, dt)
            raw, aux = self.run_raw_sampled(xinit, p, sc, cfg.controller.pc, cfg.noise_seed,
                                            cfg.noise_run, **kw)
            extra["sampled"] = {"sensors": cfg.sensors.name or ",".join(
                cfg.sensors.measurement_names()), "rate_hz": cfg.sensors.rate_hz,
                "steps_per_sample": int(sc[1]), "controller": cfg.controller.kind,
                "noise_seed": cfg.noise_seed, "noise_run": cfg.noise_run}
            aux_names, aux_units = sampled.sampled_signal_names(cfg.sensors, cfg.controller)
            extra["aux"] = (aux, aux_names, aux_units, int(sc[1]))
        elif locate_switches:
            raw, extra["split_steps"] = self.run_raw_located(xinit, p, **kw)
        elif varying:
            raw = self.run_raw_profile(xinit, np.array(table.times), table.vectors(), **kw)
        else:
            raw = self.run_raw(xinit, p, **kw)
        if table is not None:
            extra.update({"profile": table.describe(), "knot_table": table})
        n_rows = raw.x.shape[0]
        if raw.status != 0:
            n_rows = (raw.fail_step - 1) // record_every + 1 if raw.fail_step > 0 else 0
        # The C loop checks the states; a signal (a command K x with a huge K) can still
        # overflow: such a row ends the trajectory as a divergence, never a returned Inf/NaN.
        ok = np.isfinite(raw.x[:n_rows]).all(axis=1) & np.isfinite(raw.signals[:n_rows]).all(axis=1)
        if not ok.all():
            r = int(np.argmin(ok))
            bad_sig = [s for s, v in zip(layout.SIGNALS, raw.signals[r]) if not np.isfinite(v)]
            time = float(t0) + dt * record_every * np.arange(r)
            partial = SimResult(time=time, states=raw.x[:r], signals=raw.signals[:r],
                                state_names=names, params=params, dt=dt,
                                record_every=int(record_every)) if r > 1 else None
            raise SimulationDiverged(float(t0) + r * record_every * dt,
                                     dict(zip(names, (float(v) for v in raw.x[r]))),
                                     f"signals {', '.join(bad_sig) or 'states'} not finite",
                                     partial=partial)
        time = float(t0) + dt * record_every * np.arange(n_rows)
        aux = {}
        if "aux" in extra:     # the sampled loop's measurements and estimate, as signals
            a, a_names, a_units, every = extra.pop("aux")
            n_ticks = ((n_rows - 1) * record_every) // every + 1 if n_rows else 0
            aux = dict(aux=a[:n_ticks], aux_names=a_names, aux_units=a_units, aux_every=every)
        result = SimResult(time=time, states=raw.x[:n_rows], signals=raw.signals[:n_rows],
                           state_names=names, params=params, dt=dt, record_every=int(record_every),
                           extra=extra, **aux)
        if raw.status != 0:
            t_fail = float(t0) + raw.fail_step * dt
            state = dict(zip(names, (float(v) for v in raw.x_fail)))
            bad = [n for n, v, b in zip(names, raw.x_fail, bound) if not abs(v) <= b]
            raise SimulationDiverged(t_fail, state,
                                     f"|{', '.join(bad)}| beyond bound or not finite",
                                     partial=result if n_rows > 1 else None)
        return result


def _refuse(path: Path, why: str) -> LibraryError:
    return LibraryError(f"{path}: {why}. Rebuild it with `{REBUILD}` (in the repository root).")


@lru_cache(maxsize=8)
def _graph_hash(options: BuildOptions) -> str:
    """The hash of the in-memory model's graphs: fixed for the life of the process, and
    serialising them is most of a library check (about 14 ms), which every sweep chunk does."""
    return identity.graph_hash(build(options))


def check_manifest(directory: Path) -> dict:
    """Read and verify ``manifest.json`` against the sources on disk and the model in memory."""
    mpath = directory / "manifest.json"
    manifest = artifacts.read_manifest(directory)
    if manifest.get("casadi_version") != ca.__version__:
        raise _refuse(mpath, f"generated with CasADi {manifest.get('casadi_version')}, this "
                             f"environment has {ca.__version__}")
    try:
        options = BuildOptions(**manifest["options"])
    except (TypeError, ValueError) as exc:
        raise _refuse(mpath, f"malformed manifest: options ({exc})") from None
    if manifest.get("graph_sha256") != _graph_hash(options):
        raise _refuse(mpath, "stale: the model's graph changed since the code was generated")
    if list(manifest.get("param_names", [])) != list(layout.param_names()):
        raise _refuse(mpath, "stale: the parameter order changed")
    c_path = directory / (identity.C_BASENAME + ".c")
    if artifacts.sha_text(c_path) != manifest["c_sha256"]:       # missing, edited, not text
        raise _refuse(c_path, "the generated C does not match its manifest (missing or edited)")
    artifacts.check_inputs(directory, manifest, _DEFAULT_DIR.parent)
    return manifest


def load_compiled(directory: str | os.PathLike | None = None) -> CompiledModel:
    """Load and verify the compiled library in ``directory`` (default: ``generated/``).

    The manifest, the generated C, the inputs it was generated from and the library's own
    build id are checked before the library is used.

    Parameters
    ----------
    directory : str or os.PathLike, optional
        The folder holding ``manifest.json`` and ``libhssv.so``; default the repository's
        ``generated/`` (written by ``make build``).

    Returns
    -------
    CompiledModel
        The loaded library; its :meth:`CompiledModel.simulate` runs the closed loop.

    Raises
    ------
    LibraryError
        Missing, stale or foreign library, with the file and the command that rebuilds it.
    """
    directory = Path(directory) if directory is not None else default_library_dir()
    manifest = check_manifest(directory)
    lib_path = directory / identity.LIB_NAME
    if not lib_path.is_file():
        raise _refuse(lib_path, "no compiled library")
    artifacts.check_library_file(lib_path, manifest, "build_id")
    lib = _open_checked(lib_path, "hssv_build_id", manifest["build_id"], "library")
    return CompiledModel(directory, manifest, lib)


def _open_checked(lib_path: Path, id_symbol: str, expected: str, kind: str) -> ctypes.CDLL:
    """Open a library and check the build id it reports against the manifest's."""
    try:
        lib = ctypes.CDLL(str(lib_path.resolve()))
        getattr(lib, id_symbol).restype = ctypes.c_char_p
        built = getattr(lib, id_symbol)().decode()
    except (OSError, AttributeError) as exc:
        raise _refuse(lib_path, f"not a hssv_casadi {kind} ({exc})") from None
    if built != expected:
        raise _refuse(lib_path, f"foreign or stale {kind}: built from {built[:16]}, the "
                                f"generated code is {expected[:16]}")
    return lib


def open_batch_library(directory: str | os.PathLike | None = None) -> tuple[Path, dict,
                                                                           ctypes.CDLL]:
    """Verify and open the batch library (``libhssv_batch.so``) of ``directory``.

    The same manifest checks as :func:`load_compiled`, plus: the translated vector step
    (``hssv_step_simd.h``) matches its manifest entry and the library reports the manifest's
    ``batch_build_id`` (so a batch library left from older sources is refused).
    """
    directory = Path(directory) if directory is not None else default_library_dir()
    manifest = check_manifest(directory)
    if not isinstance(manifest.get("batch_build_id"), str) or \
            not isinstance(manifest.get("batch_step_simd_sha256"), str):
        raise _refuse(directory / "manifest.json", "no batch library in this build")
    simd = directory / "hssv_step_simd.h"
    if artifacts.sha_text(simd) != manifest["batch_step_simd_sha256"]:
        raise _refuse(simd, "the translated vector step does not match its manifest")
    lib_path = directory / identity.BATCH_LIB_NAME
    if not lib_path.is_file():
        raise _refuse(lib_path, "no compiled batch library")
    artifacts.check_library_file(lib_path, manifest, "batch_build_id", "batch library")
    lib = _open_checked(lib_path, "hssv_batch_build_id", manifest["batch_build_id"],
                        "batch library")
    return directory, manifest, lib
