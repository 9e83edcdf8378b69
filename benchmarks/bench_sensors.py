"""Cost of sensors + a Kalman filter in the compiled loops, against ideal sensors in the same run.

The lqr-rate loop with limited servos, from z0 = 5 cm: ideal sensors (the continuous law on
the true state, today's loop) against the same gain fed by a steady-state Kalman filter on the
depth + pitch + gyro + accelerometer suite with its default noise (docs/sensors.md), sampled at
500 Hz (and 1 kHz, reported). Per trajectory-step cost of the single run (one trajectory, the
whole run in one C call) and of the SIMD batch (64 trajectories). Target (issue 22): at most
1.5x the ideal-sensor time for both, as the median of round-by-round ratios.

    .venv/bin/python benchmarks/bench_sensors.py [--repeat N] [--smoke]
"""

from __future__ import annotations

import argparse
import statistics
import sys

import numpy as np

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.control.sampled import kalman_state_feedback
from hssv_casadi.model import sensors
from timing import busy_processes, clock_ghz, interleaved, ratios

TARGET = 1.5
DT = 1e-4


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=7, help="rounds")
    ap.add_argument("--smoke", action="store_true",
                    help="a tiny size, every row once, targets unchecked (the test suite runs it)")
    args = ap.parse_args(argv)
    t_single, t_batch, n_batch = (0.05, 0.02, 8) if args.smoke else (2.0, 0.5, 64)
    rounds = 1 if args.smoke else args.repeat

    model, batch = hc.load_compiled(), hc.load_batch()
    ctrl = controllers.by_name("lqr-rate")
    P = ctrl.params(hc.Params(actuators=hc.Actuators(mode="limited")))
    rng = np.random.default_rng(0)
    x0s = rng.normal(size=(n_batch, 4)) * [0.05, 0.1, 0.05, 0.005]
    kf = {}
    for rate in (500.0, 1000.0):
        suite = sensors.SUITES["depth+pitch+q+accel"].with_rate(rate)
        kf[rate] = (suite, kalman_state_feedback(P, ctrl.K, suite))

    def single(rate=None):
        kw = {} if rate is None else dict(sensors=kf[rate][0], controller=kf[rate][1],
                                          noise_seed=1)
        return lambda: model.simulate(P, t_final=t_single, dt=DT, **kw)

    def simd(rate=None):
        kw = {} if rate is None else dict(sensors=kf[rate][0], controller=kf[rate][1],
                                          noise_seed=1)
        return lambda: batch.run(P, x0s, t_final=t_batch, dt=DT, engine="auto",
                                 settling=False, **kw)

    fns = {"single ideal": single(), "single KF 500 Hz": single(500.0),
           "single KF 1 kHz": single(1000.0), "batch ideal": simd(),
           "batch KF 500 Hz": simd(500.0), "batch KF 1 kHz": simd(1000.0)}
    walls = interleaved(fns, rounds, calls={k: 1 if args.smoke else 3 for k in fns})
    steps = {"single": round(t_single / DT), "batch": round(t_batch / DT) * n_batch}
    ghz = None if args.smoke else clock_ghz()
    print(f"bench_sensors: {rounds} rounds, clock {ghz or float('nan'):.2f} GHz, SIMD width "
          f"{batch.simd_width}; busy: {'; '.join(busy_processes()) or 'none'}")
    print(f"{'row':<20}{'ns / trajectory-step (median)':>32}{'x ideal (median, range)':>30}")
    missed = []
    for k, w in walls.items():
        kind = k.split()[0]
        ns = 1e9 * statistics.median(w) / steps[kind]
        if "ideal" in k:
            print(f"{k:<20}{ns:>32.1f}{'1':>30}")
            continue
        r = ratios(w, walls[f"{kind} ideal"])
        med = statistics.median(r)
        print(f"{k:<20}{ns:>32.1f}{f'{med:.3f} ({r[0]:.3f}-{r[-1]:.3f})':>30}")
        if "500" in k and med > TARGET:
            missed.append(f"{k}: {med:.2f}x > {TARGET}x")
    if args.smoke:
        return 0
    if missed:
        print("missed the target: " + "; ".join(missed))
        return 1
    print(f"target met: sensors + Kalman filter at most {TARGET}x the ideal-sensor time "
          f"(single run and SIMD batch, 500 Hz)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
