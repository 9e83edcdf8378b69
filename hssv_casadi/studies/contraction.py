"""How large could a strict certificate of a loop be? A necessary condition, by simulation
(docs/saturation.md §9).

A strict certificate (an ellipsoid, a hull of ellipsoids, a quartic gauge: every region of
docs/saturation.md §2-8) is a region R, star-shaped about x_eq, whose gauge g (g <= 1 on R,
homogeneous of degree 1) decays along every trajectory from R at least like e^(-alpha t). If
such an R contains a start x0, then for every tau >= 0

    g(x(tau)) <= e^(-alpha tau) g(x0) <= e^(-alpha tau),   so   s(tau) = x_eq + e^(alpha tau) (x(tau) - x_eq)

has g(s(tau)) <= 1: s(tau) is in R too, so it must itself converge, and so must its own scaled
points. The test flies the starts eta x each target direction (both signs, every other state
at x_eq) to a grid of times, scales, and flies the scaled points (and, for ``generations`` >=
2, a seeded subset of their scaled points) on the batch engine with both limits. A scaled point
that does not converge proves (as far as the simulations are right) that **no** strict region
of any shape contains eta x the targets for this law: the largest passing eta bounds every
strict certificate the law can have. Passing is necessary, not sufficient: it is no
certificate.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..analysis.saturation import saturation_lmi as sat
from ..base.errors import ParameterError
from ..runtime.batch import BatchModel, load_batch
from .limited_runs import simulate

#: Times [s] at which trajectories are scaled back, and the subset carried to the next
#: generation (seeded).
TAUS = (0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0)
NEXT_GENERATION = 60


@dataclass(frozen=True)
class ContractionTest:
    """Per eta: the scaled points flown and how many did not converge, per generation."""

    alpha: float
    directions: dict
    taus: tuple
    rows: list          # {eta, generations: [{points, not_converged}], passed}

    @property
    def largest_passing(self) -> float:
        """The largest eta below the first failing one (nan if the smallest fails)."""
        best = math.nan
        for r in sorted(self.rows, key=lambda r: r["eta"]):
            if not r["passed"]:
                break
            best = r["eta"]
        return best

    @property
    def smallest_failing(self) -> float:
        """The smallest eta whose points did not all converge (nan if every eta passed)."""
        bad = [r["eta"] for r in self.rows if not r["passed"]]
        return min(bad) if bad else math.nan

    def as_dict(self) -> dict:
        """JSON-ready: decay rate [1/s], directions, times [s], rows, passing and failing eta."""
        return {"alpha": self.alpha, "directions": self.directions, "taus_s": list(self.taus),
                "rows": self.rows, "largest_passing_eta": self.largest_passing,
                "smallest_failing_eta": self.smallest_failing}


def _positions(loop, model, X0, taus, threads):
    """Loop states at each tau (one batch call a tau), (len(taus), m, n)."""
    idx = [list(model.cl_states).index(s) for s in loop.state_names]
    out = []
    for tau in taus:
        res = model.run(loop.params, loop.full_state(X0), t_final=float(tau), dt=1e-4,
                        threads=threads, settling=False)
        x = res.x_final[:, idx]
        x[res.diverged] = np.nan
        out.append(x)
    return np.array(out)


def contraction_test(loop: sat.SaturatedLoop, *, alpha: float = 2.0, directions=None,
                     etas=(0.8, 0.9, 1.0, 1.1), taus=TAUS, generations: int = 2,
                     seed: int = 20221115, model=None, threads: int = 2) -> ContractionTest:
    """The necessary condition of the module docstring for each eta."""
    if not isinstance(loop, sat.SaturatedLoop):
        raise ParameterError("loop", loop, "a SaturatedLoop (saturated_loop())")
    alpha = float(alpha)
    if not (math.isfinite(alpha) and alpha >= 0):
        raise ParameterError("alpha", alpha, "a decay rate >= 0 [1/s]")
    etas = tuple(float(e) for e in etas)
    if not etas or any(not (math.isfinite(e) and e > 0) for e in etas):
        raise ParameterError("etas", etas, "a non-empty list of scales > 0")
    taus = tuple(float(t) for t in taus)
    if not taus or any(not (math.isfinite(t) and 0 < t <= 10) for t in taus):
        raise ParameterError("taus", taus, "a non-empty list of times in (0, 10] s")
    if isinstance(generations, bool) or not isinstance(generations, (int, np.integer)) \
            or not 1 <= generations <= 4:
        raise ParameterError("generations", generations, "an integer in [1, 4]")
    dirs, vecs = sat.direction_vectors(loop, directions)
    if not isinstance(model, BatchModel):
        model = load_batch(None if model is None else getattr(model, "directory", model))
    eq = np.asarray(loop.x_eq, float)
    rng = np.random.default_rng(seed)
    rows = []
    for eta in etas:
        pts = np.array([eq + sg * eta * v for v in vecs for sg in (1.0, -1.0)])
        gens, passed = [], True
        for _ in range(generations):
            t0 = time.perf_counter()
            X = _positions(loop, model, pts, taus, threads)
            S = np.concatenate([pts] + [eq + math.exp(alpha * t) * (X[k] - eq)
                                        for k, t in enumerate(taus)])   # tau = 0: the starts
            finite = np.all(np.isfinite(S), axis=1)
            out = np.full(len(S), "diverged", dtype=object)
            if finite.any():
                out[finite] = simulate(loop, S[finite], model=model, threads=threads)
            bad = int(np.sum(out != "converged"))
            gens.append({"points": int(len(S)), "not_converged": bad,
                         "seconds": time.perf_counter() - t0})
            if bad:
                passed = False
                break
            pts = S if len(S) <= NEXT_GENERATION else \
                S[rng.choice(len(S), NEXT_GENERATION, replace=False)]
        rows.append({"eta": eta, "generations": gens, "passed": passed})
    return ContractionTest(alpha=alpha, directions=dict(dirs), taus=taus, rows=rows)


__all__ = ["ContractionTest", "contraction_test", "TAUS"]
