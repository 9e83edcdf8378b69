"""The simulation check of a robust certificate (docs/robust.md §6): starts on 0.99 x the
boundary of the robust region about each worst vehicle's own equilibrium, every vehicle with
its own parameters, all flown in one call of the compiled batch engine with both limits and
the full model (planing on). A start that does not converge is a bug in the certificate:
:meth:`RobustCheck.require` raises CertificateBug.

The worst vehicles: the box's 64 vertices and a local search of our own (coordinate steps
from the vertex with the smallest linear decay margin, keeping the slowest linear part).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..analysis.linear.trim import trim
from ..analysis.saturation.robust_box import ParameterBox
from ..analysis.saturation import saturation_lmi as sat
from ..analysis.saturation.robust_lmi import RobustCertificate, robust_certify
from ..analysis.saturation.saturated_loop import SaturatedLoop, saturated_loop
from ..base import vectors as layout
from ..base.errors import CertificateBug, CertificateError, NoEnclosure, ParameterError
from ..runtime.batch import BatchModel, load_batch
from ..runtime.checks import DEFAULT_BOUNDS
from .limited_runs import DT, SERVO_TOL, T_FINAL
from .roa_checks import CONVERGED_TOL, DIVERGE_FACTOR

#: Boundary starts on this fraction of the certified boundary.
BOUNDARY_SCALE = 0.99


@dataclass(frozen=True)
class RobustCheck:
    """Outcomes ("converged" | "diverged" | "other") of the starts, per vehicle."""

    vehicles: np.ndarray
    starts: np.ndarray
    vehicle_of_start: np.ndarray
    outcome: np.ndarray
    seed: int

    @property
    def passed(self) -> bool:
        """Whether every start converged."""
        return bool(np.all(self.outcome == "converged"))

    def counts(self) -> dict:
        """JSON-ready counts, the vehicles, the verdict."""
        return {"n_vehicles": int(len(self.vehicles)), "n_starts": int(len(self.starts)),
                "converged": int(np.sum(self.outcome == "converged")),
                "diverged": int(np.sum(self.outcome == "diverged")),
                "other": int(np.sum(self.outcome == "other")),
                "boundary_scale": BOUNDARY_SCALE, "seed": self.seed,
                "all_converged": self.passed}

    def require(self) -> "RobustCheck":
        """Raise CertificateBug unless every start converged."""
        if not self.passed:
            bad = int(np.flatnonzero(self.outcome != "converged")[0])
            raise CertificateBug(f"a start on {BOUNDARY_SCALE} x the robust region's boundary "
                                 f"did not converge ({self.outcome[bad]}) on the vehicle "
                                 f"{self.vehicles[self.vehicle_of_start[bad]].tolist()}")
        return self


def worst_vehicles(loop: SaturatedLoop, box: ParameterBox, *, steps: int = 6) -> np.ndarray:
    """The box's vertices, then a local search of our own from the vertex whose linear part
    decays slowest: coordinate steps (half the box's width, halved each round) that keep the
    slowest decay, inside the box. Rows theta."""
    tp = trim(loop.params)

    def margin(t):
        return -float(np.max(saturated_loop(box.params_at(loop.params, t),
                                            trim_point=tp).poles.real))
    verts = box.vertices()
    m = np.array([margin(t) for t in verts])
    best, mb = verts[int(np.argmin(m))].copy(), float(m.min())
    h = 0.5 * (box.hi - box.lo)
    found = []
    for _ in range(steps):
        improved = False
        for k in range(len(best)):
            for s in (-1.0, 1.0):
                t = best.copy()
                t[k] = np.clip(t[k] + s * h[k], box.lo[k], box.hi[k])
                mt = margin(t)
                if mt < mb:
                    best, mb, improved = t, mt, True
        if not improved:
            h = h / 2
        found.append(best.copy())
    return np.vstack([verts, np.unique(np.array(found), axis=0)])


def check(cert: RobustCertificate, loop: SaturatedLoop, box: ParameterBox, vehicles=None, *,
          n_per_vehicle: int = 4, seed: int = 0, model=None, t_final: float = T_FINAL,
          dt: float = DT, threads: int = 2) -> RobustCheck:
    """Fly ``n_per_vehicle`` seeded starts on BOUNDARY_SCALE x the boundary about each
    vehicle's own equilibrium (Newton on its exact loop), every run with its vehicle's Params,
    in one batch call."""
    vehicles = box.vertices() if vehicles is None else np.atleast_2d(np.asarray(vehicles, float))
    if n_per_vehicle < 1:
        raise ParameterError("n_per_vehicle", n_per_vehicle, "an integer >= 1")
    if not isinstance(model, BatchModel):
        model = load_batch(None if model is None else getattr(model, "directory", model))
    rng = np.random.default_rng(seed)
    tp = trim(loop.params)
    params, full, eqs, which, starts = [], [], [], [], []
    for i, th in enumerate(vehicles):
        lv = saturated_loop(box.params_at(loop.params, th), trim_point=tp)
        x0 = cert.sample(n_per_vehicle, rng, lv.x_eq, boundary=True, scale=BOUNDARY_SCALE)
        full.append(lv.full_state(x0))
        eqs.append(np.repeat(lv.full_state(lv.x_eq), n_per_vehicle, axis=0))
        params += [lv.params] * n_per_vehicle
        which += [i] * n_per_vehicle
        starts.append(x0)
    full, eqs = np.vstack(full), np.vstack(eqs)
    names = model.cl_states
    nb = len(layout.PLANT_STATES) + len(layout.INPUTS)
    bounds = [{nm: max(DEFAULT_BOUNDS[nm], abs(e[j]) + DIVERGE_FACTOR * abs(r[j] - e[j]))
               for j, nm in enumerate(names[:nb])} for r, e in zip(full, eqs)]
    res = model.run(params, full, t_final=t_final, dt=dt, bounds=bounds, threads=threads,
                    settling=False)
    npl = len(layout.PLANT_STATES)
    err = np.abs(res.x_final[:, :nb] - eqs[:, :nb])
    tol = np.array([CONVERGED_TOL[s] for s in layout.PLANT_STATES] + [SERVO_TOL] * (nb - npl))
    ok = np.all(err <= tol, axis=1)
    out = np.where(res.diverged, "diverged", np.where(ok, "converged", "other")).astype(object)
    return RobustCheck(vehicles=vehicles, starts=np.vstack(starts),
                       vehicle_of_start=np.array(which), outcome=out, seed=seed)


def robust_study(name: str, loop: SaturatedLoop, box: ParameterBox, *,
                 objective: str = "logdet", alpha: float = 0.0, n_per_vehicle: int = 4,
                 seed: int = 0, model=None) -> dict:
    """One design: the nominal certificate (slab), the robust one over ``box`` (or why there
    is none), and the simulation check on the worst vehicles. JSON-ready."""
    nominal = sat.certify(loop, objective=objective, alpha=alpha)
    out = {"name": name, "box": box.as_dict(), "nominal": {
        "intercepts": nominal.intercepts(),
        "intercepts_display": sat.display_intercepts(nominal.intercepts())}}
    try:
        cert = robust_certify(loop, box, objective=objective, alpha=alpha)
    except (CertificateError, NoEnclosure) as exc:
        out["robust"] = None
        out["reason"] = f"{type(exc).__name__}: {exc}"
        return out
    out["robust"] = cert.as_dict()
    ic, nc = cert.intercepts(), nominal.intercepts()
    out["ratio_to_nominal"] = {k: ic[k] / nc[k] for k in ("z", "w", "theta")}
    if n_per_vehicle > 0:
        wv = worst_vehicles(loop, box)
        out["check"] = check(cert, loop, box, wv, n_per_vehicle=n_per_vehicle, seed=seed,
                             model=model).counts()
    return out


__all__ = ["RobustCheck", "check", "worst_vehicles", "robust_study", "BOUNDARY_SCALE"]
