"""The paper's scenario runs of ``make reproduce``, computed apart from their rendering: the
headline design comparison with its robustness runs, Figures 2-4 (pole placement), the b study
of the paper's wiring, Figures 10-12 (the LESO) and 13-18 (LADRC vs pole placement). Each
function runs its scenarios on a compiled model and returns a result object;
:mod:`hssv_casadi.report.markdown_report` renders them (figures, Markdown, summary) and runs
nothing."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..control import controllers
from ..scenarios import paper_runs as scenarios
from ..analysis.design import ladrc_design
from ..analysis.design.ladrc_design import closed_loop_eigenvalues
from ..analysis.linear.linearize import plant_jacobians
from ..model.params import Actuators, Params
from ..scenarios.paper_runs import Outcome

#: The speeds [m/s] at which the headline's robustness flies each design off its design point.
OFF_DESIGN_SPEEDS = (60.0, 90.0)


@dataclass(frozen=True)
class RobustnessRow:
    """One design (as designed at the default vehicle), limited servos: the largest pulse on
    w' it survives (None: not even the smallest of the grid) and its runs at other speeds."""

    name: str
    largest_pulse_m_s2: float | None
    off_design: dict             # V [m/s] -> Outcome


@dataclass(frozen=True)
class HeadlineStudy:
    """The headline: every design of :func:`hssv_casadi.scenarios.paper_runs.design_comparison`, run."""

    outcomes: tuple              # Outcome, in design_comparison's order
    max_real_eigenvalue: dict    # scenario name -> max Re(eig) of the linearised loop [1/s]
    robustness: tuple            # RobustnessRow per design
    speeds: tuple = OFF_DESIGN_SPEEDS


def robustness_study(model, speeds=OFF_DESIGN_SPEEDS) -> tuple:
    """Largest pulse survived (limited servos) and the designs at off-design speeds."""
    designs = [controllers.pole_placement(), controllers.ladrc(),
               controllers.pole_placement_slow(), controllers.lqr_rate(),
               controllers.saturation_lmi(), controllers.ladrc_anti_windup()]
    rows = []
    for c in designs:
        amp = scenarios.largest_pulse_survived(c, model)
        runs = {V: scenarios.run(scenarios.off_design_speed(c, V), model) for V in speeds}
        rows.append(RobustnessRow(c.name, amp, runs))
    return tuple(rows)


def headline_study(model) -> HeadlineStudy:
    """Run the design comparison and the robustness runs; the linearised loop's largest real
    eigenvalue once per distinct (K, LADRC)."""
    outcomes = tuple(scenarios.run(s, model) for s in scenarios.design_comparison())
    eig_cache: dict = {}
    eig = {}
    for o in outcomes:
        p = o.scenario.params
        key = (p.K, p.ladrc)
        if key not in eig_cache:
            eig_cache[key] = float(closed_loop_eigenvalues(p).real.max())
        eig[o.scenario.name] = eig_cache[key]
    return HeadlineStudy(outcomes, eig, robustness_study(model))


@dataclass(frozen=True)
class PolePlacementStudy:
    """Figures 2-4: the pole-placement loop alone, robust and YT gain, ideal and limited."""

    by_case: dict                # (method, mode) -> Outcome


def pole_placement_study(model) -> PolePlacementStudy:
    """Figures 2-4: the pole-placement loop alone, robust and YT gain, ideal and limited servos.

    Parameters
    ----------
    model : CompiledModel
        The library to run on.

    Returns
    -------
    PolePlacementStudy
        (method, mode) -> Outcome.
    """
    return PolePlacementStudy({(method, mode): scenarios.run(
        scenarios.pole_placement(mode, method=method), model)
        for method in ("robust", "YT") for mode in ("ideal", "limited")})


@dataclass(frozen=True)
class BStudy:
    """The paper's wiring around the YT gain: the eigenvalue study for b = 10 and the model's
    b (:func:`hssv_casadi.analysis.design.ladrc_design.b_study`), its runs, and the paper's printed K
    on this model."""

    study: dict                  # case -> {"b", "eigenvalues", "max_real_part"}
    runs: dict                   # case -> Outcome (ideal servos)
    paper_k_eigenvalues: np.ndarray   # of A + B K_paper, largest real part first
    paper_k_run: Outcome


def b_study(model) -> BStudy:
    """The paper's LADRC wiring around the YT gain, for b = 10 and the model's b.

    Its eigenvalues and runs, and the paper's printed K on this model: the eigenvalues of
    A + B K_paper and its run.

    Parameters
    ----------
    model : CompiledModel
        The library to run on.

    Returns
    -------
    BStudy
        The eigenvalue study, its runs (ideal servos) and the paper's K's eigenvalues and run.
    """
    # YT: the gain of docs/model.md's independent numbers
    K = controllers.pole_placement_gain(method="YT")
    A, B = plant_jacobians(Params())
    base = Params(actuators=Actuators(mode="ideal"), K=K)
    study = ladrc_design.b_study(base, A, B)
    runs = {}
    for name in ("pp_alone", "b_paper", "b_model"):
        lad = ladrc_design.paper_ladrc(K, b=study[name]["b"] or 10.0,
                                       enabled=name != "pp_alone")
        sc = scenarios.Scenario(name=f"paper_wiring_{name}",
                                params=dataclasses.replace(base, ladrc=lad))
        runs[name] = scenarios.run(sc, model)
    pk = controllers.paper_k().K
    ev_pk = np.linalg.eigvals(A + B @ pk)
    ev_pk = ev_pk[np.argsort(-ev_pk.real)]
    pk_run = scenarios.run(scenarios.controller_scenario(controllers.paper_k(), "ideal"), model)
    return BStudy(study, runs, ev_pk, pk_run)


@dataclass(frozen=True)
class LesoCase:
    """One of Figures 10-12: its runs (ideal, limited) and their summaries with the LESO's
    and the tracking's largest error after 0.5 s."""

    fig: str
    label: str
    reference: object            # Reference or None (r = 0)
    outcomes: tuple
    summaries: dict              # scenario name -> summary


@dataclass(frozen=True)
class LesoStudy:
    """Figures 10-12: the LESO of the default LADRC with r = 0, a step and a sinusoid."""

    cases: tuple                 # LesoCase per figure


def _leso_summary(o: Outcome) -> dict:
    s = dict(o.summary)
    r = o.result
    if r is not None:
        y = r.signal("ladrc_y")
        late = r.time >= 0.5
        s["leso_max_abs_error_y_after_0.5s"] = float(np.max(np.abs(
            y[late] - r.state("zhat1")[late])))
        s["tracking_max_abs_error_after_0.5s"] = float(np.max(np.abs(
            y[late] - r.signal("reference")[late])))
    return s


def leso_study(model) -> LesoStudy:
    """Figures 10-12: the default LADRC's LESO with r = 0, a step and a sinusoid."""
    c = controllers.ladrc()
    specs = [("fig10", "r = 0", None), ("fig11", "step", scenarios.STEP_REFERENCE),
             ("fig12", "sinusoid", scenarios.SIN_REFERENCE)]
    cases = []
    for fig, label, ref in specs:
        outs = tuple(scenarios.run(scenarios.controller_scenario(
            c, mode, reference=ref, name=f"{fig}_{mode}"), model)
            for mode in ("ideal", "limited"))
        cases.append(LesoCase(fig, label, ref, outs,
                              {o.scenario.name: _leso_summary(o) for o in outs}))
    return LesoStudy(tuple(cases))


@dataclass(frozen=True)
class LadrcFiguresCase:
    """Figures 13-15 or 16-18: the default LADRC and pole placement, ideal and limited."""

    figs: tuple                  # the three figure numbers
    label: str
    outcomes: tuple


@dataclass(frozen=True)
class LadrcFiguresStudy:
    """Figures 13-18: the default LADRC and pole placement, r = 0 then the pulse."""

    cases: tuple                 # LadrcFiguresCase, r = 0 then the pulse


def ladrc_figures_study(model) -> LadrcFiguresStudy:
    """Figures 13-15 (r = 0) and 16-18 (pulse disturbance): default LADRC vs pole placement."""
    lad, pp = controllers.ladrc(), controllers.pole_placement()
    cases = []
    for figs, dist, label in (((13, 14, 15), None, "r = 0"),
                              ((16, 17, 18), scenarios.DISTURBANCE, "pulse disturbance")):
        outs = []
        for c in (lad, pp):
            for mode in ("ideal", "limited"):
                outs.append(scenarios.run(scenarios.controller_scenario(
                    c, mode, disturbance=dist, name=f"fig{figs[0]}_{c.name}_{mode}"), model))
        cases.append(LadrcFiguresCase(figs, label, tuple(outs)))
    return LadrcFiguresStudy(tuple(cases))
