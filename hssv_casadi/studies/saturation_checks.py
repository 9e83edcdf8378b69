"""Simulation checks of the saturation certificates (docs/saturation.md §4): seeded starts
inside and on 0.99 x the boundary of a certified ellipsoid, and the empirical region (grids on
the z-w and z-theta slices, scans along each axis), all on the compiled batch engine with the
limited servos and the full model (planing on), flown about the trim (delta_ff, x_ref set).

A start inside a certified region that does not converge is a bug in the certificate:
:meth:`SimulationCheck.require` raises :class:`~hssv_casadi.base.errors.CertificateBug`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..control import controllers
from ..base import vectors as layout
from ..analysis.saturation import saturation_lmi as sat
from ..analysis.saturation.saturation_lmi import (SaturatedLoop, SaturationCertificate,
                                                  saturated_loop)
from ..analysis.saturation.saturation_hull import certify_hull, synthesize_hull
from ..analysis.saturation.saturation_sos import DEFAULT_ITERATIONS, certify_sos
from ..analysis.saturation.saturation_synthesis import synthesize, synthesize_anti_windup, tradeoff
from ..base.errors import CertificateBug, CertificateError, ParameterError
from ..control.gain_files import read_gain_file
from ..model.params import Actuators, Params, Vehicle
from ..runtime.batch import BatchModel, load_batch
from .contraction import contraction_test
from .limited_runs import T_FINAL, simulate

#: Boundary starts are placed on this fraction of the certified boundary.
BOUNDARY_SCALE = 0.99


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
        """Outcome counts inside and on the boundary, sizes, seed, t_final [s], the verdict."""
        def c(o):
            return {k: int(np.sum(o == k)) for k in ("converged", "diverged", "other")}
        return {"inside": c(self.outcome_inside), "boundary": c(self.outcome_boundary),
                "n_inside": int(self.inside.shape[0]), "n_boundary": int(self.boundary.shape[0]),
                "boundary_scale": BOUNDARY_SCALE, "seed": self.seed, "t_final_s": self.t_final,
                "all_converged": self.passed}

    @property
    def passed(self) -> bool:
        """Whether every start inside and on the scaled boundary converged."""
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
        """The conservatism per state axis: empirical / certified intercept."""
        return {k: v["ratio"] for k, v in self.axes.items()}

    def as_dict(self) -> dict:
        """JSON-ready: the axis scans and the slices (grids [SI, rad], converged flags)."""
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


# --------------------------------------------------------------------------------------------
# A design's study: certificates (slab and planing sector), their simulation checks, the
# empirical region and the conservatism ratios, as one JSON-ready record.

def law_dict(loop: SaturatedLoop) -> dict:
    """The command law delta_cmd = delta_ff + K ([x; delta] - x_ref) (+ the LADRC's u)."""
    p = loop.params
    return {"K": p.gain.tolist(), "K_rows": list(layout.INPUTS),
            "K_columns": list(layout.FEEDBACK_STATES), "delta_ff": list(p.delta_ff),
            "x_ref": list(p.x_ref), "ladrc_enabled": bool(p.ladrc.enabled),
            "sign_convention": "delta_cmd = delta_ff + K ([x; delta] - x_ref) + g_u u_ladrc"}


@dataclass
class DesignStudy:
    """Everything computed for one design (objects kept for the figures)."""

    name: str
    loop: SaturatedLoop
    certificates: dict          # {"slab": cert, "sector": cert or None}
    checks: dict                # {"slab": SimulationCheck, ...}
    empirical: EmpiricalRegion | None
    errors: dict
    timing: dict

    def as_dict(self, with_slices: bool = False) -> dict:
        """JSON-ready summary of the design: law, equilibrium, certificates, checks, conservatism.

        Parameters
        ----------
        with_slices : bool, optional
            Also the empirical slices (the grids, large); off by default.

        Returns
        -------
        dict
            The law, states, x_eq, trim deflections and angle margins [deg], the linear part's
            largest real pole [1/s], each certificate, the simulation checks, errors and timing
            [s], the empirical region and its ratios when computed.
        """
        out = {"name": self.name, "law": law_dict(self.loop),
               "state_names": list(self.loop.state_names), "x_eq": self.loop.x_eq.tolist(),
               "trim_deflections_deg": np.degrees(self.loop.trim_u).tolist(),
               "angle_margin_deg": np.degrees(self.loop.u0).tolist(),
               "linear_poles_max_real": float(np.max(self.loop.poles.real)),
               "certificates": {k: (None if c is None else c.as_dict())
                                for k, c in self.certificates.items()},
               "simulation_check": {k: c.counts() for k, c in self.checks.items()},
               "errors": self.errors, "timing_s": self.timing}
        if self.empirical is not None:
            emp = self.empirical.as_dict()
            if not with_slices:
                emp.pop("slices")
            out["empirical"] = emp
            out["conservatism_ratio"] = self.empirical.ratios()
        return out


def design_study(name: str, loop: SaturatedLoop, *, objective: str = "logdet",
                 directions=None, alpha: float = 0.0, sector: bool = True,
                 n_samples: int = 100, grid: int = 17, seed: int = 20221115, model=None,
                 t_final: float = T_FINAL, threads: int = 2,
                 strict: bool = True, scan: int = 40, hull: bool = False,
                 sos: bool = False, sos_iterations: int = DEFAULT_ITERATIONS) -> DesignStudy:
    """Certify ``loop`` (slab, and the best planing sector; with ``hull`` also the hull of
    ellipsoids along z, w, theta, docs/saturation.md §7; with ``sos`` the quartic region of
    §8 after ``sos_iterations`` alternations), check every certificate by
    ``n_samples`` starts inside and on 0.99 x the boundary, map the empirical region around
    the slab certificate (``grid`` x ``grid`` per slice; 0: none). ``strict``: a failed
    simulation check raises CertificateBug (else it is only reported)."""
    certs, checks, errors, timing = {}, {}, {}, {}
    t0 = time.perf_counter()
    try:
        certs["slab"] = sat.certify(loop, planing="slab", objective=objective,
                                    directions=directions, alpha=alpha)
    except CertificateError as exc:
        certs["slab"] = None
        errors["slab"] = f"{type(exc).__name__}: {exc}"
    if sector:
        try:
            certs["sector"] = sat.best_sector_certificate(loop, objective=objective,
                                                          directions=directions, alpha=alpha)
        except CertificateError as exc:
            certs["sector"] = None
            errors["sector"] = f"{type(exc).__name__}: {exc}"
    if hull:
        try:
            certs["hull"] = certify_hull(loop, alpha=alpha)
        except CertificateError as exc:
            certs["hull"] = None
            errors["hull"] = f"{type(exc).__name__}: {exc}"
    if sos:
        try:
            certs["sos"] = certify_sos(loop, alpha=alpha, iterations=sos_iterations)
        except CertificateError as exc:
            certs["sos"] = None
            errors["sos"] = f"{type(exc).__name__}: {exc}"
    timing["lmi"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for k, c in certs.items():
        if c is None or n_samples <= 0:
            continue
        ck = check(c, loop, n_inside=n_samples, n_boundary=n_samples, seed=seed, model=model,
                   t_final=t_final, threads=threads)
        checks[k] = ck
        if strict:
            ck.require(f"{name}, {k} certificate")
    timing["simulation_check"] = time.perf_counter() - t0
    emp = None
    t0 = time.perf_counter()
    if grid > 0 and certs.get("slab") is not None:
        emp = empirical_region(certs["slab"], loop, grid=grid, model=model, t_final=t_final,
                               threads=threads, scan=scan)
    timing["empirical"] = time.perf_counter() - t0
    return DesignStudy(name, loop, certs, checks, emp, errors, timing)


__all__ += ["design_study", "DesignStudy", "law_dict"]

#: The shipped designs analysed with the limits (controllers.by_name names).
SHIPPED = ("pp", "pp-slow", "lqr-rate", "ladrc")


def shipped_loops(vehicle=None, names=SHIPPED, actuators=None) -> list:
    """[(label, SaturatedLoop)] of the shipped designs flown about the trim, with the servos
    ``actuators`` (default ``Actuators()``: 20 deg, 600 deg/s, 300 rad/s)."""
    out = []
    for n in names:
        c = controllers.by_name(n, vehicle)
        base = _base(vehicle, actuators)
        out.append((c.name, saturated_loop(c.params(base), name=c.name)))
    return out


def gain_file_law(path) -> dict:
    """K (and delta_ff, x_ref, the operating point ``vehicle`` if present) from a gain file,
    read by the one reader of gain files (:func:`hssv_casadi.control.gain_files.read_gain_file`)."""
    gf = read_gain_file(path)
    law = {"K": gf.K}
    for k in ("delta_ff", "x_ref"):
        if getattr(gf, k) is not None:
            law[k] = getattr(gf, k)
    if gf.designed_at is not None:
        law["vehicle"] = gf.designed_at
    return law


def _base(vehicle, actuators) -> Params:
    """Params at ``vehicle`` (default the nominal one) with the servos ``actuators``."""
    if actuators is not None and not isinstance(actuators, Actuators):
        raise ParameterError("actuators", actuators, "a hssv_casadi.Actuators or None")
    return Params(vehicle=vehicle if vehicle is not None else Vehicle(),
                  actuators=actuators if actuators is not None else Actuators())


def gain_file_loop(path, vehicle=None, actuators=None):
    """The loop of a gain file, flown about the trim with the servos ``actuators``; a
    delta_ff / x_ref in the file must be the trim's (the certificate is about the trim)."""
    law = gain_file_law(path)
    base = _base(vehicle, actuators)
    loop = saturated_loop(dataclasses.replace(base, K=law["K"]), name=str(path))
    for k in ("delta_ff", "x_ref"):
        if k in law:
            want = np.asarray(getattr(loop.params, k))
            got = np.asarray(law[k], float).ravel()
            if got.shape == (4,) and k == "x_ref":
                got = np.concatenate([got, np.zeros(2)])
            if got.shape != want.shape or not np.allclose(got, want, rtol=0, atol=1e-9):
                raise ParameterError(f"{path}: {k}", got.tolist(),
                                     f"the level trim's {want.tolist()} (the certificate is "
                                     f"about the trim) or absent" + _operating_point_hint(
                                         law.get("vehicle"), base.vehicle))
    return loop


def _operating_point_hint(designed, analysed) -> str:
    """'; the file was designed at V = .., sigma = .. and is analysed at ..' when the gain
    file records a different operating point (hssv design writes it), else ''."""
    if not isinstance(designed, dict):
        return ""
    try:
        V, sig = float(designed["V"]), float(designed["sigma"])
    except (KeyError, TypeError, ValueError):
        return ""
    if math.isclose(V, analysed.V, rel_tol=1e-12) and math.isclose(sig, analysed.sigma,
                                                                    rel_tol=1e-12):
        return ""
    return (f"; the file was designed at V = {V:g} m/s, sigma = {sig:g} and is analysed at "
            f"V = {analysed.V:g} m/s, sigma = {analysed.sigma:g} (give --speed/--sigma of the "
            f"design, or a file without delta_ff/x_ref)")


__all__ += ["SHIPPED", "shipped_loops", "gain_file_law", "gain_file_loop"]


# --------------------------------------------------------------------------------------------
# The study behind the `make reproduce` section (report/saturation.py renders it)

#: Empirical map of the report: grid points per slice axis, scan points per axis side.
REPORT_GRID = 13
REPORT_SCAN = 24
#: The issue's targets and the prototype's numbers (intercepts about x_eq) [m, m/s, rad].
TARGETS = {"z": 3.0, "w": 1.5, "theta": math.radians(5.0)}
PROTOTYPE = {"z": 2.1, "w": 1.18, "theta": math.radians(3.3)}
#: Syntheses at alpha = 2 shown: strict (the decay on the whole region) for each objective,
#: and the relaxed reading (the linear part at 2 1/s, the region at a smaller rate).
SYNTHESIS_CASES = (("strict, box", {"objective": "box"}), ("strict, axes", {"objective": "axes"}),
                   ("strict, logdet", {"objective": "logdet"}),
                   ("region 0.5 1/s, box", {"objective": "box", "alpha_region": 0.5}),
                   ("region 0.25 1/s, box", {"objective": "box", "alpha_region": 0.25}))
TRADEOFF_ALPHAS = (0.5, 1.0, 1.5, 2.0, 3.0)
#: Hull certificates (docs/saturation.md §7) at alpha = 2: (label, region decay; None = strict).
HULL_CASES = (("strict", None), ("region 0.25 1/s", 0.25))
#: The necessary condition of docs/saturation.md §9 (studies.contraction) on the strict law:
#: the scales of the targets tried.
CONTRACTION_ETAS = (0.8, 0.9, 1.0, 1.05, 1.1)
#: Quartic certificates (docs/saturation.md §8), strict, for the box law synthesised at each
#: decay rate, with that many alternations of G: 2 1/s (sat-lmi; 3, the default) and 1.6 1/s
#: (the largest tried at which they meet the targets; its first round already does, so 0 to
#: keep `make reproduce` short).
SOS_CASES = ((2.0, 3), (1.6, 0))
#: Depth offsets [m] of the anti-windup's recovery test (no trim feed-forward: the headline's
#: conditions), limited servos, 10 s.
AW_DEPTH_OFFSETS = (0.2, 0.5, 1.0, 2.0, 3.0, 4.0)


@dataclass(frozen=True, kw_only=True)
class SaturationSize:
    """How large :func:`saturation_study` is: the defaults are ``make reproduce``'s; a quick
    size (tests) runs the same code on fewer cases, starts and grid points. Every case list
    keeps its first entries, which the report's rows refer to."""

    n_samples: int = 100
    """Simulated starts inside each certificate, and again on 0.99 x its boundary."""
    grid: int = REPORT_GRID
    scan: int = REPORT_SCAN
    synthesis_cases: tuple = SYNTHESIS_CASES
    tradeoff_alphas: tuple = TRADEOFF_ALPHAS
    hull_cases: tuple = HULL_CASES
    sos_cases: tuple = SOS_CASES
    contraction_etas: tuple = CONTRACTION_ETAS

    def __post_init__(self) -> None:
        for name in ("n_samples", "grid", "scan"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(f"SaturationSize.{name}", v, "an integer >= 1")
        labels = [c[0] for c in self.synthesis_cases]
        need = [c[0] for c in SYNTHESIS_CASES[:4]]
        if labels[:4] != need:
            raise ParameterError("SaturationSize.synthesis_cases", labels,
                                 f"starting with {need} (the report's rows)")


@dataclass
class SaturationStudy:
    """Everything the report's saturation section shows."""

    studies: list
    synthesis: list          # rows {case, intercepts, alpha_region, solve_time_s, ...}
    tradeoff: list
    anti_windup: dict        # {"result": AntiWindupResult, "recovery": {name: [bool]}, ...}
    elapsed_s: float
    hull: list = field(default_factory=list)   # rows {case, result: HullSynthesis, check}
    sos: dict | None = None    # {rows: [{alpha, certificate, check}], contraction (alpha 2)}


def saturation_study(model=None, size: SaturationSize | None = None) -> SaturationStudy:
    """Certificates of every shipped design, the synthesised ones and the LADRC with and
    without anti-windup, each checked by simulation (a failure raises CertificateBug), their
    empirical regions, the syntheses against the targets and the trade-off curve; ``size``
    (default ``make reproduce``'s) how many cases, starts and grid points."""
    size = size or SaturationSize()
    t0 = time.perf_counter()
    bm = model if isinstance(model, BatchModel) else \
        load_batch(None if model is None else getattr(model, "directory", model))
    kw = {"model": bm, "grid": size.grid, "scan": size.scan, "n_samples": size.n_samples}
    studies = [design_study(n, lp, **kw) for n, lp in shipped_loops()]
    syn = []
    for label, opts in size.synthesis_cases:
        r = synthesize(alpha=2.0, **opts)
        syn.append({"case": label, "intercepts": r.certificate.intercepts(),
                    "alpha_region": r.alpha_region,
                    "solve_time_s": r.synthesis_certificate.solve_time_s,
                    "max_real_pole": float(np.max(r.loop.poles.real)), "K": r.K.tolist(),
                    "result": r})
    studies.append(design_study("sat-lmi (alpha 2, box)", syn[0]["result"].loop,
                                objective="box", alpha=2.0, **kw))
    studies.append(design_study("sat-lmi relaxed (lin. 2, region 0.5)", syn[3]["result"].loop,
                                objective="box", alpha=0.5, sector=False, **kw))
    c = controllers.ladrc()
    aw = synthesize_anti_windup(c.params(), objective="box")
    studies.append(design_study("ladrc-depth (box)", aw.loop_without, objective="box",
                                sector=False, **kw))
    studies.append(design_study("ladrc-depth-aw (box)", aw.loop, objective="box",
                                sector=False, **kw))
    x0 = np.zeros((len(AW_DEPTH_OFFSETS), len(bm.cl_states)))
    x0[:, 0] = AW_DEPTH_OFFSETS
    rec = {}
    for name, p in (("ladrc-depth", c.params()), ("ladrc-depth-aw", aw.params(c.params()))):
        res = bm.run(p, x0, t_final=10.0, settling=False)
        ok = (~res.diverged) & (np.abs(res.x_final[:, 0]) < 1e-3)
        rec[name] = [bool(v) for v in ok]
    trade = tradeoff(alphas=size.tradeoff_alphas, objective="box")
    hull = []
    for label, a_reg in size.hull_cases:
        h = synthesize_hull(alpha=2.0, alpha_region=a_reg)
        ck = check(h.certificate, h.result.loop, model=bm, n_inside=size.n_samples,
                   n_boundary=size.n_samples).require(f"the hull certificate "
                                                                    f"({label})")
        hull.append({"case": label, "result": h, "check": ck})
    strict_loop = syn[0]["result"].loop
    sos_rows = []
    for a, its in size.sos_cases:
        lp = strict_loop if a == 2.0 else synthesize(alpha=a, objective="box").loop
        q = certify_sos(lp, alpha=a, iterations=its)
        sos_rows.append({"alpha": a, "certificate": q, "check": check(q, lp, model=bm, n_inside=size.n_samples,
                                                    n_boundary=size.n_samples).require(
            f"the quartic certificate (strict, alpha {a:g})")})
    sos = {"rows": sos_rows,
           "contraction": contraction_test(strict_loop, alpha=2.0, etas=size.contraction_etas,
                                           model=bm)}
    return SaturationStudy(studies, syn, trade,
                           {"result": aw, "recovery": rec, "depth_offsets_m": AW_DEPTH_OFFSETS},
                           time.perf_counter() - t0, hull, sos)


__all__ += ["saturation_study", "SaturationStudy", "SaturationSize", "TARGETS", "PROTOTYPE", "AW_DEPTH_OFFSETS"]
