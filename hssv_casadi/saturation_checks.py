"""Simulation checks of the saturation certificates (docs/saturation.md §4): seeded starts
inside and on 0.99 x the boundary of a certified ellipsoid, and the empirical region (grids on
the z-w and z-theta slices, scans along each axis), all on the compiled batch engine with the
limited servos and the full model (planing on), flown about the trim (delta_ff, x_ref set).

A start inside a certified region that does not converge is a bug in the certificate:
:meth:`SimulationCheck.require` raises :class:`~hssv_casadi.errors.CertificateBug`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import layout
from .analysis.roa import CONVERGED_TOL, DIVERGE_FACTOR
from .analysis.saturation import SaturatedLoop, SaturationCertificate
from .errors import CertificateBug, ParameterError

#: Horizon of the checks [s] and step [s] (RK4 as every simulation of the project).
T_FINAL = 10.0
DT = 1e-4
#: Convergence tolerance on the servo angles [rad] (the plant's: analysis.roa.CONVERGED_TOL).
SERVO_TOL = 1e-3
#: Boundary starts are placed on this fraction of the certified boundary.
BOUNDARY_SCALE = 0.99


def simulate(loop: SaturatedLoop, x0s, *, model=None, t_final: float = T_FINAL,
             dt: float = DT, threads: int = 2) -> np.ndarray:
    """Outcome ("converged" | "diverged" | "other") of each start (rows of loop states),
    simulated in one batch call with the loop's Params (limited servos, trim law)."""
    from .batch import BatchModel, load_batch
    from .simulate import DEFAULT_BOUNDS

    x0s = np.atleast_2d(np.asarray(x0s, float))
    if x0s.ndim != 2 or x0s.shape[1] != loop.n:
        raise ParameterError("x0s", f"array of shape {x0s.shape}", f"(m, {loop.n}) states "
                                                                   f"{loop.state_names}")
    if not isinstance(model, BatchModel):
        model = load_batch(None if model is None else model)
    full = loop.full_state(x0s)
    eq = loop.full_state(loop.x_eq)[0]
    names = model.cl_states
    nb = len(layout.PLANT_STATES) + len(layout.INPUTS)
    bounds = [{nm: max(DEFAULT_BOUNDS[nm], abs(eq[i]) + DIVERGE_FACTOR * abs(row[i] - eq[i]))
               for i, nm in enumerate(names[:nb])} for row in full]
    res = model.run(loop.params, full, t_final=t_final, dt=dt, bounds=bounds, threads=threads,
                    settling=False)
    npl = len(layout.PLANT_STATES)
    err = np.abs(res.x_final[:, :nb] - eq[:nb])
    tol = np.array([CONVERGED_TOL[s] for s in layout.PLANT_STATES] + [SERVO_TOL] * (nb - npl))
    ok = np.all(err <= tol, axis=1)
    out = np.where(res.diverged, "diverged", np.where(ok, "converged", "other"))
    return out.astype(object)


@dataclass(frozen=True)
class SimulationCheck:
    """Seeded starts inside and on BOUNDARY_SCALE x the boundary of a certificate."""

    inside: np.ndarray
    boundary: np.ndarray
    outcome_inside: np.ndarray
    outcome_boundary: np.ndarray
    seed: int
    t_final: float

    def counts(self) -> dict:
        def c(o):
            return {k: int(np.sum(o == k)) for k in ("converged", "diverged", "other")}
        return {"inside": c(self.outcome_inside), "boundary": c(self.outcome_boundary),
                "n_inside": int(self.inside.shape[0]), "n_boundary": int(self.boundary.shape[0]),
                "boundary_scale": BOUNDARY_SCALE, "seed": self.seed, "t_final_s": self.t_final,
                "all_converged": self.passed}

    @property
    def passed(self) -> bool:
        return bool(np.all(self.outcome_inside == "converged")
                    and np.all(self.outcome_boundary == "converged"))

    def require(self, what: str = "the certificate") -> "SimulationCheck":
        """Raise CertificateBug unless every start converged."""
        if not self.passed:
            bad = np.concatenate([self.inside[self.outcome_inside != "converged"],
                                  self.boundary[self.outcome_boundary != "converged"]])
            raise CertificateBug(f"{what}: {len(bad)} of {len(self.inside) + len(self.boundary)}"
                                 f" certified starts did not converge (first: "
                                 f"{np.array2string(bad[0], precision=5)}): a certificate bug")
        return self


def check(cert: SaturationCertificate, loop: SaturatedLoop, *, n_inside: int = 100,
          n_boundary: int = 100, seed: int = 20221115, model=None, t_final: float = T_FINAL,
          threads: int = 2) -> SimulationCheck:
    """Simulate ``n_inside`` uniform starts inside the ellipsoid and ``n_boundary`` on
    BOUNDARY_SCALE x its boundary (seeded) with the full model and both limits."""
    if tuple(cert.state_names) != tuple(loop.state_names):
        raise ParameterError("cert.state_names", cert.state_names, f"the loop's "
                                                                   f"{loop.state_names}")
    for nm, v in (("n_inside", n_inside), ("n_boundary", n_boundary)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ParameterError(nm, v, "an integer >= 0")
    rng = np.random.default_rng(seed)
    xi = cert.sample(n_inside, rng)
    xb = cert.sample(n_boundary, rng, boundary=True, scale=BOUNDARY_SCALE)
    out = simulate(loop, np.vstack([xi, xb]), model=model, t_final=t_final, threads=threads) \
        if n_inside + n_boundary else np.array([], dtype=object)
    return SimulationCheck(xi, xb, out[:n_inside], out[n_inside:], int(seed), float(t_final))


@dataclass(frozen=True)
class EmpiricalRegion:
    """The region with the limits by simulation: slices and axis scans about x_eq.

    slices : {"z-w": (gz, gw, outcome grid (n, n)), "z-theta": ...}
    axes : {state: {"certified", "empirical" (largest |offset| with every scanned start up to
        it converging, the smaller of both signs), "ratio", "scan_max" (the scan's end)}}
    """

    slices: dict
    axes: dict

    def ratios(self) -> dict:
        return {k: v["ratio"] for k, v in self.axes.items()}

    def as_dict(self) -> dict:
        return {"axes": self.axes,
                "slices": {k: {"x": v[0].tolist(), "y": v[1].tolist(),
                               "converged": (v[2] == "converged").tolist()}
                           for k, v in self.slices.items()}}


def empirical_region(cert: SaturationCertificate, loop: SaturatedLoop, *, grid: int = 21,
                     span: float = 3.0, scan: int = 40, scan_span: float = 6.0, model=None,
                     t_final: float = T_FINAL, threads: int = 2,
                     axes=("z", "w", "theta")) -> EmpiricalRegion:
    """Grids over the z-w and z-theta slices through x_eq (others at x_eq), ``span`` x the
    certified intercepts either side, and scans along each axis up to ``scan_span`` x the
    intercept (``scan`` points a side); the conservatism ratio per axis is empirical /
    certified intercept (a scan that never fails gives a lower bound, flagged)."""
    names = list(loop.state_names)
    ic = cert.intercepts()
    rows, tags = [], []
    for a, b in (("z", "w"), ("z", "theta")):
        ga = loop.x_eq[names.index(a)] + np.linspace(-span, span, grid) * ic[a]
        gb = loop.x_eq[names.index(b)] + np.linspace(-span, span, grid) * ic[b]
        A, B = np.meshgrid(ga, gb, indexing="ij")
        x = np.repeat(loop.x_eq[None, :], A.size, axis=0)
        x[:, names.index(a)] = A.ravel()
        x[:, names.index(b)] = B.ravel()
        rows.append(x)
        tags.append((f"{a}-{b}", ga, gb))
    fr = np.linspace(1.0 / scan, 1.0, scan) * scan_span
    for a in axes:
        for sgn in (1.0, -1.0):
            x = np.repeat(loop.x_eq[None, :], scan, axis=0)
            x[:, names.index(a)] += sgn * fr * ic[a]
            rows.append(x)
    out = simulate(loop, np.vstack(rows), model=model, t_final=t_final, threads=threads)
    k = 0
    slices = {}
    for tag, ga, gb in tags:
        slices[tag] = (ga, gb, out[k:k + grid * grid].reshape(grid, grid))
        k += grid * grid
    res_axes = {}
    for a in axes:
        reach = []
        for _ in (1.0, -1.0):
            o = out[k:k + scan]
            k += scan
            bad = np.nonzero(o != "converged")[0]
            reach.append(fr[bad[0] - 1] if bad.size and bad[0] > 0 else
                         (0.0 if bad.size else math.inf))
        r = min(reach)
        capped = math.isinf(r)
        r = scan_span if capped else r
        res_axes[a] = {"certified": ic[a], "empirical": r * ic[a], "ratio": r,
                       "at_least": capped, "scan_max": scan_span * ic[a]}
    return EmpiricalRegion(slices, res_axes)


__all__ = ["simulate", "check", "SimulationCheck", "empirical_region", "EmpiricalRegion",
           "T_FINAL", "BOUNDARY_SCALE"]
