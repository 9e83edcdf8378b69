"""Timing of the saturation LMIs (docs/saturation.md §5): one certificate per shipped design and
one synthesis, solver time and the whole call (cvxpy canonicalisation + solve + numpy check),
p50/p95/max over repetitions, against a baseline in the same run: the plain Lyapunov LMI
(A^T P + P A < 0, max log det, same size, same solver); the quartic SOS certificate against
the quadratic LMI it starts from. Then `hssv roa --limits` end to end.

    .venv/bin/python benchmarks/bench_lmi.py [--reps 10] [--no-cli]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _pct(v, q):
    v = sorted(v)
    return v[min(len(v) - 1, int(round(q * (len(v) - 1))))]


def lyapunov_baseline(loop):
    """The plain Lyapunov LMI of the same loop, same scaling as the certificate's."""
    import cvxpy as cp

    from hssv_casadi.analysis.saturation.saturation_lmi import state_scales

    D = state_scales(loop.state_names)
    A = loop.A * D[None, :] / D[:, None]
    n = A.shape[0]
    W = cp.Variable((n, n), symmetric=True)
    prob = cp.Problem(cp.Maximize(cp.log_det(W)),
                      [A @ W + W @ A.T << -1e-7 * np.eye(n), W << np.eye(n)])
    t = time.perf_counter()
    prob.solve(solver="CLARABEL")
    return time.perf_counter() - t


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reps", type=int, default=10)
    ap.add_argument("--no-cli", action="store_true")
    ap.add_argument("--smoke", action="store_true", help="a tiny size, every row once, targets unchecked (the test suite runs this); the quartic SOS row, 26 s a solve, is skipped: tests/integration/test_saturation_sos.py runs it)")
    a = ap.parse_args()
    if a.smoke:
        a.reps, a.no_cli = 1, True
    warnings.filterwarnings("ignore")
    from hssv_casadi.studies import saturation_checks as sc
    from hssv_casadi.analysis.saturation import saturation_lmi as sat
    from hssv_casadi.analysis.saturation.saturation_synthesis import synthesize

    print(f"{'case':26s} {'solve p50':>9s} {'p95':>7s} {'max':>7s} {'call p50':>9s} "
          f"{'baseline':>9s} {'ratio':>6s}  [s]")
    for name, loop in sc.shipped_loops():
        solve, call, base = [], [], []
        for _ in range(a.reps):          # round-robin: the case and its baseline in turn
            t = time.perf_counter()
            c = sat.certify(loop, objective="logdet")
            call.append(time.perf_counter() - t)
            solve.append(c.solve_time_s)
            base.append(lyapunov_baseline(loop))
        ratios = [s / b for s, b in zip(solve, base)]
        print(f"{name + ' (' + str(loop.n) + ' states)':26s} {statistics.median(solve):9.3f} "
              f"{_pct(solve, .95):7.3f} {max(solve):7.3f} {statistics.median(call):9.3f} "
              f"{statistics.median(base):9.3f} {statistics.median(ratios):6.2f}")
    solve, call = [], []
    for _ in range(1 if a.smoke else max(3, a.reps // 2)):
        t = time.perf_counter()
        r = synthesize(alpha=2.0, objective="box")
        call.append(time.perf_counter() - t)
        solve.append(r.synthesis_certificate.solve_time_s)
    print(f"{'synthesis alpha 2, box':26s} {statistics.median(solve):9.3f} "
          f"{_pct(solve, .95):7.3f} {max(solve):7.3f} {statistics.median(call):9.3f}"
          "   (call = synthesis + re-certification)")
    # the quartic SOS certificate (docs/saturation.md §8), one round (no alternation), against
    # the quadratic axes certificate of the same loop (its start) in turn
    from hssv_casadi.control import controllers
    from hssv_casadi.analysis.saturation.saturation_sos import certify_sos
    loop = sat.saturated_loop(controllers.saturation_lmi().params(), name="sat-lmi")
    solve, call, base = [], [], []
    for _ in range(0 if a.smoke else max(2, a.reps // 5)):
        t = time.perf_counter()
        q = certify_sos(loop, alpha=2.0, iterations=0)
        call.append(time.perf_counter() - t)
        solve.append(q.solve_time_s)
        base.append(sat.certify(loop, objective="axes", alpha=2.0).solve_time_s)
    ratios = [s / b for s, b in zip(solve, base)]
    if a.smoke:
        print("sos quartic: skipped (--smoke)")
        return 0
    print(f"{'sos quartic, sat-lmi':26s} {statistics.median(solve):9.3f} "
          f"{_pct(solve, .95):7.3f} {max(solve):7.3f} {statistics.median(call):9.3f} "
          f"{statistics.median(base):9.3f} {statistics.median(ratios):6.1f}"
          "   (baseline: its start, the axes ellipsoid LMI)")
    if not a.no_cli:
        t = time.perf_counter()
        subprocess.run([str(ROOT / ".venv/bin/hssv"), "roa", "--limits", "--json"],
                       check=True, stdout=subprocess.DEVNULL)
        print(f"hssv roa --limits (four shipped designs, checks and maps): "
              f"{time.perf_counter() - t:.1f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
