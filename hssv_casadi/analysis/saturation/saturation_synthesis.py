"""Synthesis of a state feedback on [x; delta] that maximises the certified region with both
servo limits, subject to a decay-rate floor (docs/saturation.md §3).

The LMI of :mod:`hssv_casadi.analysis.saturation.saturation_lmi` with the command law as a variable: the loop
without feedback (plant + servos, A0) and v = K dx enter as A W = A0 W + B_cmd Y_K with
Y_K = K W, W Kv^T = Y_K^T: still linear in (W, Y_K, S1, S2, Y1, Y2, s3). K = Y_K W^-1. The
synthesised loop is then certified again by the analysis LMI on its own exact Jacobian (the
certificate reported), and both are checked in numpy.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ...base import vectors as layout
from ...base.errors import LmiInfeasible, LmiSolverFailure, ParameterError
from ...model.params import Ladrc, Params
from . import saturation_lmi as sat

#: Bound on the moduli of the synthesised loop's linear poles [rad/s] (a disk LMI): keeps the
#: gain physical and the loop well inside the RK4 step's stability (dt = 1e-4 s).
DEFAULT_POLE_RADIUS = 1500.0


@dataclass(frozen=True)
class SynthesisResult:
    """A synthesised law ``delta_cmd = delta_ff + K ([x; delta] - x_ref)`` and its certificate.

    Attributes
    ----------
    K : (2, 6) gain over [z, w, q, theta, delta_c, delta_f]
    delta_ff, x_ref : trim deflections, trim state (the law's feed-forward and set point)
    synthesis_certificate : the synthesis LMI's own ellipsoid (numpy-checked)
    certificate : the analysis LMI's certificate of the synthesised loop (same objective)
    loop : the synthesised SaturatedLoop
    alpha, objective, planing, pole_radius : the problem
    """

    K: np.ndarray
    delta_ff: np.ndarray
    x_ref: np.ndarray
    synthesis_certificate: sat.SaturationCertificate
    certificate: sat.SaturationCertificate
    loop: sat.SaturatedLoop
    alpha: float
    objective: str
    planing: str
    pole_radius: float | None
    alpha_region: float = math.nan

    def params(self, base: Params | None = None) -> Params:
        """``base`` with this law (limited servos as in ``base``; LADRC off)."""
        base = base or Params()
        return dataclasses.replace(base, K=self.K, ladrc=Ladrc(), delta_ff=tuple(self.delta_ff),
                                   x_ref=tuple(self.x_ref))

    def law(self) -> dict:
        """The law as a JSON-ready dict (K, delta_ff, x_ref [SI, rad], the sign convention)."""
        return {"K": self.K.tolist(), "K_rows": list(layout.INPUTS),
                "K_columns": list(layout.FEEDBACK_STATES), "delta_ff": self.delta_ff.tolist(),
                "x_ref": self.x_ref.tolist(),
                "sign_convention": "delta_cmd = delta_ff + K ([x; delta] - x_ref)"}


def synthesize(base: Params | None = None, *, alpha: float = 2.0, objective: str = "box",
               directions=None, planing: str = "slab", y_max: float | None = None,
               pole_radius: float | None = DEFAULT_POLE_RADIUS,
               alpha_region: float | None = None,
               solver: str | None = None) -> SynthesisResult:
    """Maximise the certified region (objective as :func:`saturation.certify`) over K with
    V' <= -2 alpha V on it.

    ``alpha_region`` (default: alpha, the strict reading): a smaller decay rate required on
    the whole ellipsoid while the linear part (no limit active) keeps V' <= -2 alpha V with
    the same P (the relaxed reading, docs/saturation.md §3).

    Raises LmiInfeasible (no K for that decay rate and region), LmiSolverFailure.
    """
    base = base or Params()
    if not isinstance(base, Params):
        raise ParameterError("base", base, "a hssv_casadi.Params")
    alpha = float(alpha)
    if not (math.isfinite(alpha) and alpha > 0):
        raise ParameterError("alpha", alpha, "a decay rate > 0 [1/s]")
    if objective not in sat.OBJECTIVES:
        raise ParameterError("objective", objective, f"one of {sat.OBJECTIVES}")
    if pole_radius is not None and not (math.isfinite(float(pole_radius))
                                        and float(pole_radius) > alpha):
        raise ParameterError("pole_radius", pole_radius, f"a number > alpha = {alpha:g} or None")
    open_loop = dataclasses.replace(base, K=np.zeros((2, 6)), ladrc=Ladrc())
    loop0 = sat.saturated_loop(open_loop, name="open loop (synthesis)")
    beta, ym = sat.planing_sector(loop0, planing, y_max)
    a_reg = alpha if alpha_region is None else float(alpha_region)
    if not (math.isfinite(a_reg) and 0 <= a_reg <= alpha):
        raise ParameterError("alpha_region", alpha_region, f"a decay rate in [0, {alpha:g}]")
    prob, extract, dirs = sat.lmi_problem(loop0, alpha=a_reg, beta=beta, y_max=ym,
                                          objective=objective, directions=directions,
                                          synthesis=True, pole_radius=pole_radius,
                                          alpha_linear=alpha)
    s, status, dt = sat.solve_problem(prob, solver)
    if status.startswith("infeasible"):
        raise LmiInfeasible(f"no state feedback certifies a region with decay rate alpha = "
                            f"{alpha:g} 1/s (planing {planing}, |w - w_eq| <= {ym:.4g} m/s"
                            + (f", poles within {pole_radius:g} rad/s" if pole_radius else "")
                            + f"): the synthesis LMI is infeasible ({s}: {status})")
    P, Kv, G1, G2, T1, T2, tau, eta = extract()
    A = loop0.A + loop0.B_cmd @ Kv
    res = sat.check_certificate(loop0, P, Kv, G1, G2, T1, T2, tau, beta, ym, a_reg, A)
    lin = np.linalg.eigvalsh(A.T @ P + P @ A + 2 * alpha * P)
    res["linear_decay_max_eig"] = float(lin.max() / np.abs(lin).max())
    if a_reg < alpha and not lin.max() < 0:
        raise sat.LmiSolverFailure(f"the linear decay LMI (alpha = {alpha:g}) fails in numpy "
                                   f"(max eigenvalue {lin.max():.3g})")
    syn_cert = sat.SaturationCertificate(
        state_names=loop0.state_names, x_eq=np.array(loop0.x_eq), P=P / res["level"], G1=G1,
        G2=G2, T1=T1, T2=T2, tau=tau, beta=beta, y_max=ym, alpha=a_reg, planing=planing,
        objective=objective, level=res["level"], residuals=res, status=status, solver=s,
        solve_time_s=dt, Kv=Kv, objective_value=float(prob.value) if eta is None else eta,
        directions=dict(dirs))
    K = np.asarray(Kv, float)
    x_ref = np.array(loop0.params.x_ref)
    delta_ff = np.array(loop0.params.delta_ff)
    p_syn = dataclasses.replace(base, K=K, ladrc=Ladrc())
    loop = sat.saturated_loop(p_syn, name=f"synthesised (alpha {alpha:g})")
    try:
        cert = sat.certify(loop, planing=planing, y_max=ym if planing == "sector" else None,
                           objective=objective, directions=directions, alpha=a_reg,
                           solver=solver)
    except (LmiInfeasible, LmiSolverFailure):
        # the synthesis certificate stands on its own (checked in numpy on this K)
        cert = syn_cert
    if _better(syn_cert, cert):
        cert = syn_cert
    return SynthesisResult(K=K, delta_ff=delta_ff, x_ref=x_ref, synthesis_certificate=syn_cert,
                           certificate=cert, loop=loop, alpha=alpha, objective=objective,
                           planing=planing, pole_radius=pole_radius, alpha_region=a_reg)


def _better(a: sat.SaturationCertificate, b: sat.SaturationCertificate) -> bool:
    """a's ellipsoid is larger than b's by the objective both were solved for."""
    if a.objective == "logdet":
        return np.linalg.slogdet(a.P)[1] < np.linalg.slogdet(b.P)[1]
    return a.objective_value > b.objective_value


def tradeoff(base: Params | None = None, alphas=(0.5, 1.0, 2.0, 3.0, 4.0, 6.0), **kw) -> list:
    """The certified region against the decay-rate floor: one synthesis per alpha; rows
    {alpha, intercepts (or the error that made it infeasible), objective value}."""
    rows = []
    for a in alphas:
        try:
            r = synthesize(base, alpha=float(a), **kw)
        except (LmiInfeasible, LmiSolverFailure) as exc:
            rows.append({"alpha": float(a), "error": str(exc)})
            continue
        rows.append({"alpha": float(a), "intercepts": r.certificate.intercepts(),
                     "intercepts_display": sat.display_intercepts(r.certificate.intercepts()),
                     "objective_value": r.certificate.objective_value,
                     "solve_time_s": r.synthesis_certificate.solve_time_s,
                     "K": r.K.tolist()})
    return rows


__all__ = ["SynthesisResult", "synthesize", "tradeoff", "DEFAULT_POLE_RADIUS"]


# --------------------------------------------------------------------------------------------
# Static anti-windup of the LADRC's LESO (docs/saturation.md §6)

#: Bound on the anti-windup gains, as a multiple of the LESO's |b| (docs/saturation.md §6).
AW_BOUND_FACTOR = 1.0


@dataclass(frozen=True)
class AntiWindupResult:
    """A static anti-windup ``z_hat' += aw [phi_angle; phi_rate]`` (rows: the LESO's input row
    and disturbance estimate, :data:`hssv_casadi.base.vectors.AW_ROWS`) and the certified regions of
    the loop without and with it (same objective, same decay rate)."""

    aw: np.ndarray
    without: sat.SaturationCertificate
    with_aw: sat.SaturationCertificate
    synthesis_certificate: sat.SaturationCertificate
    loop: sat.SaturatedLoop          # the loop with the anti-windup
    loop_without: sat.SaturatedLoop

    def params(self, base: Params) -> Params:
        """``base`` with this anti-windup gain set (``Params.anti_windup``).

        Parameters
        ----------
        base : Params
            The loop's parameters (its LADRC, servos, K are kept).

        Returns
        -------
        Params
            A copy of ``base`` with ``anti_windup = aw``.
        """
        return dataclasses.replace(base, anti_windup=tuple(map(tuple, self.aw)))


def synthesize_anti_windup(params: Params, *, objective: str = "box", directions=None,
                           alpha: float = 0.0, solver: str | None = None,
                           aw_bound_factor: float | None = AW_BOUND_FACTOR
                           ) -> AntiWindupResult:
    """The static anti-windup maximising the certified region of the LADRC loop ``params``
    (its K and LESO fixed): the analysis LMI with B1 -> B1 + R E1, B2 -> B2 + R E2 and
    Z_i = E_i S_i as variables (linear; Gomes da Silva & Tarbouriech 2005).
    ``aw_bound_factor``: every |E_ij| <= factor x |b| (b the LESO's input gain), linear as
    |Z_ij| <= bound s_j; None: unbounded (docs/saturation.md §6: the unbounded optimum puts
    gains of 1e4 into the LESO and makes the loop diverge from offsets just beyond the
    certificate)."""
    if not isinstance(params, Params) or not params.ladrc.enabled:
        raise ParameterError("params", params, "a Params with an enabled LADRC")
    base = dataclasses.replace(params, anti_windup=((0.0,) * 4, (0.0,) * 4))
    if aw_bound_factor is not None and not (math.isfinite(float(aw_bound_factor))
                                            and float(aw_bound_factor) > 0):
        raise ParameterError("aw_bound_factor", aw_bound_factor, "a number > 0 or None")
    aw_bound = None if aw_bound_factor is None else float(aw_bound_factor) * abs(params.ladrc.b)
    loop0 = sat.saturated_loop(base, name="LADRC without anti-windup")
    without = sat.certify(loop0, objective=objective, directions=directions, alpha=alpha,
                          solver=solver)
    beta, ym = sat.planing_sector(loop0, "slab", None)
    margin, err = sat.LMI_MARGIN, None
    for _ in range(sat.MARGIN_RETRIES):     # inaccurate solutions: more strictness, again
        prob, extract, dirs = sat.lmi_problem(loop0, alpha=alpha, beta=beta, y_max=ym,
                                              objective=objective, directions=directions,
                                              anti_windup=True, margin=margin,
                                              aw_bound=aw_bound)
        s, status, dt = sat.solve_problem(prob, solver)
        if status.startswith("infeasible"):
            raise LmiInfeasible(f"the anti-windup LMI is infeasible ({s}: {status})")
        try:
            P, Kv, G1, G2, T1, T2, tau, eta = extract()
            aw = np.asarray(extract.aw, float)
            loop_aw = dataclasses.replace(
                loop0, aw=aw, name="LADRC with anti-windup",
                params=dataclasses.replace(loop0.params, anti_windup=tuple(map(tuple, aw))))
            res = sat.check_certificate(loop_aw, P, Kv, G1, G2, T1, T2, tau, beta, ym, alpha)
            break
        except LmiSolverFailure as exc:
            err = exc
            margin *= 100.0
    else:
        raise err
    syn_cert = sat.SaturationCertificate(
        state_names=loop0.state_names, x_eq=np.array(loop0.x_eq), P=P / res["level"], G1=G1,
        G2=G2, T1=T1, T2=T2, tau=tau, beta=beta, y_max=ym, alpha=alpha, planing="slab",
        objective=objective, level=res["level"], residuals=res, status=status, solver=s,
        solve_time_s=dt, Kv=Kv, objective_value=float(prob.value) if eta is None else eta,
        directions=dict(dirs))
    # the loop with the anti-windup, rebuilt from its Params (exact Jacobians), certified again
    loop_built = sat.saturated_loop(loop_aw.params.__class__(
        **{f.name: getattr(params, f.name) for f in dataclasses.fields(params)
           if f.name not in ("anti_windup", "delta_ff", "x_ref")},
        anti_windup=tuple(map(tuple, aw))), name="LADRC with anti-windup")
    try:
        with_aw = sat.certify(loop_built, objective=objective, directions=directions,
                              alpha=alpha, solver=solver)
        if _better(syn_cert, with_aw):
            with_aw = syn_cert
    except (LmiInfeasible, LmiSolverFailure):
        with_aw = syn_cert
    return AntiWindupResult(aw=aw, without=without, with_aw=with_aw,
                            synthesis_certificate=syn_cert, loop=loop_built,
                            loop_without=loop0)


__all__ += ["AntiWindupResult", "synthesize_anti_windup"]
