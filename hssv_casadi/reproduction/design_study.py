"""The robust-design study of the main report: the robust pole assignment of the paper's poles
beside its baselines and the paper's printed K, the +-10 % parameter study, the operating-point
sweep and the first scenario with the robust and the YT gain, as one result object
(:class:`DesignStudy`); :mod:`hssv_casadi.report.design_section` renders it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..scenarios import paper_runs as scenarios
from ..analysis.linear.conditioning import conditioning
from ..analysis.linear.linearize import plant_jacobians
from ..analysis.design.placement import gain_eigenvalues, robust_place
from ..analysis.design.robustness import operating_point_sweep, perturbation_study
from ..base.errors import LibraryError
from ..base.paper import PAPER_K, PAPER_POLES
from ..model.params import Actuators, Params, Vehicle
from ..runtime import load_compiled

ROBUSTNESS_SAMPLES = 2000
ROBUSTNESS_SEED = 0
ROBUSTNESS_REL = 0.1


@dataclass(frozen=True)
class DesignStudy:
    """Everything the design section shows."""

    res: object              # PlacementResult of the robust design
    yt: object               # its baselines (scipy YT, KNV0, python-control place)
    knv: object
    cp: object
    K_paper: np.ndarray
    paper: dict              # per convention: eigenvalues, kappa_F, max_real of the paper's K
    study: dict              # label -> RobustnessResult
    sweep: object            # OperatingPointSweep
    scenarios: dict          # "<gain>_<mode>" -> summary of the first scenario
    scenarios_note: str      # why the scenarios were skipped, if they were
    n_samples: int           # of the parameter study


def _scenario_peaks(gains: dict, model) -> dict:
    out = {}
    for label, K in gains.items():
        for mode in ("ideal", "limited"):
            sc = scenarios.Scenario(name=f"{label}_{mode}",
                                    params=Params(K=K, actuators=Actuators(mode=mode)))
            out[f"{label}_{mode}"] = scenarios.run(sc, model).summary
    return out


def design_study(model=None, *, n_samples: int = ROBUSTNESS_SAMPLES) -> DesignStudy:
    """Compute the design section's numbers. ``model``: a CompiledModel for the scenario
    runs (loaded if None; the scenarios are skipped, and said so, if the library is
    missing)."""
    A, B = plant_jacobians(Params())
    res = robust_place(A, B, PAPER_POLES)
    yt, knv, cp = (res.baseline(m) for m in ("scipy YT", "scipy KNV0", "control.place"))
    K_paper = np.array(PAPER_K)
    paper = {}
    for conv in ("consistent", "published"):
        Ac, Bc = plant_jacobians(Params(vehicle=Vehicle(convention=conv)))
        lam = gain_eigenvalues(Ac, Bc, K_paper)
        paper[conv] = {"eigenvalues": [[float(z.real), float(z.imag)] for z in lam],
                       "kappa_F": conditioning(Ac + Bc @ K_paper).kappa_F,
                       "max_real": float(lam.real.max())}
    study = perturbation_study({"robust": res.K, "YT": yt.K, "paper Eq. 32": K_paper},
                               rel=ROBUSTNESS_REL, n_samples=n_samples, seed=ROBUSTNESS_SEED)
    sweep = operating_point_sweep()
    scen, scen_note = {}, ""
    try:
        if model is None:
            model = load_compiled()
        scen = _scenario_peaks({"robust": res.K, "YT": yt.K}, model)
    except LibraryError as exc:
        scen_note = f"(scenario runs skipped: {exc})"
    return DesignStudy(res, yt, knv, cp, K_paper, paper, study, sweep, scen, scen_note,
                       n_samples)
