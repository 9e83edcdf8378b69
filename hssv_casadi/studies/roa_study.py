"""The circle-criterion / ROA study (paper Section 3.3, Figures 6-7): every Lur'e form, sector,
circle criterion and Riccati estimate, and their check by simulation, as one result object
(:class:`RoaStudy`). :mod:`hssv_casadi.report.roa_section` renders it.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from ..analysis.lure import riccati_roa as roa_mod
from ..analysis.lure.circle import (CircleResult, SectorResult, circle_criterion, largest_interval,
                                    nyquist, sector)
from ..analysis.linear.linearize import plant_jacobians
from ..analysis.lure.lure import INJECTIONS, LureSystem, lure_system
from ..control.controllers import pole_placement_gain
from ..base.errors import ParameterError
from ..base.paper import PAPER_ROA
from ..model.params import Actuators, Params, Vehicle, check_positive
from ..runtime.batch import load_batch
from .roa_checks import CONVERGED_TOL, simulate_starts



LINEAR_PARTS = {"4-state": False, "6-state": True}
#: The "wide" estimate uses y_max = WIDE_FRACTION * y_crit: it leans on the sector with planing
#: (beta close to beta_max), unlike the volume-optimal one, which sits at the planing onset.
WIDE_FRACTION = 0.95
#: Actuator mode that *is* each linear part's theory (no servo limits).
THEORY_MODE = {"4-state": "no_lag", "6-state": "ideal"}
GRID_PAIRS = (("z", "w"), ("w", "theta"))
#: The grids reach GRID_SPAN times the estimate's slice half-widths either side of x_eq.
GRID_SPAN = 5.0
PROJECTION_PAIRS = (("z", "w"), ("w", "q"), ("w", "theta"), ("z", "theta"), ("q", "theta"),
                    ("z", "q"))


@dataclass
class Case:
    """One (linear part, injection) pair."""

    linear_part: str
    injection: str
    lure: LureSystem
    sector_global: SectorResult
    sector_paper: SectorResult
    circle: CircleResult
    circle_paper: CircleResult
    y_crit: float
    estimate: object = None            # RoaEstimate or None (volume-optimal or given y_max)
    estimate_error: str | None = None
    wide: object = None                # RoaEstimate at y_max = WIDE_FRACTION y_crit
    wide_error: str | None = None
    paper_setting_error: str | None = None


@dataclass
class RoaStudy:
    """Everything :func:`study` computed."""

    K: np.ndarray
    vehicle: Vehicle
    cases: dict = field(default_factory=dict)       # (linear part, injection) -> Case
    checks: dict = field(default_factory=dict)  # (part, injection, tag, mode, where) -> SimCheck
    grids: dict = field(default_factory=dict)       # (linear part, (i, j)) -> SimCheck
    paper: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    settings: dict = field(default_factory=dict)


def paper_comparison(vehicle: Vehicle) -> dict:
    """The paper's printed ROA numbers on this model: P, c3, its K's poles, the residual.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle the paper's K is linearised with.

    Returns
    -------
    dict
        c3 recomputed from the paper's P on ``|w| <= y_max`` (3.5 m/s), P's eigenvalues, the
        poles of A + B K_paper [1/s] (real and imaginary parts) and the Riccati residual of
        the paper's P with its K.
    """
    P = np.array(PAPER_ROA["P"])
    sub = P[1:, 1:]
    c = np.array([1.0, 0.0, 0.0])
    c3_own = PAPER_ROA["y_max"] ** 2 / float(c @ np.linalg.solve(sub, c))
    A, B = plant_jacobians(Params(vehicle=vehicle))
    Kp = np.array(PAPER_ROA["K"])
    Acl = A + B @ Kp
    C = np.zeros(4)
    C[1] = 1.0
    res = roa_mod.riccati_residual(P, Acl, B[:, 0], C, PAPER_ROA["beta_interval"], PAPER_ROA["eps"])
    poles = np.linalg.eigvals(Acl)
    return {"c3_from_P_on_abs_w_3_5": c3_own, "P_eigenvalues": np.linalg.eigvalsh(P),
            "paper_K_poles": {"real": poles.real, "imag": poles.imag},
            "riccati_residual_paper_P_paper_K": res}


#: The report's simulated starts inside and on each estimate, and its slices' grid points.
ROA_CHECK_SAMPLES = 100
ROA_GRID = 17


def study(model=None, K=None, vehicle: Vehicle | None = None, *, y_max: float | None = None,
          n_inside: int = ROA_CHECK_SAMPLES, n_boundary: int = ROA_CHECK_SAMPLES,
          grid_n: int = ROA_GRID, seed: int = 20221115,
          t_final: float = 4.0, simulate: bool = True,
          progress: bool | None = None, actuators: Actuators | None = None) -> RoaStudy:
    """The whole ROA study: Lur'e forms, sectors, circle criterion, Riccati estimates, checks.

    Both injections, 4- and 6-state linear parts; the estimates are checked by simulation
    when ``simulate``.

    Parameters
    ----------
    model : BatchModel or CompiledModel, optional
        Used only if ``simulate``; default the built library.
    K : array_like, optional
        (2, 4) gain; default :func:`hssv_casadi.control.controllers.pole_placement_gain`.
    vehicle : Vehicle, optional
        The vehicle; default ``Vehicle()``.
    y_max : float, optional
        Interval of y for the estimates [m/s]; None: the volume-optimal one of the transom
        injection (:func:`hssv_casadi.analysis.lure.riccati_roa.best_estimate`), used for
        both injections.
    n_inside, n_boundary : int, optional
        Seeded samples inside / on the boundary of each estimate (>= 0).
    grid_n : int, optional
        Grid points per axis in each plane of :data:`GRID_PAIRS` (0: no grid, else >= 2).
    seed : int, optional
        The seed of the samples.
    t_final : float, optional
        Horizon of each simulated start [s].
    simulate : bool, optional
        Check the estimates by simulation.
    progress : bool, optional
        A bar on stderr (default: when stderr is a terminal).
    actuators : Actuators, optional
        The servos (bandwidth, angle and rate limits; default ``Actuators()``, 300 rad/s,
        20 deg, 600 deg/s): the 6-state linear part's lag and the limited checks' limits.

    Returns
    -------
    RoaStudy
        The cases, checks, grids, the paper's comparison, timings and settings.

    Raises
    ------
    ParameterError
        Bad counts, ``y_max``, ``t_final`` or vehicle, or a 2x6 gain.
    """
    if y_max is not None:
        check_positive("y_max", y_max)
    for name, v in (("n_inside", n_inside), ("n_boundary", n_boundary), ("grid_n", grid_n)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise ParameterError(name, v, "an integer >= 0")
    if grid_n == 1:
        raise ParameterError("grid_n", grid_n, "0 (no grid) or an integer >= 2")
    check_positive("t_final", t_final)
    if vehicle is not None and not isinstance(vehicle, Vehicle):
        raise ParameterError("vehicle", vehicle, "a hssv_casadi.Vehicle or None")
    if actuators is not None and not isinstance(actuators, Actuators):
        raise ParameterError("actuators", actuators, "a hssv_casadi.Actuators or None")
    vehicle = vehicle or Vehicle()
    # the servos' bandwidth and limits: the 6-state linear part's lag, the limited checks'
    params = Params(vehicle=vehicle, K=pole_placement_gain(vehicle) if K is None else K,
                    actuators=actuators or Actuators())
    if np.any(params.gain[:, 4:] != 0.0):
        raise ParameterError("K", "a 2x6 gain with actuator-angle columns",
                             "a 2x4 gain for the study (both linear parts); use "
                             "analysis.lure.lure_system(servos=True) directly for a 2x6 one")
    K = params.gain[:, :4]
    st = RoaStudy(K=K, vehicle=vehicle, settings={
        "y_max_requested": y_max, "n_inside": n_inside, "n_boundary": n_boundary,
        "grid_n": grid_n, "seed": seed, "t_final_s": t_final, "dt_s": 1e-4,
        "converged_tol": dict(CONVERGED_TOL),
        "servos": {"omega_rad_s": params.actuators.omega,
                   "delta_max_deg": math.degrees(params.actuators.delta_max),
                   "rate_max_deg_s": math.degrees(params.actuators.rate_max)}})
    rng = np.random.default_rng(seed)
    t0 = time.perf_counter()
    shown = sys.stderr.isatty() if progress is None else bool(progress)
    bar = tqdm(total=len(LINEAR_PARTS) * (2 + simulate), desc="roa: analysis", unit="step",
               disable=not shown, file=sys.stderr)
    for lp, servos in LINEAR_PARTS.items():
        y_used = y_max
        for inj in ("transom", "delta_c"):
            lure = lure_system(params, injection=inj, servos=servos)
            sg = sector(lure)
            sp = sector(lure, PAPER_ROA["y_max"])
            ny = nyquist(lure)
            cc = circle_criterion(lure, sg.beta, ny)
            cp = circle_criterion(lure, sp.beta, ny)
            yc = largest_interval(lure, cc.beta_max) if cc.hurwitz else 0.0
            case = Case(lp, inj, lure, sg, sp, cc, cp, yc)
            try:
                roa_mod.roa_estimate(lure, PAPER_ROA["y_max"], eps=PAPER_ROA["eps"])
            except roa_mod.NoStabilisingSolution as exc:
                case.paper_setting_error = exc.reason
            try:
                if y_used is None:
                    case.estimate = roa_mod.best_estimate(lure, n_y=12)
                    y_used = case.estimate.y_max
                else:
                    case.estimate = roa_mod.roa_estimate(lure, y_used)
            except roa_mod.NoStabilisingSolution as exc:
                case.estimate_error = exc.reason
            if cc.hurwitz and 0.0 < yc < math.inf:
                try:
                    case.wide = roa_mod.roa_estimate(lure, WIDE_FRACTION * yc)
                except roa_mod.NoStabilisingSolution as exc:
                    case.wide_error = exc.reason
            elif not cc.hurwitz:
                case.wide_error = "the linear part is not Hurwitz"
            elif math.isinf(yc):
                case.wide_error = ("not needed: the criterion holds globally (y_crit infinite); "
                                   "the optimal estimate's y_max is then the search bound")
            st.cases[(lp, inj)] = case
            bar.update()
    bar.set_description("roa: simulation checks")
    st.seconds["analysis"] = time.perf_counter() - t0
    st.paper = paper_comparison(vehicle)
    if simulate:
        if model is None:

            model = load_batch()
        t1 = time.perf_counter()
        for lp in LINEAR_PARTS:
            for inj in INJECTIONS:
                case = st.cases[(lp, inj)]
                for tag, est in (("optimal", case.estimate), ("wide", case.wide)):
                    if est is None:
                        continue
                    starts = {"inside": est.sample(n_inside, rng),
                              "boundary": est.sample(n_boundary, rng, boundary=True)}
                    modes = (THEORY_MODE[lp], "limited") \
                        if (inj, tag) == ("transom", "optimal") else (THEORY_MODE[lp],)
                    if "limited" in modes:
                        # the servo limits bite far inside: the same starts shrunk 100x
                        starts["inside x0.01"] = est.x_eq + 0.01 * (starts["inside"] - est.x_eq)
                    for mode in modes:
                        for where, x0s in starts.items():
                            if where == "inside x0.01" and mode != "limited":
                                continue
                            st.checks[(lp, inj, tag, mode, where)] = simulate_starts(
                                case.lure, x0s, model, mode=mode, t_final=t_final)
            case = st.cases[(lp, "transom")]
            if case.estimate is not None and grid_n > 0:
                names = case.lure.state_names
                for a, b in GRID_PAIRS:
                    _, _, x0s = roa_mod.grid_starts(case.estimate, names.index(a),
                                                    names.index(b), n=grid_n, span=GRID_SPAN)
                    st.grids[(lp, (a, b))] = simulate_starts(
                        case.lure, x0s, model, mode=THEORY_MODE[lp], t_final=t_final)
            bar.update()
        st.seconds["simulation"] = time.perf_counter() - t1
    bar.close()
    return st
