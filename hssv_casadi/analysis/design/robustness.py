"""How robust a state-feedback gain is: to parameter errors, and across operating points.

* :func:`perturbation_study`: the paper designs for "a system error of 10 %". The physical
  parameters are drawn independently and uniformly within +-``rel`` of their nominal values
  (seeded, reproducible), the plant is re-linearised exactly at level flight for each sample,
  and the closed-loop eigenvalues of A_p + B_p K are compared with the nominal ones against
  the Bauer-Fike bound  min_j |mu - lambda_j| <= kappa_2(X) ||E||_2,
  E = (A_p + B_p K) - (A + B K). Bauer-Fike holds with the 2-norm condition number of any
  eigenvector matrix X of A + B K; kappa_2 <= kappa_F, so the paper's kappa_F ||E||_2 is a
  valid but looser bound. Both are reported.
* :func:`operating_point_sweep`: the robust gain designed on a grid of speeds and
  cavitation numbers, with its trim and stability margins.

The linearisation point is x = 0 (w = q = theta = 0): there A and B do not depend on the trim
deflections (the plant is affine in u) and the planing force is zero with zero slope.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.optimize

from ...base import vectors as layout
from ...base.errors import ParameterError
from ...model.functions import build
from ...base.paper import PAPER_POLES
from ...model.params import Params, Vehicle
from ..linear.conditioning import conditioning, match_poles, readonly
from ..linear.linearize import plant_jacobians
from .placement import robust_place
from ..linear.trim import TrimPoint, trim

#: The physical parameters perturbed by default: the vehicle and the water (not the operating
#: condition V, sigma, and not g, which does not enter A or B).
PERTURBED_PARAMETERS: tuple[str, ...] = ("m", "L", "n", "Rn", "R", "Cx0", "rho")
#: Every Vehicle field that may be perturbed.
PERTURBABLE: tuple[str, ...] = ("g", "m", "L", "n", "Rn", "R", "V", "sigma", "Cx0", "rho")


@dataclass(frozen=True)
class ParameterSamples:
    """Seeded multiplicative samples of vehicle parameters.

    Attributes
    ----------
    parameters : names of the perturbed Vehicle fields
    factors : (N, len(parameters)) multipliers, uniform on [1 - rel, 1 + rel]
    valid : (N,) whether the sample is a valid vehicle (cavity formulas defined)
    rel, seed : the half-width and the seed
    """

    parameters: tuple
    factors: np.ndarray
    valid: np.ndarray
    rel: float
    seed: int


def sample_parameters(n_samples: int = 1000, rel: float = 0.1, seed: int = 0,
                      parameters=PERTURBED_PARAMETERS, base: Vehicle | None = None
                      ) -> tuple[ParameterSamples, list]:
    """Draw ``n_samples`` vehicles with each of ``parameters`` multiplied by an independent
    uniform factor on [1 - rel, 1 + rel] (``numpy.random.default_rng(seed)``).

    Returns the samples and the list of Vehicles (None where a sample is not a valid
    vehicle; those are counted, never silently replaced).
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)) \
            or n_samples < 1:
        raise ParameterError("n_samples", n_samples, "an integer >= 1")
    try:
        rel = float(rel)
    except (TypeError, ValueError):
        raise ParameterError("rel", rel, "a number in (0, 1)") from None
    if not 0.0 < rel < 1.0:
        raise ParameterError("rel", rel, "a number in (0, 1)")
    parameters = tuple(parameters)
    bad = [p for p in parameters if p not in PERTURBABLE]
    if bad or not parameters:
        raise ParameterError("parameters", parameters, f"a non-empty subset of {PERTURBABLE}")
    base = base or Vehicle()
    rng = np.random.default_rng(seed)
    factors = rng.uniform(1.0 - rel, 1.0 + rel, size=(int(n_samples), len(parameters)))
    vehicles, valid = [], np.zeros(int(n_samples), bool)
    for i, f in enumerate(factors):
        try:
            vehicles.append(dataclasses.replace(
                base, **{p: getattr(base, p) * fi for p, fi in zip(parameters, f)}))
            valid[i] = True
        except ParameterError:
            vehicles.append(None)
    factors.setflags(write=False)
    valid.setflags(write=False)
    return ParameterSamples(parameters, factors, valid, rel, int(seed)), vehicles


def _jacobians_batch(vehicles: list) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) at x = 0, u = 0 for many vehicles in one CasADi map call."""
    P = np.column_stack([Params(vehicle=v).to_vector() for v in vehicles])
    N = P.shape[1]
    nx, nu = len(layout.PLANT_STATES), len(layout.INPUTS)
    jac = build()["hssv_plant_jac"].map(N)
    A, B = jac(np.zeros((nx, N)), np.zeros((nu, N)), P)
    # map concatenates horizontally: [A_1, ..., A_N]
    A = np.array(A).reshape(nx, N, nx).transpose(1, 0, 2)
    B = np.array(B).reshape(nx, N, nu).transpose(1, 0, 2)
    return A, B


@dataclass(frozen=True)
class RobustnessResult:
    """Closed-loop eigenvalues of one gain over parameter samples.

    Attributes
    ----------
    label : the gain's name
    K : (2, 4) gain
    nominal_poles : eigenvalues of A + B K (nominal)
    kappa_2 : the Bauer-Fike factor used (smallest valid kappa_2 of an eigenvector matrix)
    kappa_F : kappa_F (min over column scalings) of the nominal eigenvector matrix
    samples : the ParameterSamples (the same seed gives the same samples for every gain)
    eigenvalues : (N_valid, n) perturbed closed-loop eigenvalues, matched to nominal_poles
    shift : (N_valid,) max over perturbed eigenvalues of the distance to the nearest
        nominal one (the quantity Bauer-Fike bounds)
    norm_E : (N_valid,) ||E||_2
    bound_2, bound_F : kappa_2 ||E||_2 and kappa_F ||E||_2
    max_real : (N_valid,) largest real part of the perturbed eigenvalues
    """

    label: str
    K: np.ndarray
    nominal_poles: np.ndarray
    kappa_2: float
    kappa_F: float
    samples: ParameterSamples
    eigenvalues: np.ndarray
    shift: np.ndarray
    norm_E: np.ndarray
    bound_2: np.ndarray
    bound_F: np.ndarray
    max_real: np.ndarray

    @property
    def n_valid(self) -> int:
        """The number of perturbed samples kept (those with a valid linearisation)."""
        return int(self.shift.size)

    @property
    def fraction_stable(self) -> float:
        """Fraction of valid samples whose closed loop is asymptotically stable."""
        return float(np.mean(self.max_real < 0.0))

    @property
    def bauer_fike_holds(self) -> float:
        """Fraction of samples with shift <= kappa_2 ||E||_2 (must be 1: a theorem)."""
        return float(np.mean(self.shift <= self.bound_2 * (1 + 1e-9)))

    def pole_spread(self) -> list[dict]:
        """Per nominal pole: the range of its perturbed real parts and the largest |shift|."""
        out = []
        for j, lam in enumerate(self.nominal_poles):
            e = self.eigenvalues[:, j]
            out.append({"nominal": complex(lam), "real_min": float(e.real.min()),
                        "real_max": float(e.real.max()),
                        "max_abs_shift": float(np.max(np.abs(e - lam))),
                        "max_rel_shift": float(np.max(np.abs(e - lam)) / abs(lam))
                        if lam != 0 else math.nan})
        return out

    def summary(self) -> dict:
        """JSON-ready summary."""
        return {
            "label": self.label, "K": np.asarray(self.K).tolist(),
            "kappa_2": self.kappa_2, "kappa_F": self.kappa_F,
            "n_samples": int(self.samples.factors.shape[0]), "n_valid": self.n_valid,
            "rel": self.samples.rel, "seed": self.samples.seed,
            "parameters": list(self.samples.parameters),
            "fraction_stable": self.fraction_stable,
            "bauer_fike_holds": self.bauer_fike_holds,
            "max_shift": float(self.shift.max()),
            "median_shift": float(np.median(self.shift)),
            "max_norm_E": float(self.norm_E.max()),
            "max_bound_2": float(self.bound_2.max()),
            "median_shift_over_bound_2": float(np.median(self.shift / self.bound_2)),
            "max_shift_over_bound_2": float(np.max(self.shift / self.bound_2)),
            "worst_max_real": float(self.max_real.max()),
            "pole_spread": [{**d, "nominal": [d["nominal"].real, d["nominal"].imag]}
                            for d in self.pole_spread()],
        }


def perturbation_study(gains: dict, *, base_params: Params | None = None, rel: float = 0.1,
                       n_samples: int = 1000, seed: int = 0,
                       parameters=PERTURBED_PARAMETERS) -> dict[str, RobustnessResult]:
    """Closed-loop eigenvalues of each gain in ``gains`` ({label: (2, 4) K}) over the same
    seeded parameter samples (see :func:`sample_parameters`).

    Examples
    --------
    >>> from hssv_casadi.control.controllers import pole_placement_gain
    >>> from hssv_casadi.analysis.design.robustness import perturbation_study
    >>> res = perturbation_study({"robust": pole_placement_gain()}, n_samples=50)
    >>> res["robust"].bauer_fike_holds
    1.0
    """
    base_params = base_params or Params()
    samples, vehicles = sample_parameters(n_samples, rel, seed, parameters,
                                          base_params.vehicle)
    valid = [v for v in vehicles if v is not None]
    if not valid:
        raise ParameterError("rel", rel, "a spread that leaves some valid vehicles")
    A0, B0 = plant_jacobians(Params(vehicle=base_params.vehicle))
    Ap, Bp = _jacobians_batch(valid)
    out = {}
    for label, K in gains.items():
        K = np.asarray(K, dtype=float)
        if K.shape != (len(layout.INPUTS), len(layout.PLANT_STATES)):
            raise ParameterError(f"gains[{label!r}]", f"array of shape {K.shape}",
                                 "a (2, 4) gain over [z, w, q, theta]")
        Acl = A0 + B0 @ K
        c = conditioning(Acl)
        nominal = c.eigenvalues[np.argsort(c.eigenvalues.real)]
        Acl_p = Ap + Bp @ K
        E = Acl_p - Acl
        norm_E = np.linalg.norm(E, 2, axis=(1, 2))
        eig = np.linalg.eigvals(Acl_p)
        shift = np.max(np.min(np.abs(eig[:, :, None] - nominal[None, None, :]), axis=2), axis=1)
        matched = np.array([match_poles(e, nominal)[0] for e in eig])
        out[label] = RobustnessResult(
            label, readonly(K), readonly(nominal), c.kappa_2, c.kappa_F, samples,
            readonly(matched), readonly(shift), readonly(norm_E), readonly(c.kappa_2 * norm_E),
            readonly(c.kappa_F * norm_E), readonly(eig.real.max(axis=1)))
    return out


# --------------------------------------------------------------------------------------
# Stability margins
# --------------------------------------------------------------------------------------
def stability_radius(A_cl: np.ndarray, omega_max: float | None = None) -> tuple[float, float]:
    """Complex unstructured stability radius (distance to instability, 2-norm):
    r = min over real omega of sigma_min(A_cl - i omega I), the smallest ||E||_2 for which
    A_cl + E has an eigenvalue on the imaginary axis (Van Loan 1985). Returns (r, omega*).
    A grid over omega in [0, omega_max] (default 10 x the spectral radius; real A_cl is
    symmetric in omega) refined by a bounded scalar minimisation around the best point.
    Bauer-Fike gives r >= min|Re lambda| / kappa_2(X)."""
    A_cl = np.asarray(A_cl, dtype=float)
    n = A_cl.shape[0]
    if np.max(np.linalg.eigvals(A_cl).real) >= 0:
        return 0.0, math.nan
    I = np.eye(n)
    rho = float(np.max(np.abs(np.linalg.eigvals(A_cl))))
    omega_max = omega_max or 10.0 * max(rho, 1.0)

    def smin(w):
        return float(np.linalg.svd(A_cl - 1j * w * I, compute_uv=False)[-1])

    grid = np.concatenate([[0.0], np.geomspace(1e-3 * max(rho, 1.0), omega_max, 600)])
    vals = np.array([smin(w) for w in grid])
    k = int(np.argmin(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    best_w, best = grid[k], vals[k]
    if hi > lo:
        r = scipy.optimize.minimize_scalar(smin, bounds=(lo, hi), method="bounded",
                                           options={"xatol": 1e-10 * max(hi, 1.0)})
        if r.fun < best:
            best_w, best = float(r.x), float(r.fun)
    return float(best), float(best_w)


def gain_margins(A, B, K, k_max: float = 100.0) -> tuple[float, float]:
    """Range (k_lo, k_hi) of a common factor k on the gain (A + k B K) around k = 1 over
    which the closed loop stays stable; k_hi = inf if stable up to ``k_max``, k_lo = 0 if
    stable down to k = 0 (the open loop here has a double eigenvalue 0, so k_lo > 0)."""
    A, B, K = (np.asarray(M, dtype=float) for M in (A, B, K))

    def stable(k):
        return bool(np.max(np.linalg.eigvals(A + k * B @ K).real) < 0.0)

    if not stable(1.0):
        return math.nan, math.nan

    def edge(ks):
        prev = 1.0
        for k in ks:
            if not stable(k):
                a, b = prev, k
                for _ in range(60):
                    mid = 0.5 * (a + b)
                    a, b = (mid, b) if stable(mid) else (a, mid)
                return 0.5 * (a + b)
            prev = k
        return None

    hi = edge(np.geomspace(1.0, k_max, 200)[1:])
    lo = edge(np.geomspace(1.0, 1e-6, 200)[1:])
    return (0.0 if lo is None else float(lo)), (math.inf if hi is None else float(hi))


# --------------------------------------------------------------------------------------
# Across operating points
# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class OperatingPointDesign:
    """The robust design at one (V, sigma), beside the YT baseline."""

    V: float
    sigma: float
    trim: TrimPoint
    open_loop_poles: np.ndarray
    K: np.ndarray
    kappa_F: float
    kappa_F_unit: float
    kappa_F_yt: float
    kappa_F_unit_yt: float
    accepted: bool
    max_real: float
    stability_radius: float
    bauer_fike_radius: float
    gain_margin: tuple

    def row(self) -> dict:
        """JSON-ready table row (angles in deg)."""
        return {
            "V": self.V, "sigma": self.sigma,
            "trim_delta_c_deg": math.degrees(self.trim.delta_c),
            "trim_delta_f_deg": math.degrees(self.trim.delta_f),
            "trim_within_limits": self.trim.within_limits,
            "K": np.asarray(self.K).tolist(), "kappa_F": self.kappa_F,
            "kappa_F_unit": self.kappa_F_unit, "kappa_F_yt": self.kappa_F_yt,
            "kappa_F_unit_yt": self.kappa_F_unit_yt, "accepted": self.accepted,
            "max_real": self.max_real, "stability_radius": self.stability_radius,
            "bauer_fike_radius": self.bauer_fike_radius,
            "gain_margin_lo": self.gain_margin[0], "gain_margin_hi": self.gain_margin[1],
        }


@dataclass(frozen=True)
class SweepResult:
    """Designs on a (V, sigma) grid; ``designs`` in row-major order (speed, then sigma).
    ``failures`` lists (V, sigma, message) of grid points with no trim or no design."""

    speeds: tuple
    sigmas: tuple
    poles: tuple
    convention: str
    designs: tuple
    failures: tuple

    def rows(self) -> list[dict]:
        """One flat dict a design (its ``row()``), in the grid's row-major order, for tables."""
        return [d.row() for d in self.designs]


def design_at(V: float, sigma: float, poles=PAPER_POLES, *, convention: str = "consistent",
              base: Params | None = None, n_random_starts: int = 4, seed: int = 0
              ) -> OperatingPointDesign:
    """Trim, linearise and design the robust gain at (V, sigma); the margins of the design."""
    base = base or Params()
    vehicle = dataclasses.replace(base.vehicle, V=V, sigma=sigma, convention=convention)
    params = dataclasses.replace(base, vehicle=vehicle)
    tp = trim(params)
    A, B = plant_jacobians(params)
    res = robust_place(A, B, poles, n_random_starts=n_random_starts, seed=seed, strict=False)
    yt = res.baseline("scipy YT")
    Acl = A + B @ res.K
    lam = np.linalg.eigvals(Acl)
    r, _ = stability_radius(Acl)
    c = conditioning(Acl)
    return OperatingPointDesign(
        float(V), float(sigma), tp, readonly(np.linalg.eigvals(A)), res.K, res.kappa_F,
        res.kappa_F_unit, yt.kappa_F, yt.kappa_F_unit, res.accepted, float(lam.real.max()),
        r, float(-lam.real.max() / c.kappa_2), gain_margins(A, B, res.K))


def operating_point_sweep(speeds=(50.0, 60.0, 70.0, 75.0, 80.0, 90.0, 100.0),
                          sigmas=(0.022, 0.026, 0.030, 0.034), poles=PAPER_POLES, *,
                          convention: str = "consistent", base: Params | None = None,
                          n_random_starts: int = 4, seed: int = 0) -> SweepResult:
    """:func:`design_at` on every (V, sigma) of the grid. Grid points where the cavity
    formulas are undefined or there is no trim are listed in ``failures`` (with the
    ParameterError's message), not dropped silently."""
    designs, failures = [], []
    for V in speeds:
        for s in sigmas:
            try:
                designs.append(design_at(V, s, poles, convention=convention, base=base,
                                         n_random_starts=n_random_starts, seed=seed))
            except ParameterError as exc:
                failures.append((float(V), float(s), str(exc)))
    return SweepResult(tuple(map(float, speeds)), tuple(map(float, sigmas)), tuple(poles),
                       convention, tuple(designs), tuple(failures))
