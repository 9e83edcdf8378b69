"""Sweeps: sample sets of named parameters and initial states, run in chunks on an Executor.

>>> from hssv_casadi.sweep import Sweep, Grid, RandomUniform, run_sweep   # doctest: +SKIP
>>> sw = Sweep(base=params, samples=RandomUniform({"vehicle.V": (67.5, 82.5)}, n=1000, seed=1))
>>> res = run_sweep(sw, "out/mc", workers=2)                             # doctest: +SKIP

* Names are ``"group.field"`` of :class:`~hssv_casadi.params.Params` (``"vehicle.V"``,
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
import io
import json
import math
import os
import subprocess
import sys
import time
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import layout
from .errors import LibraryError, ParameterError, SimulationDiverged
from .files import repository_root, jsonable, atomic_write_bytes, atomic_write_json
from .params import Params

ROOT = repository_root()
_GROUPS = ("vehicle", "actuators", "ladrc", "reference", "disturbance")


def parameter_names(ladrc_order: int = 2) -> tuple[str, ...]:
    """Every name a sample set may use."""
    base = Params()
    names = []
    for g in _GROUPS:
        obj = getattr(base, g)
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                names.append(f"{g}.{f.name}")
    names += [f"x0.{s}" for s in layout.cl_states(ladrc_order)]
    return tuple(names)


def check_name(name: str, where: str = "parameter") -> str:
    allowed = parameter_names()
    if name not in allowed:
        raise ParameterError(f"{where} {name!r}", name, f"one of {allowed}")
    return name


def base_value(base: Params, name: str) -> float:
    """The value of parameter ``name`` ("group.field") in ``base`` (not an initial state)."""
    g, f = check_name(name).split(".", 1)
    if g == "x0":
        raise ParameterError(name, "an initial state", "a Params field (group.field)")
    return float(getattr(getattr(base, g), f))


def relative_range(base: Params, name: str, rel: float) -> tuple[float, float]:
    """(low, high): the value of ``name`` in ``base`` times 1 -+ ``rel``, ordered (so a
    negative value works too)."""
    v = base_value(base, name)
    lo, hi = sorted((v * (1.0 - rel), v * (1.0 + rel)))
    return lo, hi


def _count(name: str, n) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ParameterError(name, n, "an integer >= 1")
    return int(n)


def _range(name: str, r) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in r)
    except (TypeError, ValueError):
        raise ParameterError(name, r, "a (low, high) pair of numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or not hi > lo:
        raise ParameterError(name, r, "a non-empty range: finite low < high")
    return lo, hi


@dataclass(frozen=True)
class Grid:
    """Full-factorial grid: ``axes`` maps a name to its values (first axis varies slowest)."""

    axes: dict

    def __post_init__(self) -> None:
        if not self.axes:
            raise ParameterError("Grid.axes", self.axes, "at least one named axis")
        clean = {}
        for k, v in self.axes.items():
            check_name(k)
            a = np.asarray(v, dtype=float).ravel()
            if a.size < 1 or not np.all(np.isfinite(a)):
                raise ParameterError(f"Grid.axes[{k!r}]", v, "a non-empty list of finite values")
            clean[k] = tuple(float(x) for x in a)
        object.__setattr__(self, "axes", clean)

    @staticmethod
    def linspace(name: str, lo: float, hi: float, n: int) -> tuple[str, tuple[float, ...]]:
        lo, hi = _range(f"grid {name!r}", (lo, hi))
        n = _count(f"grid {name!r} n", n)
        return name, tuple(float(v) for v in np.linspace(lo, hi, n))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.axes)

    @property
    def n(self) -> int:
        return int(np.prod([len(v) for v in self.axes.values()]))

    def values(self, n_chunks: int, chunk_size: int) -> np.ndarray:
        mesh = np.meshgrid(*[np.array(v) for v in self.axes.values()], indexing="ij")
        return np.column_stack([m.ravel() for m in mesh])


@dataclass(frozen=True)
class RandomUniform:
    """``n`` independent uniform samples of each named range; chunk c uses its own seed."""

    ranges: dict
    n: int
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.ranges:
            raise ParameterError("RandomUniform.ranges", self.ranges, "at least one name")
        object.__setattr__(self, "ranges", {check_name(k): _range(f"range {k!r}", v)
                                            for k, v in self.ranges.items()})
        _count("samples n", self.n)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.ranges)

    def values(self, n_chunks: int, chunk_size: int) -> np.ndarray:
        lo = np.array([r[0] for r in self.ranges.values()])
        hi = np.array([r[1] for r in self.ranges.values()])
        seeds = np.random.SeedSequence(self.seed).spawn(n_chunks)
        parts = []
        for c, s in enumerate(seeds):
            m = min(chunk_size, self.n - c * chunk_size)
            u = np.random.default_rng(s).random((m, lo.size))
            parts.append(lo + (hi - lo) * u)
        return np.vstack(parts)


@dataclass(frozen=True)
class LatinHypercube(RandomUniform):
    """Latin hypercube of ``n`` samples over the named ranges (scipy.stats.qmc, seeded)."""

    def values(self, n_chunks: int, chunk_size: int) -> np.ndarray:
        from scipy.stats import qmc

        lo = np.array([r[0] for r in self.ranges.values()])
        hi = np.array([r[1] for r in self.ranges.values()])
        u = qmc.LatinHypercube(d=lo.size, seed=np.random.default_rng(self.seed)).random(self.n)
        return lo + (hi - lo) * u


@dataclass(frozen=True)
class Sweep:
    """What to simulate: ``base`` parameters and initial state, varied by ``samples``."""

    base: Params
    samples: Grid | RandomUniform | LatinHypercube
    x0: tuple = (0.05, 0.0, 0.0, 0.0)
    t_final: float = 2.0
    dt: float = 1.0e-4
    chunk_size: int = 256
    threads: int = 1
    engine: str = "auto"
    settling: bool = True
    bounds: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.base, Params):
            raise ParameterError("Sweep.base", self.base, "a hssv_casadi.Params")
        _count("Sweep.chunk_size", self.chunk_size)
        _count("Sweep.threads", self.threads)
        object.__setattr__(self, "x0", tuple(float(v) for v in self.x0))
        # Before any work: each name at each end of its range (others at base) must make
        # valid Params, so a bad range fails here, by name, and not in a worker mid-sweep.
        spans = (self.samples.axes if isinstance(self.samples, Grid)
                 else self.samples.ranges)
        x = np.zeros(len(layout.cl_states(self.base.ladrc.order)))
        for name, vals in spans.items():
            for v in (min(vals), max(vals)):
                try:
                    apply_sample(self.base, x, (name,), (v,))
                except ParameterError as exc:
                    raise ParameterError(f"samples {name!r}", v,
                                         f"values the model accepts ({exc})") from None

    @property
    def n(self) -> int:
        return self.samples.n

    @property
    def n_chunks(self) -> int:
        return -(-self.n // self.chunk_size)

    def sample_values(self) -> np.ndarray:
        """(n, n_names) sample values (deterministic, independent of the workers)."""
        return self.samples.values(self.n_chunks, self.chunk_size)

    def plan(self) -> dict:
        """JSON description of the sweep; its hash identifies the sweep's folder."""
        return jsonable({
            "base": repr(self.base), "samples": type(self.samples).__name__,
            "sample_spec": dataclasses.asdict(self.samples), "x0": self.x0,
            "t_final": self.t_final, "dt": self.dt, "chunk_size": self.chunk_size,
            "engine": self.engine, "settling": self.settling, "bounds": self.bounds,
            "n": self.n, "n_chunks": self.n_chunks,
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


def with_fields(base: Params, fields: dict) -> Params:
    """``base`` with each ``"group.field": value`` of ``fields`` set (validated, as every
    Params; the groups are those of :class:`~hssv_casadi.params.Params`)."""
    groups: dict[str, dict] = {}
    for name, v in fields.items():
        g, f = name.split(".", 1)
        groups.setdefault(g, {})[f] = v
    kw = {g: dataclasses.replace(getattr(base, g), **fs) for g, fs in groups.items()}
    return dataclasses.replace(base, **kw) if kw else base


def apply_sample(base: Params, x0: np.ndarray, names, row) -> tuple[Params, np.ndarray]:
    """The Params and closed-loop initial state of one sample: ``row[i]`` set on ``names[i]``
    of ``base`` and ``x0`` (validated, as every Params)."""
    fields = {}
    x = x0.copy()
    cl = layout.cl_states(base.ladrc.order)
    for name, v in zip(names, row):
        if name.startswith("x0."):
            x[cl.index(name[3:])] = v
        else:
            fields[name] = float(v)
    return with_fields(base, fields), x


def ensure_batch_library(build_id: str, source_root: str | os.PathLike = ROOT,
                         library_dir: str | os.PathLike | None = None):
    """The batch library of this build, loaded in this process; built with ``make build`` in
    ``source_root`` if missing or stale (under a file lock), and refused if its build id is
    not ``build_id`` (the worker's sources differ from the planner's)."""
    from .runtime.batch import load_batch

    try:
        model = load_batch(library_dir)
    except LibraryError:
        import fcntl

        root = Path(source_root)
        with open(root / "generated" / ".build.lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            try:
                model = load_batch(library_dir)
            except LibraryError:
                subprocess.run(["make", "-C", str(root), "build"], check=True,
                               stdout=subprocess.DEVNULL)
                model = load_batch(library_dir)
    if model.manifest["batch_build_id"] != build_id:
        raise LibraryError(f"worker library {model.manifest['batch_build_id'][:16]} is not the "
                           f"sweep's {build_id[:16]}: the worker runs other sources")
    return model


def run_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Run one chunk (in a worker): returns the arrays its file holds."""
    sw = task.sweep
    model = ensure_batch_library(task.build_id, task.source_root, task.library_dir)
    base_x = np.zeros(len(model.cl_states))
    base_x[:len(sw.x0)] = sw.x0
    params, xs = [], []
    for row in task.values:
        p, x = apply_sample(sw.base, base_x, task.names, row)
        params.append(p.to_vector())
        xs.append(x)
    res = model.run(np.vstack(params), np.vstack(xs), t_final=sw.t_final, dt=sw.dt,
                    bounds=sw.bounds or None, threads=sw.threads, engine=sw.engine,
                    settling=sw.settling)
    out = {"chunk": np.array(task.index), "values": task.values, "x0": res.x0,
           "x_final": res.x_final, "raw": res.raw}
    out.update({f"col_{k}": np.asarray(v, dtype=float) for k, v in res.columns().items()})
    return out


def npz_bytes(arrays: dict[str, np.ndarray]) -> bytes:
    """An .npz whose bytes depend only on the arrays (fixed zip timestamps, sorted names)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_STORED) as z:
        for name in sorted(arrays):
            a = io.BytesIO()
            np.lib.format.write_array(a, np.asarray(arrays[name]), allow_pickle=False)
            z.writestr(zipfile.ZipInfo(name + ".npy", date_time=(1980, 1, 1, 0, 0, 0)),
                       a.getvalue())
    return buf.getvalue()


class SerialExecutor(cf.Executor):
    """Runs each task at submit, in this process (the default executor)."""

    def submit(self, fn, /, *args, **kwargs):
        f: cf.Future = cf.Future()
        try:
            f.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # delivered through the future, like any executor
            f.set_exception(exc)
        return f


class Progress:
    """A one-line progress bar on stderr (only when it is a terminal, or forced)."""

    def __init__(self, total: int, label: str, enabled: bool | None = None, stream=None):
        self.total, self.label, self.done = total, label, 0
        self.stream = stream or sys.stderr
        self.enabled = (self.stream.isatty() if enabled is None else enabled) and total > 1
        self.t0 = time.perf_counter()

    def update(self, k: int = 1) -> None:
        self.done += k
        if not self.enabled:
            return
        frac = self.done / self.total
        el = time.perf_counter() - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        bar = "#" * int(30 * frac) + "." * (30 - int(30 * frac))
        self.stream.write(f"\r{self.label} [{bar}] {self.done}/{self.total} chunks "
                          f"{el:6.1f} s, ETA {eta:6.1f} s")
        if self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


@dataclass(frozen=True)
class SweepResult:
    """All chunks of a sweep, in sample order."""

    names: tuple[str, ...]
    values: np.ndarray          # (n, n_names)
    x0: np.ndarray              # (n, nx)
    x_final: np.ndarray         # (n, nx)
    raw: np.ndarray             # (n, n_metrics), see hssv_casadi.runtime.batch.METRIC_FIELDS
    columns: dict               # name -> (n,) (see BatchResult.columns)
    out: Path | None = None

    def __len__(self) -> int:
        return self.values.shape[0]

    def value(self, name: str) -> np.ndarray:
        return self.values[:, layout.index(self.names, name)]


def chunk_path(out: Path, c: int) -> Path:
    return Path(out) / "chunks" / f"chunk_{c:05d}.npz"


def _retryable(exc: BaseException) -> bool:
    """A chunk failure worth resubmitting: not an interrupt, a cancel or our own error."""
    return (isinstance(exc, Exception) and not isinstance(exc, cf.CancelledError)
            and not isinstance(exc, (ParameterError, LibraryError, SimulationDiverged)))


def run_sweep(sweep: Sweep, out: str | os.PathLike, *, executor: cf.Executor | None = None,
              workers: int | None = None, progress: bool | None = None,
              library_dir: str | os.PathLike | None = None,
              max_chunks: int | None = None, retries: int = 2) -> SweepResult | None:
    """Run ``sweep`` into folder ``out`` (resuming finished chunks) and collect the results.

    Parameters
    ----------
    executor : any concurrent.futures.Executor (e.g. a Dask ``client.get_executor()``);
        default: serial in this process, or a ProcessPoolExecutor when ``workers`` > 1
    workers : local worker processes when no executor is given
    progress : progress bar on stderr (default: when stderr is a terminal)
    library_dir : the generated/ folder the workers load (default: theirs)
    max_chunks : stop after submitting this many unfinished chunks (returns None): for tests
        and for splitting a long sweep over several sessions
    retries : times a chunk is resubmitted after its future failed for a reason outside the
        model (a lost worker, a result lost in transit: Dask's executor can report a finished
        task as a ``ValueError`` when the worker holding its result dies). Chunks are pure and
        deterministic, so a retried chunk writes the same bytes. hssv_casadi's own errors
        (bad parameters, a foreign library, a divergence) and interrupts are not retried.

    Raises
    ------
    ParameterError
        ``out`` holds another sweep's chunks.
    """
    from .runtime.batch import load_batch

    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ParameterError("retries", retries, "an integer >= 0")
    out = Path(out)
    plan = sweep.plan()
    plan_hash = hashlib.sha256(json.dumps(plan, sort_keys=True).encode()).hexdigest()
    model = load_batch(library_dir)
    build_id = model.manifest["batch_build_id"]
    pfile = out / "sweep.json"
    if pfile.is_file():
        old = json.loads(pfile.read_text())
        if old.get("plan_sha256") != plan_hash or old.get("batch_build_id") != build_id:
            raise ParameterError("out", str(out), "an empty folder or one holding this same "
                                 "sweep from this same build (it holds another: use a new "
                                 "folder or delete it)")
    else:
        atomic_write_json(pfile, {"plan_sha256": plan_hash, "batch_build_id": build_id,
                                  "plan": plan})
    values = sweep.sample_values()
    names = sweep.samples.names
    todo = [c for c in range(sweep.n_chunks) if not chunk_path(out, c).is_file()]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    own = None
    if executor is None:
        if workers is not None and workers > 1:
            # forkserver: workers start clean (no fork of this process's threads: BLAS, a
            # Dask client, ...) and open the library themselves
            import multiprocessing as mp

            own = executor = cf.ProcessPoolExecutor(max_workers=workers,
                                                    mp_context=mp.get_context("forkserver"))
        else:
            executor = SerialExecutor()
    bar = Progress(len(todo), f"sweep {out.name}", progress)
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
                c = futs.pop(f)
                try:
                    arrays = f.result()
                except BaseException as exc:  # keep the chunks that do finish, then re-raise
                    if _retryable(exc) and attempts[c] <= retries and error is None:
                        attempts[c] += 1
                        try:
                            futs[submit(c)] = c
                            continue
                        except Exception as again:  # a broken pool refuses new work
                            exc = again
                    error = error or exc
                    continue
                atomic_write_bytes(chunk_path(out, c), npz_bytes(arrays))
                bar.update()
        if error is not None:
            raise error
    finally:
        if own is not None:
            own.shutdown()
    if max_chunks is not None and any(not chunk_path(out, c).is_file()
                                      for c in range(sweep.n_chunks)):
        return None
    return collect(out, names, sweep.n_chunks)


def collect(out: str | os.PathLike, names=None, n_chunks: int | None = None) -> SweepResult:
    """Read every chunk file of a finished sweep folder into one :class:`SweepResult`."""
    out = Path(out)
    plan = json.loads((out / "sweep.json").read_text())["plan"]
    n_chunks = plan["n_chunks"] if n_chunks is None else n_chunks
    if names is None:
        spec = plan["sample_spec"]
        names = tuple(spec.get("axes") or spec.get("ranges"))
    parts = []
    for c in range(n_chunks):
        path = chunk_path(out, c)
        if not path.is_file():
            raise ParameterError("out", str(out), f"a finished sweep (chunk {c} missing: run "
                                                  f"the sweep again to resume it)")
        with np.load(path) as z:
            parts.append({k: z[k] for k in z.files})
    cols = sorted(k for k in parts[0] if k.startswith("col_"))
    return SweepResult(
        names=tuple(names), values=np.vstack([p["values"] for p in parts]),
        x0=np.vstack([p["x0"] for p in parts]), x_final=np.vstack([p["x_final"] for p in parts]),
        raw=np.vstack([p["raw"] for p in parts]),
        columns={k[4:]: np.concatenate([p[k] for p in parts]) for k in cols}, out=out)
