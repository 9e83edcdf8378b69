"""Per-step time of every exported design in C, against the same controller Function called
from Python in CasADi's VM, in the same run (docs/flight-code.md §5).

    .venv/bin/python benchmarks/bench_flight.py [--repeats N] [--designs a,b] [--json FILE]

Each design is exported (hssv_casadi.flight), flown by codegen/flight/bench.c against the
generated plant (0.3 s, a 5 cm depth step at 0.1 s, REPEATS runs with a reset between), every
step timed with clock_gettime (the plant is not timed): p50 / p99 / max, and the cold start
(init + reset + the first step) apart. The baseline: the same Function's VM call per step
in the Python-hosted loop (p50 / p99). Target: the C step's p99 at most half the VM call's
p50, for every design. With the ARM compiler installed, the Cortex-M7 flash, static RAM,
workspace and stack of each design too. Timings on a shared machine: only the ratios within
a run mean anything.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from hssv_casadi.control import controllers as cc
from hssv_casadi.flight import harness, target
from hssv_casadi.flight.export import export_controller
from hssv_casadi.flight.sampled_loop import plant_period_function, reference
from hssv_casadi.jobs.export_job import design_for
from hssv_casadi.model.params import Params

N_PERIODS, STEP, STEP_TIME = 300, 0.05, 0.1
#: The bench is timing, not the strict-warning build: -O2 as the tests build, no FMA.
FLAGS = ("-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra")


def vm_times(d, n: int) -> np.ndarray:
    """ns of each VM call of the controller Function in the Python-hosted loop."""
    plant = plant_period_function(d.period)
    measure = d.measurement()
    p, pc = Params().to_vector(), d.pc
    x, xh = np.zeros(6), np.zeros(d.xhat0.size)
    out = np.empty(n)
    for k in range(n):
        y = np.array(measure(x)).ravel()
        r = reference(k % N_PERIODS, d.period, STEP, STEP_TIME)
        t0 = time.perf_counter_ns()
        u, xh_next = d.fn(y, r, xh, pc)
        out[k] = time.perf_counter_ns() - t0
        if k % N_PERIODS == N_PERIODS - 1:
            x, xh = np.zeros(6), np.zeros(d.xhat0.size)
        else:
            x = np.array(plant(x, u, p)).ravel()
            xh = np.array(xh_next).ravel()
    return out


def bench_design(name: str, estimator: str, folder: Path, repeats: int, n_vm: int,
                 smoke: bool = False) -> dict:
    d = design_for(name, None, None, 1e-3, estimator)
    prefix = f"hssv_{name.replace('-', '_')}_"
    export_controller(d.fn, d.blocks, folder, prefix, xhat0=d.xhat0, period=d.period,
                      description=d.description)
    harness.write_harness(folder, d, Params(), np.zeros(6), n_periods=N_PERIODS, step=STEP,
                          step_time=STEP_TIME, xhat0=np.zeros(d.xhat0.size), prefix=prefix)
    # the smoke run builds at -O0 (its numbers are unchecked; the build is most of its time)
    flags = tuple(f if f != "-O2" else "-O0" for f in FLAGS) if smoke else FLAGS
    exe = harness.build(folder, mains=("bench.c",), flags=flags)["bench.c"]
    r = subprocess.run([str(exe), str(repeats)], capture_output=True, text=True, timeout=600)
    if r.returncode != 0:
        raise RuntimeError(f"{exe} exited {r.returncode}: {r.stderr}")
    row = {"design": name, "estimator": estimator, "function": d.fn.name(),
           **json.loads(r.stdout)}
    vm = vm_times(d, n_vm)
    row["vm_p50_ns"], row["vm_p99_ns"] = float(np.median(vm)), float(np.quantile(vm, 0.99))
    if target.have_arm_compiler() and not smoke:
        s = target.arm_size(folder, prefix)
        row.update(flash=s.flash, static_ram=s.static_ram, workspace=s.workspace,
                   stack_step=s.stack_step, stack_init=s.stack_init)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20, help="runs of 0.3 s per design")
    ap.add_argument("--designs", default=",".join(cc.CONTROLLERS),
                    help="comma-separated shipped designs")
    ap.add_argument("--estimators", default="kf,builtin",
                    help="comma-separated --estimator values of hssv export")
    ap.add_argument("--json", help="also write the table as JSON here")
    ap.add_argument("--smoke", action="store_true",
                    help="one design, one run, targets unchecked (the test suite runs this)")
    args = ap.parse_args(argv)
    designs = args.designs.split(",")
    n_vm = N_PERIODS * 2
    estimators = args.estimators.split(",")
    if args.smoke:
        designs, estimators, args.repeats, n_vm = ["lqr-rate"], ["kf"], 1, 50
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"load {os.getloadavg()[0]:.2f}; Python {sys.version.split()[0]}; "
          f"{args.repeats} runs of {N_PERIODS} steps a design")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for est in estimators:
            for name in designs:
                rows.append(bench_design(name, est, Path(tmp) / f"{name}-{est}", args.repeats,
                                         n_vm, args.smoke))
    print(f"{'design':10s} {'function':16s} {'C p50':>8s} {'C p99':>8s} {'C max':>9s} {'cold':>9s} "
          f"{'VM p50':>9s} {'VM p50/C p99':>13s}   [ns]" + ("  flash  RAM  workspace  stack"
                                                          if "flash" in rows[0] else ""))
    checks = []
    for r in rows:
        ratio = r["vm_p50_ns"] / r["p99_ns"]
        line = (f"{r['design']:10s} {r['function']:16s} {r['p50_ns']:8.0f} {r['p99_ns']:8.0f} {r['max_ns']:9.0f} "
                f"{r['cold_init_and_first_step_ns']:9.0f} {r['vm_p50_ns']:9.0f} {ratio:13.1f}")
        if "flash" in r:
            line += (f"  {r['flash']:5d} {r['static_ram']:4d} {r['workspace']:10d} "
                     f"{r['stack_step']:6d}")
        print(line)
        checks.append((f"{r['design']} ({r['function']}): C step p99 <= half the VM call's p50", ratio >= 2.0))
    for name, ok in checks:
        print(f"target {name}: {'met' if ok else 'NOT met'}")
    if args.json:
        from hssv_casadi.base.files import atomic_write_json

        atomic_write_json(args.json, {"rows": rows, "targets": dict(checks)})
    return 0 if args.smoke or all(ok for _, ok in checks) else 1


if __name__ == "__main__":
    raise SystemExit(main())
