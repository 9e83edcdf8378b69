"""Trajectories per second for many two-second closed-loop runs (20,000 RK4 steps each).

    .venv/bin/python benchmarks/bench_batch.py [--n 10000] [--scalar-n 1000] [--json FILE]
        [--envelope-n 256] [--envelope-only]

The full closed loop (9 states: plant, two servos, LESO) with the robust pole-placement gain and
ideal servos (it stays bounded), V uniform in +-10 % and z0 in +-5 cm. Compares, in one run:
the scalar batch engine and the SIMD engine (1 and 2 threads), the sweep machinery on a local
process pool and on a Dask LocalCluster against the direct call of the same work, and the
pure-Python RK4 (hssv_casadi.model.reference_python, extrapolated from a short run). Metrics are
accumulated in all of them; the settling pass (a second pass) is timed separately.

The envelope rows (docs/envelope.md §4-§5) run the same runs (--envelope-n of them) through the
batch's other loops, round-robin in the same rounds as a plain scalar and SIMD reference: a
speed profile (V from each run's value to 1.2 times it over the 2 s), the cavity memory at
constant speed and along that profile, and the switch-located steps (the runs cross nothing
but the planing check each step, so this is the located loop's overhead; and again started in
planing contact, w0 = 2.2 m/s, where steps are split); and each of these loops as one
single-run call a run from Python (``simulate(...)``, the alternative to one batch call). --envelope-only skips the sweep, Dask and Python rows.

This machine is shared: the load average and a clock calibration (dependent integer adds, one
a cycle, on thread CPU time) are printed with the table. Only ratios within one run mean much.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import hssv_casadi as hc
from hssv_casadi.base import vectors
from hssv_casadi.runtime.batch import load_batch
from hssv_casadi.model.reference_python import PythonClosedLoop
from hssv_casadi.control.controllers import pole_placement_gain
from hssv_casadi.base.files import repository_root
from hssv_casadi.sweeps import ChunkTask, RandomUniform, Sweep, run_chunk, run_sweep
from timing import busy_processes, clock_ghz, interleaved, overhead, speedup

N_STEPS = 20_000
DT = 1e-4


def _warm(_):
    """Import the package and open the library in a pool worker (its start-up, not a chunk)."""
    load_batch()
    time.sleep(0.2)  # so both workers get one
    return os.getpid()


REPEAT = 5


def timed(fn, repeat: int | None = None):
    """(wall, thread CPU, result) of the best of ``repeat`` calls (the machine is shared)."""
    best = None
    for _ in range(repeat or REPEAT):
        t, c = time.perf_counter(), time.thread_time()
        out = fn()
        r = (time.perf_counter() - t, time.thread_time() - c, out)
        best = r if best is None or r[0] < best[0] else best
    return best


def main(argv=None) -> int:
    global REPEAT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000, help="trajectories (SIMD, pool, Dask)")
    ap.add_argument("--scalar-n", type=int, default=1_000, help="trajectories for the scalar "
                                                              "engine (rate extrapolated)")
    ap.add_argument("--chunk", type=int, default=1_000, help="trajectories a sweep chunk")
    ap.add_argument("--no-dask", action="store_true")
    ap.add_argument("--repeat", type=int, default=REPEAT,
                    help="runs a row (the compared rows run round-robin); best is shown")
    ap.add_argument("--envelope-n", type=int, default=256,
                    help="trajectories a row of the envelope loops (profile, memory, located)")
    ap.add_argument("--envelope-only", action="store_true",
                    help="only the batch engine rows: plain and the envelope loops")
    ap.add_argument("--json", help="write the numbers to this file")
    ap.add_argument("--smoke", action="store_true",
                    help="a tiny size, every row once, numbers unchecked (the test suite runs "
                         "this)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.n, args.scalar_n, args.chunk, args.repeat = 64, 16, 32, 1
        args.envelope_n, args.no_dask = 8, True
    REPEAT = max(1, args.repeat)

    load_before = os.getloadavg()
    busy = busy_processes()
    ghz = clock_ghz()
    batch = load_batch()
    base = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    sw = Sweep(base=base, samples=RandomUniform({"vehicle.V": (67.5, 82.5),
                                                 "x0.z": (-0.05, 0.05)}, n=args.n, seed=5),
               t_final=N_STEPS * DT, dt=DT, chunk_size=args.chunk, settling=False)
    vals = sw.sample_values()
    V, z0 = vals[:, 0], vals[:, 1]
    p0 = base.to_vector()
    iv = vectors.param_names().index("V")
    P = np.tile(p0, (args.n, 1))
    P[:, iv] = V
    X = np.zeros((args.n, 4))
    X[:, 0] = z0
    rows = []

    def add(name, n, wall, cpu=None, note=""):
        steps = n * N_STEPS
        rows.append({"approach": name, "trajectories": n, "wall_s": wall,
                     "traj_per_s": n / wall, "ns_per_traj_step": wall / steps * 1e9,
                     "cpu_ns_per_traj_step": None if cpu is None else cpu / steps * 1e9,
                     "note": note})
        print(f"{name:44s} {n / wall:10.1f} traj/s  {wall / steps * 1e9:8.1f} ns/traj-step",
              file=sys.stderr)

    ns = min(args.scalar_n, args.n)
    w, c, _ = timed(lambda: batch.run(P[:ns], X[:ns], t_final=2.0, engine="scalar",
                                      settling=False))
    add("scalar batch, 1 thread", ns, w, c)
    envelope(batch, base, V, X, min(args.envelope_n, args.n), add)
    if args.envelope_only:
        report(rows, load_before, busy, ghz, args.json)
        return 0
    if batch.simd_width > 1:
        r1 = batch.run(P, X, t_final=2.0, engine="simd", settling=False)
        r2 = batch.run(P, X, t_final=2.0, engine="simd", threads=2, settling=False)
        assert np.array_equal(r1.raw, r2.raw)
        walls = interleaved({
            1: lambda: batch.run(P, X, t_final=2.0, engine="simd", settling=False),
            2: lambda: batch.run(P, X, t_final=2.0, engine="simd", threads=2, settling=False),
        }, REPEAT)
        add(f"SIMD batch (width {batch.simd_width}), 1 thread", args.n, min(walls[1]))
        add(f"SIMD batch (width {batch.simd_width}), 2 threads", args.n, min(walls[2]),
            note=f"speed-up {speedup(walls[1], walls[2])} over 1 thread")
        ws, _, _ = timed(lambda: batch.run(P, X, t_final=2.0, engine="simd", threads=2,
                                           settling=True))
        add("SIMD, 2 threads, with the settling pass", args.n, ws)

    # the sweep machinery against the direct call of the same work (Params built per sample)
    # dataclasses.replace, not Sweep(**sw.__dict__): the dict also holds the private fields
    # __post_init__ sets (the schedule's knot table), which are no arguments
    task = ChunkTask(0, dataclasses.replace(sw, threads=2), sw.samples.names, vals,
                     batch.manifest["batch_build_id"], str(repository_root()), None)
    import concurrent.futures as cf
    import multiprocessing as mp

    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        fresh = iter(range(10_000))
        wc, _, _ = timed(lambda: run_sweep(sw, Path(tmp) / f"cold{next(fresh)}", workers=2,
                                           progress=False), 1)
        pool = stack.enter_context(cf.ProcessPoolExecutor(
            max_workers=2, mp_context=mp.get_context("forkserver")))
        list(pool.map(_warm, range(2)))
        runs = {"direct": lambda: run_chunk(task),
                "pool": lambda: run_sweep(sw, Path(tmp) / f"pool{next(fresh)}",
                                          executor=pool, progress=False)}
        t_start = None
        if not args.no_dask:
            import distributed

            t0 = time.perf_counter()
            cluster = stack.enter_context(distributed.LocalCluster(
                n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                silence_logs=40))
            client = stack.enter_context(distributed.Client(cluster))
            client.run(_warm, 0)
            t_start = time.perf_counter() - t0
            runs["dask"] = lambda: run_sweep(sw, Path(tmp) / f"dask{next(fresh)}",
                                             executor=client.get_executor(), progress=False)
        walls = interleaved(runs, REPEAT)
    wd = min(walls["direct"])
    add("direct call (run_chunk, 2 C threads)", args.n, wd)
    add("process pool, 2 workers, started inside", args.n, wc,
        note=f"overhead {100 * (wc / wd - 1):+.1f} % vs direct (includes starting the "
             f"workers and importing the package there)")
    add(f"process pool, 2 warm workers, chunks of {args.chunk}", args.n, min(walls["pool"]),
        note=f"overhead {overhead(walls['direct'], walls['pool'])} vs direct")
    if "dask" in walls:
        add(f"Dask LocalCluster, 2 workers, chunks of {args.chunk}", args.n,
            min(walls["dask"]),
            note=f"overhead {overhead(walls['direct'], walls['dask'])} vs direct; cluster "
                 f"start {t_start:.1f} s not included")

    py = PythonClosedLoop(base)
    n_py = 400
    wpy, _, _ = timed(lambda: py.rk4([float(z0[0])] + [0.0] * 8, 0.0, DT, n_py), 1)
    add("pure Python RK4 (extrapolated from 400 steps)", 1, wpy * N_STEPS / n_py)

    report(rows, load_before, busy, ghz, args.json)
    return 0


def envelope(batch, base, V, X, n: int, add) -> None:
    """The batch's profile, memory and located loops against its plain engines, in the same
    rounds (interleaved), on the first n runs; and the located runs as n single-run calls."""
    from hssv_casadi.model.profiles import Profile, as_knot_table

    params = [dataclasses.replace(base, vehicle=dataclasses.replace(base.vehicle, V=float(v)))
              for v in V[:n]]
    tables = [as_knot_table(p, Profile(speed=f"0:{p.vehicle.V!r},2:{1.2 * p.vehicle.V!r}"))
              for p in params]
    Xn = X[:n]
    Xc = Xn.copy()
    Xc[:, 1] = 2.2   # started in planing contact: the located steps split where it ends
    kw = dict(t_final=2.0, settling=False)
    engines = ["scalar"] + (["simd"] if batch.simd_width > 1 else [])
    cases = {}
    for e in engines:
        cases[f"{e}: plain"] = lambda e=e: batch.run(params, Xn, engine=e, **kw)
        cases[f"{e}: profile"] = lambda e=e: batch.run(None, Xn, engine=e, profile=tables,
                                                       **kw)
        cases[f"{e}: memory"] = lambda e=e: batch.run(params, Xn, engine=e,
                                                      cavity_memory=True, **kw)
        cases[f"{e}: profile + memory"] = lambda e=e: batch.run(
            None, Xn, engine=e, profile=tables, cavity_memory=True, **kw)
        cases[f"{e}: located"] = lambda e=e: batch.run(params, Xn, engine=e,
                                                       locate_switches=True, **kw)
        cases[f"{e}: plain, from contact"] = lambda e=e: batch.run(params, Xc, engine=e, **kw)
        cases[f"{e}: located, from contact"] = lambda e=e: batch.run(
            params, Xc, engine=e, locate_switches=True, **kw)
    model = hc.load_compiled()
    n_single = min(n, 32)
    # the single runs of each loop, one simulate() call a run (the same C loop as the scalar
    # batch, with the rows recorded instead of the metrics accumulated)
    single = {
        "plain": lambda p, t, x: model.simulate(p, x0=x, t_final=2.0, record_every=N_STEPS),
        "profile": lambda p, t, x: model.simulate(t.params[0], x0=x, t_final=2.0,
                                                  record_every=N_STEPS, profile=t),
        "memory": lambda p, t, x: model.simulate(p, x0=x, t_final=2.0, record_every=N_STEPS,
                                                 cavity_memory=True),
        "profile + memory": lambda p, t, x: model.simulate(
            t.params[0], x0=x, t_final=2.0, record_every=N_STEPS, profile=t,
            cavity_memory=True),
        "located": lambda p, t, x: model.simulate(p, x0=x, t_final=2.0, record_every=N_STEPS,
                                                  locate_switches=True),
    }
    for loop, run in single.items():
        cases[f"{loop}, single runs from Python"] = lambda run=run: [
            run(p, t, x) for p, t, x in zip(params[:n_single], tables[:n_single],
                                            Xn[:n_single])]
    # process CPU time as well as wall time: on this shared host other processes take the
    # cores, which the wall time sees and the CPU time of these 1-thread calls much less
    walls, cpus = {k: [] for k in cases}, {k: [] for k in cases}
    for _ in range(REPEAT):
        for k, fn in cases.items():
            t, c = time.perf_counter(), time.process_time()
            fn()
            walls[k].append(time.perf_counter() - t)
            cpus[k].append(time.process_time() - c)
    label = {"scalar": "scalar batch", "simd": f"SIMD batch (width {batch.simd_width})"}
    for name, w in walls.items():
        c = cpus[name]
        single = "single runs" in name
        cpu_ns = min(c) / ((n_single if single else n) * N_STEPS) * 1e9
        if single:
            loop = name.split(", single")[0]
            scale = n / n_single
            add(f"{loop}, {n_single} simulate() calls, 1 thread", n_single, min(w), min(c),
                note=f"CPU {cpu_ns:.1f} ns; CPU a run "
                     f"{speedup([x * scale for x in c], cpus[f'scalar: {loop}'])} that of "
                     f"the scalar batch" + (
                         f", {speedup([x * scale for x in c], cpus[f'simd: {loop}'])} that "
                         f"of the SIMD batch" if f"simd: {loop}" in cpus else "") + (
                f"; CPU {speedup(c, cpus['plain, single runs from Python'])} that of the "
                f"plain single runs" if loop != "plain" else ""))
            continue
        e, loop = name.split(": ")
        note = f"CPU {cpu_ns:.1f} ns"
        if not loop.startswith("plain"):
            ref = f"{e}: plain" + (", from contact" if "contact" in loop else "")
            note += f"; CPU {speedup(c, cpus[ref])} that of the plain {e} rows" + (
                " from contact" if "contact" in loop else "")
        add(f"{label[e]}, {loop}, 1 thread", n, min(w), min(c), note=note)


def report(rows, load_before, busy, ghz, json_path) -> None:
    load_after = os.getloadavg()
    ref = rows[0]["ns_per_traj_step"]
    print("\n| approach | trajectories/s | ns per trajectory-step | vs scalar batch | note |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['approach']} | {r['traj_per_s']:.4g} | {r['ns_per_traj_step']:.1f} | "
              f"{ref / r['ns_per_traj_step']:.3g}x | {r['note']} |")
    print(f"\n{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; clock "
          f"calibration {ghz if ghz is None else f'{ghz:.2f} GHz'}; load average "
          f"{load_before[0]:.2f} before, {load_after[0]:.2f} after; other busy processes: "
          f"{busy or 'none'}")
    if json_path:
        Path(json_path).write_text(json.dumps({"rows": rows, "clock_ghz": ghz,
                                               "load_before": load_before,
                                               "load_after": load_after, "busy": busy},
                                              indent=1))


if __name__ == "__main__":
    raise SystemExit(main())
