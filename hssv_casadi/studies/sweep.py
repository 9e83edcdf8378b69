"""Sweeps: sample sets of named parameters and initial states, run in chunks on an Executor.

>>> import tempfile, hssv_casadi as hc
>>> from hssv_casadi.studies import RandomUniform, Sweep, run_sweep
>>> base = hc.Params(K=hc.pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
>>> sw = Sweep(base=base, samples=RandomUniform({"vehicle.V": (67.5, 82.5)}, n=8, seed=1),
...            t_final=0.2)
>>> res = run_sweep(sw, tempfile.mkdtemp(), progress=False)
>>> len(res), bool(res.value("vehicle.V").min() >= 67.5)
(8, True)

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
import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .. import layout
from ..errors import ParameterError
from ..files import atomic_write_bytes, atomic_write_json, jsonable
from ..params import Params
from ..runtime.batch import load_batch
from .build import ROOT, ensure_batch_library
from .collect import REFERENCE_FILE, SweepResult, collect
from .editing import apply_sample
from .executor import check_main_guard, local_executor, retryable
from .npz import chunk_path, npz_bytes
from .samplers import Grid, LatinHypercube, RandomUniform, check_count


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
        check_count("Sweep.chunk_size", self.chunk_size)
        check_count("Sweep.threads", self.threads)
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


def reference_run(sweep: Sweep, model=None) -> dict:
    """The base run of ``sweep`` (its base Params from its base x0, one trajectory through the
    batch library): ``{"x0", "x_final", "diverged", "diverged_at_s"}``. Its final state is the
    loop's steady state (gravity moves it off zero) that an ROA map asks its runs to reach."""
    model = model or load_batch()
    x = np.zeros(len(model.cl_states))
    x[:len(sweep.x0)] = sweep.x0
    r = model.run(sweep.base, x[None, :], t_final=sweep.t_final, dt=sweep.dt, settling=False,
                  bounds=sweep.bounds or None)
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
        ``out`` holds another sweep's chunks; ``workers`` > 1 asked for from the top level of
        a script without ``if __name__ == "__main__":`` (the worker processes import the
        script again; the error names the line).
    """
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ParameterError("retries", retries, "an integer >= 0")
    if executor is None and workers is not None and workers > 1:
        check_main_guard(workers)  # before any work: the workers would re-run the script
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
    if not (out / REFERENCE_FILE).is_file():
        atomic_write_json(out / REFERENCE_FILE, reference_run(sweep, model))
    values = sweep.sample_values()
    names = sweep.samples.names
    todo = [c for c in range(sweep.n_chunks) if not chunk_path(out, c).is_file()]
    if max_chunks is not None:
        todo = todo[:max_chunks]
    own = None
    if executor is None:
        executor, own = local_executor(workers)
    shown = sys.stderr.isatty() if progress is None else bool(progress)
    bar = tqdm(total=len(todo), desc=f"sweep {out.name}", unit="chunk",
               disable=not shown or len(todo) <= 1, file=sys.stderr)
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
                    if retryable(exc) and attempts[c] <= retries and error is None:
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
        bar.close()
        if own is not None:
            own.shutdown()
    if max_chunks is not None and any(not chunk_path(out, c).is_file()
                                      for c in range(sweep.n_chunks)):
        return None
    return collect(out, names, sweep.n_chunks)
