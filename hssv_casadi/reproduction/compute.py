"""Everything ``make reproduce`` computes, before anything is rendered: one result object per
report section (:data:`STUDIES`), computed on one compiled model by :func:`compute_all`.
:func:`hssv_casadi.report.reproduce` renders them (:mod:`hssv_casadi.report.markdown_report`)
and writes the files."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..analysis.lure.circle import circle_criterion, largest_interval, sector
from ..analysis.lure.lure import lure_system
from ..analysis.lure.riccati_roa import roa_estimate
from ..base.errors import NoStabilisingSolution
from ..runtime import load_compiled
from ..runtime.batch import load_batch
from .design_study import design_study
from .envelope_study import run_all as envelope_all
from .mpc_study import mpc_study
from .paper_scenarios import (b_study, headline_study, ladrc_figures_study, leso_study,
                              pole_placement_study)
from ..studies.roa_study import WIDE_FRACTION
from ..studies.roa_study import study as roa_study
from ..studies.saturation_checks import saturation_study
from .shipped_sweeps import ShippedStudies, default_controllers, run_shipped_studies


@dataclass(frozen=True)
class SweepsStudy:
    """The shipped sweeps as run for the report, the folder they ran into, and the cuts of the
    pole-placement loop's Riccati estimate drawn over its ideal-servo map."""

    studies: ShippedStudies
    folder: Path
    ellipses: dict               # label -> (P2, level, centre) in the (z, w) plane


def sweeps_study(model, out) -> SweepsStudy:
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
                                  fresh=True)
    return SweepsStudy(studies, folder, ellipses)


#: The report's studies in the order they run: (section key, compute(model, out)). The
#: headline first, then the sections in the paper's order (report.reproduction.SECTIONS
#: renders them in the same order, under the same keys).
STUDIES = [
    ("headline", lambda model, out: headline_study(model)),
    ("design", lambda model, out: design_study(model)),
    ("pole_placement", lambda model, out: pole_placement_study(model)),
    ("roa", lambda model, out: roa_study(model)),
    ("saturation", lambda model, out: saturation_study(model)),
    ("b_study", lambda model, out: b_study(model)),
    ("leso", lambda model, out: leso_study(model)),
    ("ladrc_figures", lambda model, out: ladrc_figures_study(model)),
    ("sweeps", sweeps_study),
    ("envelope", lambda model, out: envelope_all(model, load_batch(model.directory))),
    ("mpc", lambda model, out: mpc_study(model)),
]


def compute_all(out, model=None, progress: bool = False) -> dict:
    """{section key: result object} of every study of the report, on ``model`` (the default
    library if None; the sweeps on its batch library); the sweeps' chunk files go into
    ``out/sweeps``. ``progress``: a bar on stderr naming the study that runs."""
    model = model or load_compiled()
    done = {}
    with tqdm(total=len(STUDIES), unit="study", disable=not progress, file=sys.stderr) as bar:
        for key, compute in STUDIES:
            bar.set_description(f"reproduce: {key}")
            done[key] = compute(model, out)
            bar.update()
    return done
