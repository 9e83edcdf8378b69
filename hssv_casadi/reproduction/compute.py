"""Everything ``make reproduce`` computes, before anything is rendered: one result object per
report section (:data:`STUDIES`), computed on one compiled model by :func:`compute_all`.
:func:`hssv_casadi.report.reproduce` renders them (:mod:`hssv_casadi.report.markdown_report`)
and writes the files."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.lure.circle import circle_criterion, largest_interval, sector
from ..analysis.lure.lure import lure_system
from ..analysis.lure.riccati_roa import roa_estimate
from ..base.errors import NoStabilisingSolution, ParameterError
from ..base.progress import Stages
from ..runtime import load_compiled
from ..runtime.batch import load_batch
from .design_study import design_study
from .envelope_study import run_all as envelope_all
from .falsification_study import falsification_study
from .mpc_study import mpc_study
from .robust_mpc_study import robust_mpc_study
from .sensor_study import sensor_study
from .robust_study import robust_certificate_study
from .paper_scenarios import (b_study, headline_study, ladrc_figures_study, leso_study,
                              pole_placement_study)
from ..studies.roa_study import WIDE_FRACTION
from ..studies.roa_study import study as roa_study
from ..studies.saturation_checks import saturation_study
from .shipped_sweeps import ShippedStudies, default_controllers, run_shipped_studies
from .sizes import FULL, StudySize


@dataclass(frozen=True)
class SweepsStudy:
    """The shipped sweeps as run for the report, the folder they ran into, and the cuts of the
    pole-placement loop's Riccati estimate drawn over its ideal-servo map."""

    studies: ShippedStudies
    folder: Path
    ellipses: dict               # label -> (P2, level, centre) in the (z, w) plane


def sweeps_study(model, out, size: StudySize = FULL) -> SweepsStudy:
    """The batch studies (ROA maps, Monte Carlo) into ``out/sweeps``, with a cut through the
    Riccati estimate of the pole-placement loop (6 states: plant + servos, transom injection,
    the "wide" y_max) for its ideal-servo map."""
    ellipses = {}
    lure = lure_system(servos=True)
    cc = circle_criterion(lure, sector(lure).beta)
    try:
        est = roa_estimate(lure, WIDE_FRACTION * largest_interval(lure, cc.beta_max))
    except NoStabilisingSolution:
        est = None
    if est is not None:
        start = np.zeros(est.x_eq.size)        # the maps start from rest but for (z0, w0)
        P2, level, centre = est.slice(("z", "w"), start)
        if level > 0:
            ellipses["pole placement, ideal servos"] = (P2, level, centre)
    folder = Path(out) / "sweeps"
    # The report regenerates every number: chunk folders left by an earlier run (another
    # build or another plan, which run_sweep rightly refuses to mix) are this command's own
    # output, so the studies start them afresh rather than resume them. They run on the
    # batch library next to ``model`` (the same build).
    studies = run_shipped_studies(folder, default_controllers(), library_dir=model.directory,
                                  fresh=True, n_mc=size.sweep_mc, grid=size.sweep_grid)
    return SweepsStudy(studies, folder, ellipses)


#: The report's studies in the order they run: (section key, compute(model, out, size)). The
#: headline first, then the sections in the paper's order (report.reproduction.SECTIONS
#: renders them in the same order, under the same keys).
STUDIES = [
    ("headline", lambda model, out, size: headline_study(model)),
    ("design", lambda model, out, size: design_study(model, n_samples=size.robustness_samples)),
    ("pole_placement", lambda model, out, size: pole_placement_study(model)),
    ("roa", lambda model, out, size: roa_study(model, n_inside=size.roa_samples,
                                               n_boundary=size.roa_samples,
                                               grid_n=size.roa_grid)),
    ("saturation", lambda model, out, size: saturation_study(model, size.saturation)),
    ("robust", lambda model, out, size: robust_certificate_study(
        model, rels=size.robust_rels, n_per_vehicle=size.robust_starts)),
    ("b_study", lambda model, out, size: b_study(model)),
    ("leso", lambda model, out, size: leso_study(model)),
    ("ladrc_figures", lambda model, out, size: ladrc_figures_study(model)),
    ("sweeps", sweeps_study),
    ("envelope", lambda model, out, size: envelope_all(
        model, load_batch(model.directory), n_mc=size.envelope_mc,
        n_mc_sat_lmi=size.envelope_mc_sat_lmi, n_memory_mc=size.sweep_mc,
        lmi_designs=size.envelope_lmi_designs, lmi_iterations=size.envelope_lmi_iterations)),
    ("mpc", lambda model, out, size: mpc_study(model, speeds=size.mpc_speeds,
                                               mc_runs=size.mpc_mc_runs,
                                               pulse_grid=size.mpc_pulse_grid)),
    ("robust_mpc", lambda model, out, size: robust_mpc_study(
        model, n_vehicles=size.robust_mpc_vehicles, t_final=size.robust_mpc_t_final)),
    ("falsification", lambda model, out, size: falsification_study(
        model, budget=size.falsify_budget, mc_plants=size.falsify_mc,
        mpc_budget=size.falsify_mpc_budget, mpc_mc_plants=size.falsify_mpc_mc,
        designs=size.falsify_designs)),
    ("sensors", lambda model, out, size: sensor_study(
        model, designs=size.sensor_designs, suites=size.sensor_suites, rates=size.sensor_rates,
        levels=size.sensor_levels, run_cases=size.sensor_run_cases,
        cert_cases=size.sensor_cert_cases)),
]


def compute_all(out, model=None, progress: bool = False, size: StudySize = FULL) -> dict:
    """{section key: result object} of every study of the report, on ``model`` (the default
    library if None; the sweeps on its batch library), each of ``size`` (:data:`.sizes.FULL`
    or :data:`.sizes.QUICK`); the sweeps' chunk files go into ``out/sweeps``. ``progress``:
    a bar on stderr naming the study that runs."""
    if not isinstance(size, StudySize):
        raise ParameterError("size", size, "a StudySize (reproduction.sizes.FULL or QUICK)")
    model = model or load_compiled()
    done = {}
    stages = Stages("reproduce", len(STUDIES), show=progress)
    for key, compute in STUDIES:
        stages.start(key)
        done[key] = compute(model, out, size)
        stages.end(key)
    stages.close()
    return done
