"""The report's worst-case search (docs/falsification.md §6): for every design, the worst vehicle
of the +-10 % box that CMA-ES finds, its robustness, and the Monte Carlo failure fraction on the
same box with its Clopper-Pearson interval."""

from __future__ import annotations

from dataclasses import dataclass

from ..runtime.batch import load_batch
from ..studies import falsification as fz
from ..studies.falsification_spec import Spec, parse_spec, robustness
from ..studies.monte_carlo import MC_PARAMETERS, monte_carlo_sweep

#: The report's spec: no divergence and no planing contact over the 2 s run from z0 = 5 cm
#: (the settling part is left out: several designs miss a 1 cm settling band at the nominal
#: vehicle already, docs/falsification.md §6).
REPORT_SPEC = "divergence,planing"
#: Runs of each design's search (CMA-ES) and plants of its Monte Carlo, batch designs.
SEARCH_BUDGET = 600
MC_PLANTS = 500
#: The MPC's search and Monte Carlo (one closed loop of 400 solves a run, ~1 s).
MPC_SEARCH_BUDGET = 40
MPC_MC_PLANTS = 40
#: The seed of every search and of the Monte Carlo's Latin hypercube.
SEED = 0


@dataclass(frozen=True)
class DesignFalsification:
    """One design's search and Monte Carlo.

    Attributes
    ----------
    design : str
        The design (:data:`hssv_casadi.studies.falsification.DESIGNS`).
    search : FalsificationResult
        The CMA-ES search.
    mc_n, mc_diverged, mc_violated : int
        Monte Carlo plants, those that diverged, those that violate the spec.
    mc_diverged_ci, mc_violated_ci : tuple of float
        Their Clopper-Pearson 95 % intervals.
    """

    design: str
    search: fz.FalsificationResult
    mc_n: int
    mc_diverged: int
    mc_violated: int
    mc_diverged_ci: tuple
    mc_violated_ci: tuple


@dataclass(frozen=True)
class FalsificationStudy:
    """Every design's :class:`DesignFalsification`, the spec and the sizes."""

    designs: tuple
    spec: Spec
    budget: int
    mpc_budget: int


def design_falsification(design: str, spec: Spec, *, budget: int, mc_plants: int,
                         seed: int = SEED, model=None) -> DesignFalsification:
    """The search and the Monte Carlo (Latin hypercube, the shipped sweeps' sampler) of one
    design on the +-10 % box, z0 = 5 cm, 2 s."""
    base = fz.design_params(design)
    space = fz.search_space(base)
    evaluate = (fz.MpcEvaluator() if design == "mpc"
                else fz.BatchEvaluator(model=model or load_batch(), threads=2))
    search = fz.falsify(space, spec, evaluate, budget=budget, seed=seed, design=design)
    sw = monte_carlo_sweep(base, n=mc_plants, seed=seed, lhs=True)
    if space.names != MC_PARAMETERS:   # the samples' columns are the box's settings
        raise RuntimeError(f"internal: the search box {space.names} is not {MC_PARAMETERS}")
    met, _ = evaluate(space, sw.samples.values())
    total = robustness(spec, met)["total"]
    k_div, k_bad = int(met.diverged.sum()), int((total < 0.0).sum())
    return DesignFalsification(design, search, mc_plants, k_div, k_bad,
                               fz.failure_interval(k_div, mc_plants),
                               fz.failure_interval(k_bad, mc_plants))


def falsification_study(model=None, *, budget: int = SEARCH_BUDGET, mc_plants: int = MC_PLANTS,
                        mpc_budget: int = MPC_SEARCH_BUDGET,
                        mpc_mc_plants: int = MPC_MC_PLANTS,
                        designs=fz.DESIGNS) -> FalsificationStudy:
    """Every design's search and Monte Carlo, on the batch library next to ``model`` (a
    :class:`CompiledModel`; default the built one).

    Parameters
    ----------
    model : CompiledModel, optional
        The single-run library (its folder's batch library runs the searches).
    budget, mc_plants : int, optional
        Search runs and Monte Carlo plants of the batch designs.
    mpc_budget, mpc_mc_plants : int, optional
        The same for the MPC.
    designs : sequence of str, optional
        The designs.

    Returns
    -------
    FalsificationStudy
        One row a design.
    """
    spec = parse_spec(REPORT_SPEC)
    batch = load_batch(None if model is None else model.directory)
    rows = []
    for d in designs:
        mpc = d == "mpc"
        rows.append(design_falsification(d, spec, budget=mpc_budget if mpc else budget,
                                         mc_plants=mpc_mc_plants if mpc else mc_plants,
                                         model=batch))
    return FalsificationStudy(tuple(rows), spec, budget, mpc_budget)

