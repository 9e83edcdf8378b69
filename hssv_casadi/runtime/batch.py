"""Many closed-loop simulations in one compiled call: final states and metrics, no trajectories.

>>> import hssv_casadi as hc
>>> p = hc.Params(K=hc.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
>>> res = hc.load_batch().run([p] * 100, x0=[[0.05, 0, 0, 0]] * 100, t_final=0.5)
>>> len(res), bool(res.diverged.any()), res.metric("peak_delta_f_rate").shape
(100, False, (100,))

The C side (``codegen/batch_driver.c``, ``codegen/batch_block.c``) accumulates, per trajectory,
the metrics of :func:`hssv_casadi.runtime.metrics.summarize` while it steps, so memory does not grow
with the horizon. Two engines give bitwise equal results: ``scalar`` (one trajectory at a time
through the generated ``hssv_step_pd``) and ``simd`` (blocks of 8 or 4 trajectories in
lock-step through the same step translated to vector C). The settling time needs the final
depth, so it takes a second, bitwise identical pass over each trajectory (``settling=False``
skips it and halves the cost).
"""

from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from .run_config import RunConfig
from ..base import vectors as layout, validation
from .metrics import depth_setpoint
from ..base.errors import ParameterError
from ..model.params import Params, check_vectors
from ..model.profiles import KnotTable, Profile, as_knot_table
from .checks import bound_vector, check_cavity_memory, check_run
from .interrupt import call_interruptible
from . import sampled
from .library import open_batch_library
from .single_run import simulate

#: Columns of the raw metrics array, in the order of codegen/batch_common.h.
METRIC_FIELDS: tuple[str, ...] = (
    "peak_delta_c", "peak_delta_f", "peak_delta_c_rate", "peak_delta_f_rate",
    "n_delta_c_angle_limit", "n_delta_f_angle_limit", "n_delta_c_rate_limit",
    "n_delta_f_rate_limit", "peak_planing_force", "n_planing", "peak_abs_w", "z_final",
    "n_rows", "fail_step", "last_out",
)
ENGINES = ("auto", "scalar", "simd", "simd4", "simd8")


def _dptr(a: np.ndarray):
    return a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


@dataclass(frozen=True)
class BatchResult:
    """Final states and metrics of n trajectories (row i = trajectory i).

    Attributes
    ----------
    x_final : numpy.ndarray
        (n, nx) final closed-loop state, or the state that left the bounds (SI, radians).
    raw : numpy.ndarray
        (n, len(METRIC_FIELDS)) metrics as the C accumulated them (SI, counts of rows).
    p : numpy.ndarray
        (n, N_PARAMS) raw parameter vectors simulated.
    x0 : numpy.ndarray
        (n, nx) initial states.
    """

    x_final: np.ndarray
    raw: np.ndarray
    p: np.ndarray
    x0: np.ndarray
    state_names: tuple[str, ...]
    t0: float
    dt: float
    n_steps: int
    engine_width: int
    settling: bool
    params: tuple | None = None   # the Params objects, when the call was given them
    bounds: dict | tuple | None = None   # one dict for all runs, or one a run
    profiles: tuple | None = None   # one KnotTable a run when the runs flew a profile
    cavity_memory: bool = False     # the runs flew with the cavity's memory
    locate_switches: bool = False   # the runs took the switch-located steps
    #: (sensors, controller, noise_seed, run indices) when the runs flew a sampled controller
    sampled: tuple | None = None

    def __len__(self) -> int:
        return self.x_final.shape[0]

    def trajectory(self, i: int, record_every: int = 1, model=None):
        """Trajectory i, materialised on request by re-simulating it.

        The single-run path (:func:`hssv_casadi.simulate`) takes the same compiled step, so
        it gives the same numbers.

        Parameters
        ----------
        i : int
            The run's index (negative counts from the end).
        record_every : int, optional
            Keep every k-th step.
        model : CompiledModel, optional
            The single-run library; default :func:`hssv_casadi.load_compiled`.

        Returns
        -------
        SimResult
            The run's trajectory.

        Raises
        ------
        ParameterError
            The batch was run on raw vectors (no Params to re-simulate), or a bad ``i``.
        SimulationDiverged
            The run diverged (with the partial trajectory).
        """
        if self.params is None:
            raise ParameterError("params", "raw vectors", "Params objects in the batch call "
                                                          "to re-simulate a trajectory")
        i = validation.integer("i", i, lo=-len(self), hi=len(self) - 1,
                               allowed=f"a trajectory index in [0, {len(self) - 1}]")
        return simulate(self.params[i], model=model, x0=self.x0[i], t0=self.t0,
                        t_final=self.t0 + self.n_steps * self.dt, dt=self.dt,
                        record_every=record_every,
                        bounds=self.bounds[i] if isinstance(self.bounds, tuple) else self.bounds,
                        profile=None if self.profiles is None else self.profiles[i],
                        cavity_memory=self.cavity_memory,
                        locate_switches=self.locate_switches,
                        **({} if self.sampled is None else dict(
                            sensors=self.sampled[0], controller=self.sampled[1],
                            noise_seed=self.sampled[2], noise_run=int(self.sampled[3][i]))))

    def metric(self, name: str) -> np.ndarray:
        """A raw metric column by name (:data:`METRIC_FIELDS`), one value a run."""
        return self.raw[:, layout.index(METRIC_FIELDS, name)]

    @property
    def diverged(self) -> np.ndarray:
        """(n,) bool: the trajectory left its bounds (or became NaN/Inf)."""
        return self.metric("fail_step") >= 0

    @property
    def diverged_at_s(self) -> np.ndarray:
        """(n,) time of divergence [s], NaN where it did not diverge."""
        f = self.metric("fail_step")
        return np.where(f >= 0, self.t0 + f * self.dt, np.nan)

    @cached_property
    def settling_time_s(self) -> np.ndarray:
        """(n,) 2 % settling time of z as :func:`hssv_casadi.runtime.metrics.settling_time` defines it
        on the (partial) trajectory; NaN if not settled, not computed, or < 2 rows."""
        out = np.full(len(self), np.nan)
        rows = self.metric("n_rows").astype(np.int64)
        last = self.metric("last_out").astype(np.int64)
        for i in range(len(self)):
            if last[i] == -2 or rows[i] < 2:
                continue
            if last[i] == -1:
                out[i] = 0.0
                continue
            # time[k] = t0 + dt * k, as SimResult.time
            t_first, t_end = float(self.t0), float(self.t0) + self.dt * float(rows[i] - 1)
            t_last = float(self.t0) + self.dt * float(min(last[i] + 1, rows[i] - 1))
            out[i] = math.nan if t_last > t_first + 0.95 * (t_end - t_first) else t_last
        return out

    def columns(self) -> dict[str, np.ndarray]:
        """Named (n,) arrays in SI/deg as the summary reports them (for tables and files)."""
        dt = self.dt
        m = self.metric
        return {
            "diverged": self.diverged, "diverged_at_s": self.diverged_at_s,
            "delta_c_peak_deg": np.degrees(m("peak_delta_c")),
            "delta_f_peak_deg": np.degrees(m("peak_delta_f")),
            "delta_c_peak_rate_deg_s": np.degrees(m("peak_delta_c_rate")),
            "delta_f_peak_rate_deg_s": np.degrees(m("peak_delta_f_rate")),
            "delta_c_time_at_angle_limit_s": m("n_delta_c_angle_limit") * dt,
            "delta_f_time_at_angle_limit_s": m("n_delta_f_angle_limit") * dt,
            "delta_c_time_at_rate_limit_s": m("n_delta_c_rate_limit") * dt,
            "delta_f_time_at_rate_limit_s": m("n_delta_f_rate_limit") * dt,
            "peak_planing_force_N": m("peak_planing_force"),
            "time_in_planing_s": m("n_planing") * dt,
            "peak_abs_w_m_s": m("peak_abs_w"),
            "final_depth_m": m("z_final"),
            "final_depth_setpoint_m": self.depth_setpoints,
            "final_depth_error_m": m("z_final") - self.depth_setpoints,
            "settling_time_s": self.settling_time_s,
        }

    @cached_property
    def depth_setpoints(self) -> np.ndarray:
        """(n,) each run's depth set point at its last kept row [m]
        (:func:`hssv_casadi.runtime.metrics.depth_setpoint`), NaN where the loop has none."""
        rows = self.metric("n_rows")
        out = np.empty(len(self))
        for i in range(len(self)):
            t = float(self.t0) + self.dt * max(float(rows[i]) - 1.0, 0.0)
            tab = None if self.profiles is None else self.profiles[i]
            out[i] = depth_setpoint(self.p[i], t, None if tab is None else
                                    (tab.times, tab.vectors()))
        return out

    def summary(self, i: int) -> dict:
        """Trajectory i's metrics in the layout of :func:`hssv_casadi.runtime.metrics.summarize`
        (plus ``diverged_at_s``); empty but for that key when fewer than 2 rows were kept."""
        m = dict(zip(METRIC_FIELDS, (float(v) for v in self.raw[i])))
        fail = int(m["fail_step"])
        div = self.t0 + fail * self.dt if fail >= 0 else None
        if m["n_rows"] < 2:
            return {"diverged_at_s": div}
        names = layout.param_names()
        p = self.p[i]
        limits_on, lag_on = p[names.index("limits_on")], p[names.index("lag_on")]
        mode = "limited" if limits_on > 0.5 else ("ideal" if lag_on > 0.5 else "no_lag")
        dt = self.dt
        out: dict = {"actuator_mode": mode,
                     "delta_max_deg": math.degrees(p[names.index("delta_max")]),
                     "rate_max_deg_s": math.degrees(p[names.index("rate_max")])}
        for name in layout.INPUTS:
            out[name] = {
                "peak_deg": math.degrees(m[f"peak_{name}"]),
                "peak_rate_deg_s": math.degrees(m[f"peak_{name}_rate"]),
                "time_at_angle_limit_s": m[f"n_{name}_angle_limit"] * dt,
                "time_at_rate_limit_s": m[f"n_{name}_rate_limit"] * dt,
            }
        out["peak_planing_force_N"] = m["peak_planing_force"]
        out["time_in_planing_s"] = m["n_planing"] * dt
        out["peak_abs_w_m_s"] = m["peak_abs_w"]
        out["final_depth_m"] = m["z_final"]
        out["final_depth_setpoint_m"] = float(self.depth_setpoints[i])
        out["final_depth_error_m"] = m["z_final"] - out["final_depth_setpoint_m"]
        out["settling_time_s"] = float(self.settling_time_s[i])
        out["t_final_s"] = float(self.t0) + dt * float(int(m["n_rows"]) - 1)
        out["dt_s"] = dt
        out["diverged_at_s"] = div
        return out


class BatchModel:
    """The compiled batch engines. Build one with :func:`load_batch`."""

    def __init__(self, directory: Path, manifest: dict, lib: ctypes.CDLL) -> None:
        self.directory = directory
        self.manifest = manifest
        self._lib = lib
        pd = ctypes.POINTER(ctypes.c_double)
        f = lib.hssv_batch
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.c_long, pd, pd, ctypes.c_int, pd, pd, ctypes.c_int, ctypes.c_int,
                      ctypes.c_double, ctypes.c_double, ctypes.c_long, pd, ctypes.c_int,
                      ctypes.c_int, ctypes.c_int, pd, pd]
        g = lib.hssv_batch_sampled
        g.restype = ctypes.c_int
        g.argtypes = [ctypes.c_long, pd, pd, ctypes.c_double, ctypes.c_double, ctypes.c_long,
                      pd, ctypes.c_int, ctypes.c_int, ctypes.c_int, pd, pd, ctypes.c_uint64,
                      ctypes.POINTER(ctypes.c_uint64), pd, pd]
        self.nx = int(lib.hssv_batch_nx())
        if int(lib.hssv_batch_nmetrics()) != len(METRIC_FIELDS):
            raise RuntimeError("internal: batch_common.h and METRIC_FIELDS disagree")
        if int(lib.hssv_batch_np()) != layout.N_PARAMS:
            raise RuntimeError("internal: the batch library's parameter count differs")
        #: the widest vector engine this CPU runs (8, 4; 1 = none)
        self.simd_width = int(lib.hssv_batch_simd_width())
        self.ladrc_order = int(manifest["options"]["ladrc_order"])

    @property
    def cl_states(self) -> tuple[str, ...]:
        """The closed-loop state names of the library, in its order (from the manifest)."""
        return tuple(self.manifest["cl_states"])

    def _call_interruptible(self, *args) -> int:
        """``hssv_batch(*args)``, stoppable by Ctrl-C within a bounded time: the library's
        ``hssv_batch_stop`` flag, polled by the C loops every few thousand steps, set on a
        KeyboardInterrupt (:func:`.interrupt.call_interruptible`)."""
        return call_interruptible(self._lib, "hssv_batch_stop",
                                  lambda: self._lib.hssv_batch(*args))

    @staticmethod
    def _with_servos(params, cfg: RunConfig):
        """Params (one or a sequence) with the config's servo mode; raw vectors refused."""
        if isinstance(params, Params):
            return cfg.params_for(params)
        if isinstance(params, (list, tuple)) and all(isinstance(p, Params) for p in params):
            return [cfg.params_for(p) for p in params]
        raise ParameterError("servos", cfg.servos, "None with raw parameter vectors (the "
                                                   "servo mode is a field of Params)")

    def _params_matrix(self, params) -> np.ndarray:
        names = layout.param_names()
        what = (f"a hssv_casadi.Params, a sequence of them, or an (n, {layout.N_PARAMS}) "
                f"array of raw vectors (layout.param_names())")
        if isinstance(params, Params):
            params = [params]
        if isinstance(params, np.ndarray):
            rows_ = params.shape[0] if params.ndim == 2 else -1
            p = np.ascontiguousarray(validation.real_array(
                "params", params, ((rows_, layout.N_PARAMS),), what))
            if p.shape[0] < 1:
                raise ParameterError("params", params, "at least one parameter set")
            check_vectors(p)   # the constructors' rules: no raw row outside what Params allows
        elif isinstance(params, (str, bytes, dict)) or not hasattr(params, "__iter__"):
            raise ParameterError("params", params, what)
        else:
            rows = []
            for i, pr in enumerate(params):
                if not isinstance(pr, Params):
                    raise ParameterError(f"params[{i}]", pr, "a hssv_casadi.Params")
                if pr.ladrc.order != self.ladrc_order:
                    raise ParameterError(f"params[{i}].ladrc.order", pr.ladrc.order,
                                         f"{self.ladrc_order}, the order the library was built "
                                         f"for")
                rows.append(pr.to_vector())
            if not rows:
                raise ParameterError("params", params, "at least one parameter set")
            p = np.ascontiguousarray(np.vstack(rows))
        return p

    def _x0_matrix(self, x0, n: int) -> np.ndarray:
        names = self.cl_states
        npl = len(layout.PLANT_STATES)
        nx = len(names)
        a = validation.real_array("x0", x0, ((npl,), (nx,), (n, npl), (n, nx)),
                                  f"({n}, {npl}) plant states or ({n}, {nx}) closed-loop "
                                  f"states, or one row for all")
        if a.ndim == 1:
            a = np.broadcast_to(a, (n, a.shape[0]))
        if a.ndim != 2 or a.shape[0] != n or a.shape[1] not in (npl, len(names)):
            raise ParameterError("x0", f"array of shape {np.shape(x0)}",
                                 f"({n}, {npl}) plant states or ({n}, {len(names)}) closed-loop "
                                 f"states, or one row for all")
        if a.shape[1] == npl:
            a = np.hstack([a, np.zeros((n, len(names) - npl))])
        if not np.all(np.isfinite(a)):
            raise ParameterError("x0", "non-finite entries", "finite numbers")
        return np.ascontiguousarray(a)

    def run(self, params, x0=None, config: RunConfig | None = None, *, bounds=None,
            threads: int = 1, engine: str = "auto", settling: bool = True,
            **options) -> BatchResult:
        """Simulate every (params[i], x0[i]) with RK4 for the horizon, in one C call.

        Parameters
        ----------
        params : Params, sequence of Params, or numpy.ndarray
            One Params for every initial state, one a run, or (n, N_PARAMS) raw vectors
            (:meth:`Params.to_vector`).
        x0 : array_like, optional
            One initial state for all, or (n, 4) plant states [z [m], w [m/s], q [rad/s],
            theta [rad]] / (n, nx) closed-loop states (``cl_states`` order); default the
            config's ``x0`` for every run.
        config : RunConfig, optional
            What every run does (t_final, dt, t0, profile, cavity_memory, locate_switches,
            servos; bounds and x0 as defaults), as in :func:`hssv_casadi.simulate`. A batch
            keeps no trajectory: ``record_every`` other than 1 is refused.
        bounds : dict or sequence of dict, optional
            As in :func:`hssv_casadi.simulate` (state name -> bound on ``|state|``, SI),
            for every run; or a sequence of n such dicts, one per run; default the config's.
        threads : int, optional
            Worker threads, 1 to 64.
        engine : {"auto", "scalar", "simd", "simd4", "simd8"}, optional
            "auto" (widest vector engine this CPU runs, else scalar), "scalar", "simd" (the
            widest vector engine, refused without one), "simd4"/"simd8" (that width).
        settling : bool, optional
            Also compute the settling time (a second pass over every trajectory).
        **options
            Fields of :class:`~hssv_casadi.runtime.run_config.RunConfig` overriding
            ``config``'s: ``t_final``, ``dt``, ``t0`` [s] and the three below.
        profile : Profile, dict, KnotTable or sequence of KnotTable, optional
            (a RunConfig field) None; a :class:`hssv_casadi.model.profiles.Profile` (or dict of its tables)
            that every run flies with its own controller unchanged (needs Params); or one
            :class:`hssv_casadi.model.profiles.KnotTable` a run (a sequence, same knot
            times), e.g. scheduled controllers (docs/envelope.md).
        cavity_memory : bool, optional
            (a RunConfig field) The immersion from the cavity laid down one delay earlier (docs/envelope.md
            §5): L/V at constant parameters; along a varying profile the delay follows the
            distance travelled (one body length a run's table). ``dt`` below every run's
            shortest delay.
        locate_switches : bool, optional
            (a RunConfig field) The switch-located steps of :func:`hssv_casadi.simulate` (docs/envelope.md
            §4): constant parameters (a constant profile is), without ``cavity_memory``. In
            the vector engines the one full step every located step takes is the vector
            step, and a lane that crosses a switch takes its split pieces with the scalar
            step (docs/batch.md).
        sensors, controller, noise_seed, noise_run : optional
            (RunConfig fields) A sampled controller on a sensor suite (docs/sensors.md):
            run i's noise is keyed by (noise_seed, noise_run + i), so a chunk started at its
            global index reproduces the whole batch's runs; constant parameters only.

        Returns
        -------
        BatchResult
            Final states and metrics of the n runs (a diverged run is recorded, not
            raised); :meth:`BatchResult.trajectory` re-runs one to get its trajectory.

        Raises
        ------
        ParameterError
            Bad input (shapes, counts, engine, threads, step, horizon), before any work.
        """
        cfg = RunConfig.of(config, **options)
        if cfg.record_every != 1:
            raise ParameterError("record_every", cfg.record_every,
                                 "1 (a batch keeps final states and metrics, no trajectory)")
        x0 = cfg.x0 if x0 is None else x0
        bounds = cfg.bounds if bounds is None else bounds
        t_final, dt, t0, profile = cfg.t_final, cfg.dt, cfg.t0, cfg.profile
        cavity_memory, locate_switches = cfg.cavity_memory, cfg.locate_switches
        if cfg.servos is not None:
            params = self._with_servos(params, cfg)
        if engine not in ENGINES:
            raise ParameterError("engine", engine, f"one of {ENGINES}")
        if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) \
                or not 1 <= threads <= 64:
            raise ParameterError("threads", threads, "an integer in [1, 64]")
        validation.flag("settling", settling)
        tables = None
        if profile is not None:
            params, tables = self._profile_tables(params, profile)
        p = self._params_matrix(params)
        try:
            n_x0 = np.shape(x0)[0] if np.ndim(x0) == 2 else 1
        except ValueError:  # ragged
            raise ParameterError("x0", x0, "one initial state, or one a run") from None
        if p.shape[0] == 1 and n_x0 > 1:  # one parameter set for every initial state
            p = np.ascontiguousarray(np.repeat(p, n_x0, axis=0))
        n = p.shape[0]
        xin = self._x0_matrix(x0, n)
        dt, n_steps = check_run(p, dt=dt, t_final=t_final, t0=t0, ladrc_order=self.ladrc_order)
        cl = self.cl_states
        if bounds is None or isinstance(bounds, dict):
            bound = np.tile(bound_vector(cl, bounds), (n, 1))
        else:
            if isinstance(bounds, (str, bytes)) or not hasattr(bounds, "__iter__"):
                raise ParameterError("bounds", bounds, "a dict of state name -> bound, or a "
                                                       "sequence of such dicts (one a run)")
            bounds = tuple(bounds)
            if len(bounds) != n:
                raise ParameterError("bounds", f"{len(bounds)} dicts", f"one dict for all "
                                     f"runs or one per run ({n})")
            bound = np.vstack([bound_vector(cl, b, f"bounds[{i}]")
                               for i, b in enumerate(bounds)])
        width = {"auto": 0, "scalar": 1, "simd": self.simd_width, "simd4": 4, "simd8": 8}[engine]
        if engine != "auto" and width > self.simd_width:
            raise ParameterError("engine", engine, f"'scalar', 'auto' or a width this CPU runs "
                                                   f"(widest: {self.simd_width})")
        xf = np.empty((n, self.nx))
        met = np.empty((n, len(METRIC_FIELDS)))
        knot_t = np.zeros(1)
        knot_p = np.zeros(1)
        n_knots = 0
        if tables is not None:
            if len(tables) == 1 and n > 1:
                tables = tables * n
            if len(tables) != n:
                raise ParameterError("profile", f"{len(tables)} knot tables",
                                     f"one for all runs or one per run ({n})")
            if all(t.constant for t in tables):
                # the constant-parameter engine on the table's parameters (the profile's V,
                # sigma and set point), as the single run flies a constant table
                p = np.ascontiguousarray(np.vstack([t.vectors()[:1] for t in tables]))
                dt, n_steps = check_run(p, dt=dt, t_final=t_final, t0=t0,
                                        ladrc_order=self.ladrc_order)
            else:
                n_knots = len(tables[0].times)
                knot_t = np.array(tables[0].times)
                knot_p = np.ascontiguousarray(np.vstack([t.vectors() for t in tables]))
                for i, t in enumerate(tables):
                    if t.params[0].ladrc.order != self.ladrc_order:
                        raise ParameterError(f"profile[{i}]", "a knot table",
                                             f"LADRC order {self.ladrc_order}")
        for name, flag in (("cavity_memory", cavity_memory),
                           ("locate_switches", locate_switches)):
            if flag not in (True, False):
                raise ParameterError(name, flag, "True or False")
        if locate_switches:   # the single run's rules (runtime.library), then the engine's
            if n_knots:
                raise ParameterError("locate_switches", True, "False with a varying profile "
                                                              "(not built together)")
            if cavity_memory:
                raise ParameterError("cavity_memory", True, "False with locate_switches (not "
                                                            "built together)")
        if cavity_memory:   # one history a lane of each thread's block
            check_cavity_memory([t.vectors() for t in tables] if n_knots else list(p), dt,
                                copies=int(threads) * max(width or self.simd_width, 1))
        smp_info = None
        if cfg.sampled:     # the single run's refusals (runtime.library), by name
            for name, on in (("profile", bool(n_knots)), ("locate_switches", locate_switches),
                             ("cavity_memory", cavity_memory)):
                if on:
                    raise ParameterError(name, True if name != "profile" else "a varying "
                                         "profile", "off with sensors and a sampled controller "
                                         "(not built together)")
            sc = np.ascontiguousarray(np.tile(sampled.sampler_config(cfg.sensors,
                                                                     cfg.controller, dt),
                                              (n, 1)))
            pcs = np.ascontiguousarray(np.tile(cfg.controller.pc, (n, 1)))
            if cfg.noise_run + n - 1 > 2**63 - 1:
                raise ParameterError("noise_run", cfg.noise_run, f"<= 2^63 - {n}")
            runs = np.arange(n, dtype=np.uint64) + np.uint64(cfg.noise_run)
            smp_info = (cfg.sensors, cfg.controller, cfg.noise_seed, runs)
            args = (n, _dptr(xin), _dptr(p), float(t0), dt, n_steps, _dptr(bound),
                    int(bool(settling)), int(threads), width, _dptr(sc), _dptr(pcs),
                    ctypes.c_uint64(cfg.noise_seed),
                    runs.ctypes.data_as(ctypes.POINTER(ctypes.c_uint64)), _dptr(xf), _dptr(met))
            used = call_interruptible(self._lib, "hssv_batch_stop",
                                      lambda: self._lib.hssv_batch_sampled(*args))
        else:
            used = self._call_interruptible(
                n, _dptr(xin), _dptr(p), n_knots, _dptr(knot_t), _dptr(knot_p),
                int(cavity_memory), int(bool(locate_switches)), float(t0), dt, n_steps,
                _dptr(bound), int(bool(settling)), int(threads), width, _dptr(xf), _dptr(met))
        if used < 0:
            raise RuntimeError(f"hssv_batch failed with status {used}")
        if cavity_memory and np.isnan(met).any():
            raise RuntimeError("hssv_batch: no memory for the cavity history of some runs")
        if isinstance(params, Params):
            objs = (params,) * n
        elif isinstance(params, np.ndarray):
            objs = None
        else:
            objs = tuple(params)
            if len(objs) == 1 and n > 1:  # one parameter set shared by every initial state
                objs = objs * n
        return BatchResult(x_final=xf, raw=met, p=p, x0=xin, state_names=cl, t0=float(t0),
                           dt=dt, n_steps=n_steps, engine_width=int(used),
                           settling=bool(settling), params=objs, bounds=bounds,
                           profiles=None if tables is None else tuple(tables),
                           cavity_memory=bool(cavity_memory),
                           locate_switches=bool(locate_switches), sampled=smp_info)

    @staticmethod
    def _profile_tables(params, profile):
        """(the Params at each run's first knot, one KnotTable a run) for ``profile``."""
        if isinstance(profile, (Profile, dict)):
            objs = [params] if isinstance(params, Params) else list(params)
            if not all(isinstance(o, Params) for o in objs):
                raise ParameterError("params", "raw vectors", "Params objects with a Profile")
            tables = [as_knot_table(o, profile) for o in objs]
            if tables[0] is None:  # an empty profile
                return params, None
            return params, tables
        tables = [profile] if isinstance(profile, KnotTable) else list(profile)
        for i, t in enumerate(tables):
            if not isinstance(t, KnotTable):
                raise ParameterError(f"profile[{i}]", t, "a KnotTable")
            if t.times != tables[0].times:
                raise ParameterError(f"profile[{i}].times", t.times,
                                     f"the knot times of profile[0] {tables[0].times}")
        firsts = [t.params[0] for t in tables]
        return (firsts[0] if len(firsts) == 1 else firsts), tables


_CACHE: dict[str, BatchModel] = {}


def load_batch(directory: str | os.PathLike | None = None) -> BatchModel:
    """Load and verify the batch library in ``directory`` (default: ``generated/``).

    Cached per process (each worker process opens its own, never a pickled handle).

    Parameters
    ----------
    directory : str or os.PathLike, optional
        The folder holding ``manifest.json`` and ``libhssv_batch.so``; default the
        repository's ``generated/`` (written by ``make build``).

    Returns
    -------
    BatchModel
        The loaded batch library (many closed-loop runs in one C call).

    Raises
    ------
    LibraryError
        Missing, stale or foreign library, with the file and the command that rebuilds it.
    """
    d, manifest, lib = open_batch_library(directory)
    key = str(d.resolve()) + manifest["batch_build_id"]
    if key not in _CACHE:
        _CACHE[key] = BatchModel(d, manifest, lib)
    return _CACHE[key]
