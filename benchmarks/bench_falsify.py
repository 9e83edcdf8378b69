"""Runs to the first failing vehicle: the worst-case search (CMA-ES, a generation one batch
call) against plain Monte Carlo with the same budget, beside PSY-TaLiRo on the same spec; and
the 500-plant Monte Carlo failure fraction of the default LADRC with its confidence interval.

    .venv/bin/python benchmarks/bench_falsify.py [--seeds 15] [--budget 3000] [--json FILE]
        [--smoke]

The design is the default LADRC with limited servos, flown from z0 = 5 cm for 2 s on the
+-10 % box of (m, L, n, V, sigma, Cx0) (the Monte Carlo's box); the spec is "divergence"
(G_[0,T] |w| < 1000 m/s, the batch's sane bound: a failure is a run the Monte Carlo counts as
diverged). For each seed: the runs the search makes up to and including its first violation,
the runs plain Monte Carlo (uniform in the same box, 64 a batch call) makes, and the runs
PSY-TaLiRo's dual annealing (its default optimiser, ``staliro.optimizers.DualAnnealing`` with
``min_cost = 0``) makes, one run a call as PSY-TaLiRo evaluates, its cost the same robustness
(hssv_casadi's monitor, equal to rtamt's: tests/integration/test_falsification.py). A search
that finds none within the budget counts as the budget + 1 (censored; the medians say so).
PSY-TaLiRo is optional (the ``bench`` extra): without it its column says "not installed".

The Monte Carlo fraction: the report's sampler (Latin hypercube, +-10 %, the shipped sweeps')
on 500 plants for each of --mc-seeds seeds, with Clopper-Pearson 95 % intervals, and all the
seeds pooled; beside it the 0 of 200 of report.md's table and its interval.

Target: the search's median runs to the first failure below plain Monte Carlo's (exit 1 if
not). Under load the run counts do not change (they are deterministic by seed); the times do.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

from hssv_casadi.base.files import jsonable
from hssv_casadi.runtime.batch import load_batch
from hssv_casadi.studies import falsification as fz
from hssv_casadi.studies.monte_carlo import MC_PARAMETERS, monte_carlo_sweep
from hssv_casadi.sweeps.editing import apply_sample

try:   # optional: the bench extra's baseline
    from staliro import TestOptions, costfunc, staliro   # optional: benchmark baseline
    from staliro.optimizers import DualAnnealing          # optional: benchmark baseline
except ImportError:   # pragma: no cover - depends on the environment
    staliro = None


def runs_to_failure(out, budget: int) -> int:
    """The runs up to the first violation, or budget + 1 when there was none (censored)."""
    return out.first_failure_run if out.first_failure_run is not None else budget + 1


def taliro_runs(space, spec, budget: int, seed: int, evaluate) -> int:
    """PSY-TaLiRo's dual annealing on the same robustness, one run a cost evaluation."""
    count = {"n": 0, "first": None}

    @costfunc
    def cost(inputs):
        row = np.array([[inputs.static[n] for n in space.names]])
        met, _ = evaluate(space, row)
        r = float(fz.robustness(spec, met)["total"][0])
        count["n"] += 1
        if r < 0.0 and count["first"] is None:
            count["first"] = count["n"]
        return r

    opts = TestOptions(static_inputs={n: (lo, hi) for n, lo, hi in
                                      zip(space.names, space.low, space.high)},
                       iterations=budget, runs=1, seed=seed + 1)   # PSY-TaLiRo wants > 0
    staliro(cost, DualAnnealing(min_cost=0.0), opts)
    return count["first"] if count["first"] is not None else budget + 1


def mc_fraction(base, n: int, seeds, model) -> list[dict]:
    """The report's Monte Carlo (Latin hypercube) on n plants a seed: diverged fraction and
    its Clopper-Pearson interval."""
    out = []
    x0 = np.zeros(len(model.cl_states))
    for seed in seeds:
        sw = monte_carlo_sweep(base, n=n, seed=seed, lhs=True)
        plants = [apply_sample(base, x0, MC_PARAMETERS, row)[0] for row in sw.samples.values()]
        res = model.run(plants, x0=sw.x0, t_final=sw.t_final, dt=sw.dt, threads=2,
                        settling=False)
        k = int(res.diverged.sum())
        lo, hi = fz.failure_interval(k, n)
        out.append({"seed": seed, "n": n, "diverged": k, "fraction": k / n,
                    "ci95": [lo, hi]})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=15, help="repetitions (seeds 0..n-1)")
    ap.add_argument("--budget", type=int, default=3000, help="runs a search may make")
    ap.add_argument("--mc-plants", type=int, default=500)
    ap.add_argument("--mc-seeds", type=int, default=8)
    ap.add_argument("--json", help="write the numbers here")
    ap.add_argument("--smoke", action="store_true",
                    help="a tiny size (1 seed, 30 runs, 50 plants), targets unchecked")
    a = ap.parse_args()
    if a.smoke:
        a.seeds, a.budget, a.mc_plants, a.mc_seeds = 1, 30, 50, 1
    model = load_batch()
    base = fz.design_params("ladrc")
    space = fz.search_space(base)
    spec = fz.parse_spec("divergence")
    rows = []
    t_cma = t_mc = t_tal = 0.0
    for seed in range(a.seeds):
        t = time.perf_counter()
        cma_out = fz.falsify(space, spec, fz.BatchEvaluator(model=model, threads=2),
                             budget=a.budget, seed=seed, stop_on_failure=True)
        t_cma += time.perf_counter() - t
        t = time.perf_counter()
        mc_out = fz.monte_carlo_search(space, spec, fz.BatchEvaluator(model=model, threads=2),
                                       budget=a.budget, seed=seed, stop_on_failure=True)
        t_mc += time.perf_counter() - t
        row = {"seed": seed, "cma_es": runs_to_failure(cma_out, a.budget),
               "monte_carlo": runs_to_failure(mc_out, a.budget)}
        if staliro is not None:
            t = time.perf_counter()
            row["psy_taliro"] = taliro_runs(space, spec, a.budget, seed,
                                            fz.BatchEvaluator(model=model))
            t_tal += time.perf_counter() - t
        rows.append(row)
        print(f"seed {seed:2d}: runs to the first failure  CMA-ES {row['cma_es']:5d}  "
              f"Monte Carlo {row['monte_carlo']:5d}  PSY-TaLiRo "
              f"{row.get('psy_taliro', 'not installed')}")
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0] if k != "seed"}
    print(f"median runs to the first failure over {a.seeds} seeds (budget {a.budget}; "
          f"budget + 1 = none found): " + ", ".join(f"{k} {v:g}" for k, v in med.items()))
    print(f"wall time, all seeds (under load if the machine is shared): CMA-ES {t_cma:.2f} s, "
          f"Monte Carlo {t_mc:.2f} s" + (f", PSY-TaLiRo {t_tal:.2f} s" if staliro else ""))
    fr = mc_fraction(base, a.mc_plants, range(a.mc_seeds), model)
    for f in fr:
        print(f"Monte Carlo, default LADRC, {f['n']} plants (LHS seed {f['seed']}): "
              f"{f['diverged']} diverged = {100 * f['fraction']:.2f} %  "
              f"(95 % CI {100 * f['ci95'][0]:.2f}-{100 * f['ci95'][1]:.2f} %)")
    k = sum(f["diverged"] for f in fr)
    n = sum(f["n"] for f in fr)
    pooled = {"n": n, "diverged": k, "fraction": k / n, "ci95": list(fz.failure_interval(k, n))}
    zero200 = list(fz.failure_interval(0, 200))
    print(f"pooled: {k} of {n} = {100 * k / n:.2f} % (95 % CI {100 * pooled['ci95'][0]:.2f}-"
          f"{100 * pooled['ci95'][1]:.2f} %); report.md's 0 of 200: 95 % CI 0-"
          f"{100 * zero200[1]:.2f} %")
    ok = med["cma_es"] < med["monte_carlo"]
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(jsonable({"rows": rows, "median": med, "budget": a.budget,
                                "mc_fraction": fr, "pooled": pooled,
                                "report_200_ci95": zero200, "target_met": ok}), fh, indent=1)
    if a.smoke:
        return 0
    print("target (CMA-ES median below Monte Carlo's):", "met" if ok else "MISSED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
