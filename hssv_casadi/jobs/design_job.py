"""``hssv design``'s work: a state-feedback gain by (robust) pole placement at an operating
point, compared with the baselines, optionally its robustness study and the operating-point
sweep."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..analysis.linear.linearize import plant_jacobians
from ..analysis.design.placement import robust_place
from ..analysis.design.robustness import operating_point_sweep, perturbation_study
from ..analysis.saturation.saturation_hull import synthesize_hull
from ..analysis.saturation.saturation_sos import certify_sos
from ..analysis.saturation.saturation_synthesis import synthesize, tradeoff
from ..analysis.linear.trim import trim
from ..base import validation
from ..base.errors import ParameterError
from ..base.files import atomic_write_json
from ..control.gain_files import servo_limits
from ..runtime.checks import check_budget
from ..model.params import Actuators, Params, Vehicle
from ..runtime.batch import load_batch
from ..studies import saturation_checks as sc


#: Most random starts of the robust search (about 15 ms each here: 10,000 is 2.5 minutes).
MAX_STARTS = 10_000
#: Most samples of the robustness study (about 0.5 ms each: 10^6 is 8 minutes) ...
MAX_ROBUSTNESS_SAMPLES = 1_000_000
#: ... and what one sample keeps until the study ends (its Vehicle, the perturbed A and B,
#: the closed-loop matrices, eigenvalues and the matched poles of each gain; an upper
#: estimate) against the memory budget ($HSSV_MEMORY_BUDGET).
ROBUSTNESS_SAMPLE_BYTES = 4096


def check_design_work(starts, samples=None) -> None:
    """Refuse, before any work, more random starts or robustness samples (None: no study)
    than the bounds above (counts of hours, or an allocation beyond the memory budget)."""
    validation.integer("--starts", starts, lo=1, hi=MAX_STARTS)
    if samples is None:
        return
    n = validation.integer("--samples", samples, lo=1, hi=MAX_ROBUSTNESS_SAMPLES)
    check_budget("--samples", samples, n, ROBUSTNESS_SAMPLE_BYTES, "a robustness study",
                 "fewer samples")


def design_gain(v: Vehicle, poles, *, method: str = "robust", starts: int = 8, seed: int = 0,
                robustness: bool = False, rel: float = 0.1, samples: int = 1000,
                sweep: bool = False, out_path: str | Path | None = None) -> dict:
    """The design at ``v`` as a JSON-ready dict (``K`` is ``method``'s gain; every method is
    computed and compared), with ``robustness`` a +-``rel`` parameter study of ``samples``
    samples and with ``sweep`` the designs over the operating-point grid; with ``out_path`` the
    dict written there as JSON (for ``hssv simulate --gain-file``). ``starts`` and
    ``samples`` are bounded (:func:`check_design_work`)."""
    check_design_work(starts, samples if robustness else None)
    params = Params(vehicle=v)
    A, B = plant_jacobians(params)
    res = robust_place(A, B, poles, n_random_starts=starts, seed=seed,
                       strict=False)
    out = res.as_dict()
    out["robust_K"] = out["K"]
    if method != "robust":
        b = res.baseline(f"scipy {method}")
        if b.K is None:
            raise ParameterError("--method", method, f"a method that accepts this "
                                 f"problem (scipy: {b.note})")
        out["K"] = np.asarray(b.K).tolist()
    out["method"] = method
    out["K_rows"] = ["delta_c", "delta_f"]
    out["K_columns"] = ["z", "w", "q", "theta"]
    out["sign_convention"] = "delta_cmd = +K x; A + B K has the poles"
    out["vehicle"] = {"V": v.V, "sigma": v.sigma, "convention": v.convention}
    out["trim"] = trim(params).as_dict()
    if robustness:
        gains = {"robust": np.asarray(out["robust_K"])}
        yt = res.baseline("scipy YT")
        if yt.K is not None:
            gains["YT"] = np.asarray(yt.K)
        study = perturbation_study(gains, base_params=params, rel=rel,
                                   n_samples=samples, seed=seed)
        out["robustness"] = {k: s.summary() for k, s in study.items()}
    if sweep:
        sw = operating_point_sweep(poles=poles, convention=v.convention,
                                   seed=seed)
        out["sweep"] = {"rows": sw.rows(), "failures": [list(f) for f in sw.failures]}
    if out_path:
        atomic_write_json(out_path, out)
    return out


CERTIFICATES = ("ellipsoid", "hull", "sos")


def saturation_design(veh: Vehicle, *, decay: float = 2.0, region_decay: float | None = None,
                      objective: str = "box", planing: str = "slab", y_max: float | None = None,
                      check_samples: int = 100, with_tradeoff: bool = False,
                      out_path: str | Path | None = None,
                      certificate: str = "ellipsoid", actuators=None) -> dict:
    """The state feedback on [x; delta] maximising the certified region with the servo
    limits (docs/saturation.md), its certificate and, with ``check_samples`` > 0, the counts
    of its check by simulation (JSON-ready); ``with_tradeoff`` adds the region against alpha.
    With ``out_path`` the dict is written there as JSON. ``actuators``: the servos whose limits
    the design certifies (default ``Actuators()``: 20 deg, 600 deg/s, 300 rad/s), recorded as
    ``limits``. Errors name the CLI's options."""
    if check_samples < 0:
        raise ParameterError("--check-samples", check_samples, "an integer >= 0")
    if not decay > 0:
        raise ParameterError("--decay", decay, "a decay rate > 0 [1/s]")
    if region_decay is not None and not 0 <= region_decay <= decay:
        raise ParameterError("--region-decay", region_decay,
                             f"a decay rate in [0, --decay = {decay:g}] [1/s]")
    if certificate not in CERTIFICATES:
        raise ParameterError("--certificate", certificate, f"one of {CERTIFICATES}")
    if certificate in ("hull", "sos") and (objective != "box" or planing != "slab"
                                           or y_max is not None):
        raise ParameterError("--certificate", certificate, "with the defaults --objective box "
                             f"--planing slab (the {certificate} certificate is stretched "
                             "along z, w, theta and kept below the planing onset)")
    if actuators is not None and not isinstance(actuators, Actuators):
        raise ParameterError("actuators", actuators, "a hssv_casadi.Actuators or None")
    base = Params(vehicle=veh, actuators=actuators if actuators is not None else Actuators())
    if certificate == "hull":
        h = synthesize_hull(base, alpha=decay, alpha_region=region_decay)
        r, cert = h.result, h.certificate
        design = {"decay_floor": h.alpha, "region_decay": h.alpha_region,
                  "objective": "hull (z, w, theta)", "planing": "slab", "candidates": h.tried,
                  "linear_decay": h.linear}
        syn_cert = r.certificate
    elif certificate == "sos":
        r = synthesize(base, alpha=decay, alpha_region=region_decay, objective="box")
        cert = certify_sos(r.loop, alpha=r.alpha_region)
        design = {"decay_floor": r.alpha, "region_decay": r.alpha_region,
                  "objective": "sos quartic (z, w, theta) for the box synthesis",
                  "planing": "slab"}
        syn_cert = r.certificate
    else:
        kw = dict(objective=objective, planing=planing, y_max=y_max)
        r = synthesize(base, alpha=decay, alpha_region=region_decay, **kw)
        cert, syn_cert = r.certificate, r.synthesis_certificate
        design = {"decay_floor": r.alpha, "region_decay": r.alpha_region,
                  "objective": r.objective, "planing": r.planing}
    out = r.law()
    out["vehicle"] = {"V": veh.V, "sigma": veh.sigma, "convention": veh.convention}
    out["limits"] = servo_limits(base.actuators)
    out["design"] = {**design, "pole_radius": r.pole_radius,
                     "linear_poles": [[complex(p).real, complex(p).imag] for p in r.loop.poles]}
    out["certificate"] = cert.as_dict()
    out["synthesis_certificate"] = syn_cert.as_dict()
    out["targets"] = {"z_m": 3.0, "w_m_s": 1.5, "theta_deg": 5.0,
                      "prototype": {"z_m": 2.1, "w_m_s": 1.18, "theta_deg": 3.3}}
    if check_samples > 0:
        ck = sc.check(cert, r.loop, n_inside=check_samples, n_boundary=check_samples,
                      model=load_batch())
        out["simulation_check"] = ck.counts()
    if with_tradeoff:
        out["tradeoff"] = tradeoff(base, **kw) if certificate == "ellipsoid" else \
            tradeoff(base, objective="box")
    if out_path:
        atomic_write_json(out_path, out)
    return out
