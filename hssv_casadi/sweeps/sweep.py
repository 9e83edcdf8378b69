"""Sweeps: sample sets of named parameters and initial states, run in chunks on an Executor.

>>> import tempfile, hssv_casadi as hc
>>> from hssv_casadi.sweeps import RandomUniform, Sweep, run_sweep
>>> base = hc.Params(K=hc.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
>>> sw = Sweep(base=base, samples=RandomUniform({"vehicle.V": (67.5, 82.5)}, n=8, seed=1),
...            t_final=0.2)
>>> res = run_sweep(sw, tempfile.mkdtemp(), progress=False)
>>> len(res), bool(res.value("vehicle.V").min() >= 67.5)
(8, True)

* Names are ``"group.field"`` of :class:`~hssv_casadi.model.params.Params` (``"vehicle.V"``,
  ``"actuators.delta_max"``, ``"disturbance.amplitude"``, ...) or ``"x0.<state>"`` of the
  closed-loop initial state (``"x0.z"``, ``"x0.w"``); an unknown name is refused by name.
* The samples are split into chunks of ``chunk_size``; chunk c of a random sample draws from
  its own seed (child c of ``SeedSequence(seed)``), a Latin hypercube is drawn whole from the
  seed, so the samples and the results do not depend on how many workers run the chunks.
* Each chunk runs in one call of the batch library (:mod:`hssv_casadi.runtime.batch`) in a worker,
  which loads (or, if missing or stale, builds) the library itself from the source tree and
  checks its build id against the one the sweep was planned with: no handle is pickled.
* Each finished chunk is written atomically to ``OUT/chunks/chunk_NNNNN.npz`` (bytes
  deterministic); ``OUT/sweep.json`` records the plan. Re-running the same sweep into the same
  folder skips finished chunks (resume); a different sweep there is refused.
* Any :class:`concurrent.futures.Executor` runs the chunks: serial (default), a local
  ``ProcessPoolExecutor`` (``workers=N``), or a Dask cluster's ``client.get_executor()``.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import math
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from concurrent.futures.process import BrokenProcessPool
from tqdm import tqdm

from ..base import vectors as layout
from ..control import scheduling
from ..base.errors import ParameterError
from ..base.files import atomic_write_json, jsonable
from ..model.params import Params
from ..base import validation
from ..model.profiles import KnotTable, Profile
from ..runtime.batch import ENGINES, METRIC_FIELDS, load_batch
from ..runtime.run_config import RunConfig
from ..runtime.checks import bound_vector, check_budget, check_run, check_servo_start
from .worker_library import ROOT, ensure_batch_library
from .collect import REFERENCE_FILE, SweepResult, collect, plan_hash, read_plan
from .editing import apply_sample, with_fields
from ..control.mpc.mpc_loop import MpcOptions, period_steps
from .mpc_chunks import reference_mpc, run_mpc_chunk
from .executor import check_main_guard, local_executor, retryable, shutdown_pool
from .chunk_files import chunk_is_valid, npz_bytes, write_chunk
from .samplers import Grid, LatinHypercube, RandomUniform, check_count


#: Result columns a sample keeps besides the raw metrics (the ``col_*`` arrays of a chunk).
N_RESULT_COLUMNS = 16


def sample_bytes(n_names: int, n_states: int) -> int:
    """Bytes a sweep holds a sample, in doubles: its values and its raw parameter vector
    (the pre-check), and twice its result row (x0, x_final, the raw metrics, the columns:
    once in the chunks read back, once in the collected arrays)."""
    row = n_names + 2 * n_states + len(METRIC_FIELDS) + N_RESULT_COLUMNS
    return 8 * (n_names + layout.N_PARAMS + 2 * row)


#: The run configuration's defaults (runtime.run_config), a sweep's too.
_RUN = RunConfig()


@dataclass(frozen=True)
class Sweep:
    """What to simulate: ``base`` parameters and initial state, varied by ``samples``."""

    base: Params
    samples: Grid | RandomUniform | LatinHypercube
    x0: tuple = _RUN.x0
    t_final: float = _RUN.t_final
    dt: float = _RUN.dt
    chunk_size: int = 256
    threads: int = 1
    engine: str = "auto"
    settling: bool = True
    bounds: dict = field(default_factory=dict)
    profile: object = None
    """None, or a :class:`hssv_casadi.model.profiles.Profile` every sample flies (its controller
    unchanged; docs/envelope.md): V and sigma then come from the profile's tables."""
    schedule: str | None = None
    """With a profile: None (``base``'s controller flown unchanged), or one of
    :data:`hssv_casadi.control.scheduling.SCHEDULES` for the scheduled design ``design``, as
    ``hssv simulate --schedule``: "none" designed once at the profile's first point with its
    trim, "grid" interpolated on the (V, sigma) grid (docs/envelope.md §2). Every sample
    flies that nominal knot table with its own changes applied at every knot (the design is
    not redone for the sample), started at the first knot's trim (servos at the trim angles)
    unless x0 gives the servo angles."""
    design: str | None = None
    """The scheduled design (one of :data:`hssv_casadi.control.scheduling.DESIGNS`), with a schedule."""
    mpc: object = None
    """None, or the :class:`hssv_casadi.control.mpc.MpcOptions` every sample is flown by (instead of
    ``base``'s K and LADRC; predicting with ``base``): each chunk then runs the MPC loop on
    the compiled plant, a sample at a time (:mod:`hssv_casadi.sweeps.mpc_chunks`)."""
    sensors: object = None
    """None (ideal sensors), or the :class:`hssv_casadi.model.sensors.SensorSuite` every sample's
    sampled ``controller`` reads (docs/sensors.md); sample i's noise is keyed by
    (``noise_seed``, i), so a chunk on any worker gives the numbers of the whole sweep."""
    controller: object = None
    """The :class:`hssv_casadi.runtime.sampled.SampledController` flown with ``sensors``."""
    noise_seed: int = 0
    """The sensor noise's seed."""

    def __post_init__(self) -> None:
        if not isinstance(self.base, Params):
            raise ParameterError("Sweep.base", self.base, "a hssv_casadi.Params")
        if self.profile is not None:
            if not isinstance(self.profile, Profile):
                raise ParameterError("Sweep.profile", self.profile, "a Profile or None")
            self.profile.check(self.base.vehicle)
            names = self.samples.axes if isinstance(self.samples, Grid) else self.samples.ranges
            for tab, name in (("speed", "vehicle.V"), ("sigma", "vehicle.sigma")):
                if getattr(self.profile, tab) and name in names:
                    raise ParameterError(f"samples {name!r}", "sampled",
                                         f"not sampled with a {tab} profile (the profile "
                                         f"sets it)")
        self._check_schedule()
        if self.mpc is not None:
            self._check_mpc()
        if self.sensors is not None and (self.mpc is not None or self.profile is not None):
            raise ParameterError("Sweep.sensors", self.sensors, "None with an MPC or a profile "
                                 "(the sampled loop flies constant parameters)")
        # sensors with their controller, the seed: RunConfig's checks
        RunConfig(sensors=self.sensors, controller=self.controller, noise_seed=self.noise_seed)
        check_count("Sweep.chunk_size", self.chunk_size)
        check_count("Sweep.threads", self.threads)
        validation.positive("Sweep.t_final", self.t_final)
        validation.positive("Sweep.dt", self.dt)
        validation.flag("Sweep.settling", self.settling)
        if not isinstance(self.engine, str) or self.engine not in ENGINES:
            raise ParameterError("Sweep.engine", self.engine, f"one of {ENGINES}")
        if not isinstance(self.bounds, dict):
            raise ParameterError("Sweep.bounds", self.bounds, "a dict of state name -> bound")
        nx = len(layout.PLANT_STATES)
        ncl = len(layout.cl_states(self.base.ladrc.order))
        x0 = validation.real_array("Sweep.x0", self.x0, ((nx,), (ncl,)),
                                   f"{nx} plant states {layout.PLANT_STATES} or {ncl} "
                                   f"closed-loop states")
        object.__setattr__(self, "x0", tuple(float(v) for v in x0))
        self._check_size(ncl)
        # Before any work: each name at each end of its range (others at base) must make
        # valid Params, so a bad range fails here, by name, and not in a worker mid-sweep.
        for name, v, p, x in self._extremes():
            if p is None:
                raise ParameterError(f"samples {name!r}", v, f"values the model accepts ({x})")
            if self._table is not None and not name.startswith("x0."):
                for t, knot in zip(self._table.times, self._table.params):
                    try:
                        with_fields(knot, {name: float(v)})
                    except ParameterError as exc:
                        raise ParameterError(f"samples {name!r}", v, f"values the model "
                                             f"accepts at the schedule's knot t = {t:g} s "
                                             f"({exc})") from None

    def _check_size(self, ncl: int) -> None:
        """The sample count (a grid's: the product of its axes, in exact integers) held to
        the memory budget before any sample is drawn: every sample's values, raw vector
        (the pre-check) and result row (chunks and the collected arrays) at once."""
        if isinstance(self.samples, Grid):
            n = math.prod(len(v) for v in self.samples.axes.values())
            what = "a grid of " + " x ".join(str(len(v)) for v in self.samples.axes.values())
        else:
            n, what = self.samples.n, f"{self.samples.n} samples"
        check_budget("samples n", n, n, sample_bytes(len(self.samples.names), ncl),
                     f"a sweep ({what}) whose samples and results fit",
                     "fewer samples, or split the sweep over several folders")

    def check_samples(self, values: np.ndarray | None = None) -> None:
        """Refuse, before any work, a sweep with any sample that the model does not accept:
        every sample's Params groups are built (each distinct combination of a group's
        sampled values once, so a grid's axes cost their own sizes), at every knot of a
        schedule, along an unscheduled profile (``Profile.check``); with the MPC, each
        sample's servo angles of x0 within its angle limit. The check of each range's ends one
        name at a time (``__post_init__``) misses a corner of two ranges (e.g. a long body at a
        high sigma has no cavity past its transom), which then failed in a worker after chunks
        were written. The refusal names the first failing sample, its values and the
        constructor's reason."""
        values = self.sample_values() if values is None else values
        names = self.samples.names
        groups: dict[str, list[int]] = {}
        for i, n in enumerate(names):
            if not n.startswith("x0."):
                groups.setdefault(n.split(".", 1)[0], []).append(i)
        # every knot a sample flies (a schedule's table); a profile flown unscheduled is
        # checked as the worker checks it, along the profile (Profile.check)
        bases = [self.base] if self._table is None else list(self._table.params)
        along = self.profile if self._table is None and self.profile is not None else None
        for g, cols in groups.items():
            uniq, first = np.unique(values[:, cols], axis=0, return_index=True)
            order = np.argsort(first)
            for k in order:
                fields = {names[c].split(".", 1)[1]: float(v) for c, v in zip(cols, uniq[k])}
                for b in bases:
                    try:
                        made = dataclasses.replace(getattr(b, g), **fields)
                        if along is not None and g == "vehicle":
                            along.check(made)
                    except ParameterError as exc:
                        i = int(first[k])
                        shown = ", ".join(f"{names[c]} = {values[i, c]:g}"
                                          for c in range(len(names)))
                        at = "" if self._table is None else \
                            (f" at the schedule's knot V = {b.vehicle.V:g} m/s, sigma = "
                             f"{b.vehicle.sigma:g}")
                        raise ParameterError(f"sample {i} ({shown})", values[i].tolist(),
                                             f"values the model accepts{at} ({exc})") from None
        if self.mpc is not None:
            cl = layout.cl_states(self.base.ladrc.order)
            x = np.zeros((len(values), len(cl)))
            x[:, :len(self.x0)] = self.x0
            for i, n in enumerate(names):
                if n.startswith("x0."):
                    x[:, cl.index(n[3:])] = values[:, i]
            dmax = np.full(len(values), self.base.actuators.delta_max)
            if "actuators.delta_max" in names:
                dmax = values[:, names.index("actuators.delta_max")]
            bad = np.flatnonzero(np.any(np.abs(x[:, 4:6]) > dmax[:, None], axis=1))
            if bad.size:
                i = int(bad[0])
                try:
                    check_servo_start(x[i], cl, float(dmax[i]), where=f"sample {i} x0")
                except ParameterError as exc:
                    raise ParameterError(exc.name, exc.value,
                                         f"{exc.allowed}, with the MPC") from None

    def _check_schedule(self) -> None:
        """A schedule needs a profile and a scheduled design; its knot table is built here
        (every refusal of the scheduling code comes before any work)."""
        if self.schedule is None:
            if self.design is not None:
                raise ParameterError("Sweep.design", self.design, "None without a schedule")
            object.__setattr__(self, "_table", None)
            return
        if self.schedule not in scheduling.SCHEDULES:
            raise ParameterError("Sweep.schedule", self.schedule,
                                 f"one of {scheduling.SCHEDULES} or None")
        if self.profile is None:
            raise ParameterError("Sweep.schedule", self.schedule, "None without a profile")
        if self.mpc is not None:
            raise ParameterError("Sweep.schedule", self.schedule, "None with the MPC")
        if self.design not in scheduling.DESIGNS:
            raise ParameterError("Sweep.design", self.design,
                                 f"one of {scheduling.DESIGNS} (the scheduled designs)")
        names = self.samples.axes if isinstance(self.samples, Grid) else self.samples.ranges
        if self.design == "ladrc" and "ladrc.b" in names:
            raise ParameterError("samples 'ladrc.b'", "sampled", "not sampled with the "
                                 "scheduled LADRC (the schedule sets b)")
        table = scheduling.schedule_table(self.design, self.profile, self.base,
                                          schedule=self.schedule)
        object.__setattr__(self, "_table", table)

    def knot_tables(self, names, values) -> list | None:
        """One KnotTable a sample: the nominal schedule with the sample's Params changes
        (``names``/``values`` rows, initial states aside) applied at every knot; None without
        a schedule."""
        if self._table is None:
            return None
        nominal = self._table
        keep = [i for i, n in enumerate(names) if not n.startswith("x0.")]
        out = []
        for row in values:
            fields = {names[i]: float(row[i]) for i in keep}
            rows = tuple(with_fields(p, fields) for p in nominal.params)
            out.append(KnotTable(nominal.times, rows, nominal.profile, nominal.schedule))
        return out

    def start_state(self, x: np.ndarray) -> np.ndarray:
        """The closed-loop initial state of a scheduled sweep's runs: ``x`` with the servos at
        the first knot's trim unless x0 gives them."""
        x = np.array(x, float)
        if self._table is not None and len(self.x0) == len(layout.PLANT_STATES):
            x[4:6] = self._table.params[0].delta_ff
        return x

    def _check_mpc(self) -> None:
        """What the MPC loop would refuse, refused before any work."""
        if not isinstance(self.mpc, MpcOptions):
            raise ParameterError("Sweep.mpc", self.mpc, "a hssv_casadi.control.mpc.MpcOptions or None")
        if self.profile is not None:
            raise ParameterError("Sweep.profile", "given", "no profile with the MPC (its loop "
                                 "flies constant V and sigma)")
        if self.base.actuators.mode == "no_lag":
            raise ParameterError("Actuators.mode", "no_lag", "'limited' or 'ideal' with the "
                                 "MPC (its prediction has the servo lag)")
        for what, big, small in (("mpc period", self.mpc.period, self.dt),
                                 ("t_final", self.t_final, self.mpc.period)):
            k = big / small
            if abs(k - round(k)) > 1e-9 * k or round(k) < 1:
                raise ParameterError(what, big, f"a multiple of {small:g} s (the "
                                     f"{'step dt' if what == 'mpc period' else 'MPC period'})")

    def _extremes(self):
        """(name, value, Params or None, x0 or the refusal) at each end of each range."""
        spans = (self.samples.axes if isinstance(self.samples, Grid)
                 else self.samples.ranges)
        x = np.zeros(len(layout.cl_states(self.base.ladrc.order)))
        x[:len(self.x0)] = self.x0
        for name, vals in spans.items():
            for v in (min(vals), max(vals)):
                try:
                    p, xs = apply_sample(self.base, x, (name,), (v,))
                except ParameterError as exc:
                    yield name, v, None, exc
                    continue
                yield name, v, p, xs

    def check_runs(self, model, values: np.ndarray | None = None) -> None:
        """Refuse, before any work, a sweep whose runs the batch path would refuse on
        ``model`` (dt against the fastest mode or the reference sinusoid of any sample, the
        library's LADRC order, the bounds): the same check the worker does, done here, so a
        refused sweep writes nothing."""
        rows = [self.base.to_vector()]
        for name, v, p, _ in self._extremes():
            if p.ladrc.order != model.ladrc_order:
                raise ParameterError("Ladrc.order", p.ladrc.order,
                                     f"{model.ladrc_order}, the order the library was built for")
            rows.append(p.to_vector())
        # check_run's rules are maxima of one field each (servo and observer speed, the
        # reference's frequency), so each range's ends hold the worst case of every sample
        check_run(np.vstack(rows), dt=self.dt, t_final=self.t_final, t0=0.0,
                  ladrc_order=model.ladrc_order)
        bound_vector(model.cl_states, self.bounds or None, "Sweep.bounds")
        if self.mpc is not None:   # each sample is one MPC run recording every step
            nx, ns = len(model.cl_states), len(layout.SIGNALS)
            period_steps(self.mpc.period, self.dt, self.t_final, 1, 8 * (nx + ns))
        self.check_samples(values)

    @property
    def n(self) -> int:
        """The number of runs (the sampler's points)."""
        return self.samples.n

    @property
    def n_chunks(self) -> int:
        """The number of chunks of ``chunk_size`` runs (the last one may hold fewer)."""
        return -(-self.n // self.chunk_size)

    @property
    def run_config(self) -> RunConfig:
        """Every sample's run as a :class:`~hssv_casadi.runtime.run_config.RunConfig` (the
        base x0, horizon, step, bounds and profile; a sample's own x0 and tables override)."""
        return RunConfig(x0=tuple(self.x0), t_final=self.t_final, dt=self.dt,
                         bounds=self.bounds or None, profile=self.profile,
                         sensors=self.sensors, controller=self.controller,
                         noise_seed=self.noise_seed)

    def sample_values(self) -> np.ndarray:
        """(n, n_names) sample values (deterministic, independent of the workers)."""
        if isinstance(self.samples, RandomUniform) and \
                not isinstance(self.samples, LatinHypercube):
            return self.samples.values(self.chunk_size)  # one seed a chunk
        return self.samples.values()

    def plan(self) -> dict:
        """JSON description of the sweep; its hash identifies the sweep's folder."""
        return jsonable({
            "base": repr(self.base), "samples": type(self.samples).__name__,
            "sample_spec": dataclasses.asdict(self.samples), "x0": self.x0,
            "t_final": self.t_final, "dt": self.dt, "chunk_size": self.chunk_size,
            "engine": self.engine, "settling": self.settling, "bounds": self.bounds,
            "n": self.n, "n_chunks": self.n_chunks,
            **({"profile": self.profile.as_dict()} if self.profile is not None else {}),
            **({"schedule": self.schedule, "design": self.design}
               if self.schedule is not None else {}),
            **({"mpc": repr(self.mpc)} if self.mpc is not None else {}),
            **({"sensors": repr(self.sensors), "noise_seed": self.noise_seed,
                "controller_pc_sha256": hashlib.sha256(
                    np.asarray(self.controller.pc).tobytes()).hexdigest()}
               if self.sensors is not None else {}),
        })


@dataclass(frozen=True)
class ChunkTask:
    """One chunk, as shipped to a worker: plain data only."""

    index: int
    sweep: Sweep
    names: tuple[str, ...]
    values: np.ndarray
    build_id: str
    source_root: str
    library_dir: str | None


def _has_chunks(out: Path) -> bool:
    d = out / "chunks"
    return d.is_dir() and any(d.iterdir())


def run_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Run one chunk (in a worker): returns the arrays its file holds.

    Parameters
    ----------
    task : ChunkTask
        The sweep, the chunk's index and sample rows, the batch library's build id.

    Returns
    -------
    dict of str to numpy.ndarray
        The chunk's index, sampled values, initial and final states and metrics.

    Raises
    ------
    LibraryError
        The worker's batch library is not the build the sweep was planned with.
    """
    sw = task.sweep
    model = ensure_batch_library(task.build_id, task.source_root, task.library_dir)
    base_x = np.zeros(len(model.cl_states))
    base_x[:len(sw.x0)] = sw.x0
    base_x = sw.start_state(base_x)
    params, xs = [], []
    for row in task.values:
        p, x = apply_sample(sw.base, base_x, task.names, row)
        params.append(p if sw.profile is not None or sw.mpc is not None else p.to_vector())
        xs.append(x)
    if sw.mpc is not None:   # the MPC's loop, a sample at a time, on the compiled plant
        x_final, raw, cols = run_mpc_chunk(sw, params, xs, task.library_dir)
        out = {"chunk": np.array(task.index), "values": task.values, "x0": np.vstack(xs),
               "x_final": x_final, "raw": raw}
        out.update({f"col_{k}": v for k, v in cols.items()})
        return out
    tables = sw.knot_tables(task.names, task.values)
    # a sampled sweep: sample i's noise is run i's (its global index), whichever chunk it is in
    cfg = sw.run_config if sw.sensors is None else \
        RunConfig.of(sw.run_config, noise_run=task.index * sw.chunk_size)
    res = model.run(params if sw.profile is not None else np.vstack(params), np.vstack(xs),
                    cfg, threads=sw.threads, engine=sw.engine, settling=sw.settling,
                    profile=sw.profile if tables is None else tables)
    out = {"chunk": np.array(task.index), "values": task.values, "x0": res.x0,
           "x_final": res.x_final, "raw": res.raw}
    out.update({f"col_{k}": np.asarray(v, dtype=float) for k, v in res.columns().items()})
    return out


def reference_run(sweep: Sweep, model=None) -> dict:
    """The base run of ``sweep`` (its base Params from its base x0, one trajectory through the
    batch library): ``{"x0", "x_final", "diverged", "diverged_at_s"}``. Its final state is the
    loop's steady state (gravity moves it off zero) that an ROA map asks its runs to reach."""
    if sweep.mpc is not None:
        return reference_mpc(sweep, None if model is None else model.directory)
    model = model or load_batch()
    x = np.zeros(len(model.cl_states))
    x[:len(sweep.x0)] = sweep.x0
    r = model.run(sweep.base, x[None, :], sweep.run_config, settling=False, profile=None)
    return {"x0": x.tolist(), "x_final": r.x_final[0].tolist(),
            "diverged": bool(r.diverged[0]),
            "diverged_at_s": float(r.diverged_at_s[0]) if r.diverged[0] else None}


def run_sweep(sweep: Sweep, out: str | os.PathLike, *, executor: cf.Executor | None = None,
              workers: int | None = None, progress: bool | None = None,
              library_dir: str | os.PathLike | None = None,
              max_chunks: int | None = None, retries: int = 2) -> SweepResult | None:
    """Run ``sweep`` into folder ``out`` (resuming finished chunks) and collect the results.

    Parameters
    ----------
    sweep : Sweep
        The base Params, the samples, the chunk size and what each run records.
    out : str or os.PathLike
        The sweep folder: ``sweep.json``, ``chunks/``; created when missing, resumed when
        it holds this sweep's finished chunks.
    executor : concurrent.futures.Executor, optional
        Any Executor (e.g. a Dask ``client.get_executor()``); default serial in this
        process, or a ProcessPoolExecutor when ``workers`` > 1.
    workers : int, optional
        Local worker processes when no executor is given.
    progress : bool, optional
        Progress bar on stderr (default: when stderr is a terminal).
    library_dir : str or os.PathLike, optional
        The generated/ folder the workers load (default: theirs).
    max_chunks : int, optional
        Stop after submitting this many unfinished chunks (returns None): for tests and for
        splitting a long sweep over several sessions.
    retries : int, optional
        Times a chunk is resubmitted after its future failed for a reason outside the model
        (a lost worker, a result lost in transit: Dask's executor can report a finished task
        as a ``ValueError`` when the worker holding its result dies). Chunks are pure and
        deterministic, so a retried chunk writes the same bytes. hssv_casadi's own errors
        (bad parameters, a foreign library, a divergence) and interrupts are not retried.

    Returns
    -------
    SweepResult or None
        Every run's samples, final state and metrics in sample order; None when
        ``max_chunks`` stopped it before every chunk was done.

    Raises
    ------
    ParameterError
        ``out`` is a file or holds another sweep's chunks; ``workers`` > 1 asked for from the
        top level of a script without ``if __name__ == "__main__":`` (the worker processes
        import the script again; the error names the line); a run the run check refuses.
    LibraryError
        No valid batch library in ``library_dir``.
    """
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ParameterError("retries", retries, "an integer >= 0")
    if executor is None and workers is not None and workers > 1:
        check_main_guard(workers)  # before any work: the workers would re-run the script
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ParameterError("out", str(out), "a folder (this is a file)")
    plan = sweep.plan()
    p_hash = plan_hash(plan)
    model = load_batch(library_dir)
    build_id = model.manifest["batch_build_id"]
    values = sweep.sample_values()
    # every sample the sweep will run passes the run check, before the first write
    sweep.check_runs(model, values)
    pfile = out / "sweep.json"
    done_before = [c for c in range(sweep.n_chunks) if chunk_is_valid(out, c)]
    new_plan = True
    if pfile.exists():
        old = read_plan(out)
        same = old.get("plan_sha256") == p_hash and old.get("batch_build_id") == build_id
        if not same and (done_before or _has_chunks(out)):
            raise ParameterError("out", str(out), "an empty folder or one holding this same "
                                 "sweep from this same build (it holds another: use a new "
                                 "folder or delete it)")
        new_plan = not same  # a plan without a finished chunk (a refused run): replaced
    elif out.is_dir() and any(p.name != "chunks" for p in out.iterdir()):
        raise ParameterError("out", str(out), "a new or empty folder, or one a sweep wrote "
                             "(this one holds other files and no sweep.json)")
    # the base run before the first write too: what it refuses (an MPC without a trim
    # within the limits, say) leaves no folder behind
    reference = reference_run(sweep, model) if new_plan or \
        not (out / REFERENCE_FILE).is_file() else None
    if new_plan:
        atomic_write_json(pfile, {"plan_sha256": p_hash, "batch_build_id": build_id,
                                  "plan": plan})
    if reference is not None:
        atomic_write_json(out / REFERENCE_FILE, reference)
    names = sweep.samples.names
    todo = [c for c in range(sweep.n_chunks) if c not in set(done_before)]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    own = None
    if executor is None:
        executor, own = local_executor(workers)
    shown = sys.stderr.isatty() if progress is None else bool(progress)
    bar = tqdm(total=len(todo), desc=f"sweep {out.name}", unit="chunk",
               disable=not shown or len(todo) <= 1, file=sys.stderr)
    interrupted = False
    try:
        def submit(c):
            sl = slice(c * sweep.chunk_size, min((c + 1) * sweep.chunk_size, sweep.n))
            task = ChunkTask(c, sweep, names, values[sl], build_id, str(ROOT),
                             None if library_dir is None else str(library_dir))
            return executor.submit(run_chunk, task)

        futs, error = {}, None
        for c in todo:
            try:
                futs[submit(c)] = c
            except Exception as exc:  # a pool that broke meanwhile: finish what was submitted
                error = exc
                break
        attempts = dict.fromkeys(todo, 1)
        while futs:
            done, _ = cf.wait(futs, return_when=cf.FIRST_COMPLETED)
            for f in done:
                if f not in futs:  # resubmitted with the others of a broken pool
                    continue
                c = futs.pop(f)
                try:
                    arrays = f.result()
                except BaseException as exc:  # keep the chunks that do finish, then re-raise
                    if isinstance(exc, BrokenProcessPool) and own is not None \
                            and attempts[c] <= retries and error is None:
                        # a local worker died (killed, out of memory): the pool is broken
                        # for good, so start a new one and resubmit what it held
                        attempts[c] += 1
                        lost = [c] + [futs.pop(g) for g in list(futs)]
                        shutdown_pool(own)
                        executor, own = local_executor(workers)
                        try:
                            for cc in lost:
                                futs[submit(cc)] = cc
                            continue
                        except Exception as again:
                            exc = again
                    if retryable(exc) and attempts[c] <= retries and error is None:
                        attempts[c] += 1
                        try:
                            futs[submit(c)] = c
                            continue
                        except Exception as again:  # a broken pool refuses new work
                            exc = again
                    error = error or exc
                    continue
                write_chunk(out, c, npz_bytes(arrays))
                bar.update()
        if error is not None:
            raise error
    except KeyboardInterrupt:
        interrupted = True
        raise
    finally:
        bar.close()
        if own is not None:
            shutdown_pool(own, kill=interrupted)
    if max_chunks is not None and any(not chunk_is_valid(out, c)
                                      for c in range(sweep.n_chunks)):
        return None
    return collect(out, names, sweep.n_chunks)
