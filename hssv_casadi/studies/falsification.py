"""The worst-case search (docs/falsification.md): CMA-ES over a :class:`SearchSpace` minimising
the robustness of a :class:`Spec`, each generation one call of the batch engine; plain Monte
Carlo over the same space as the baseline; the Clopper-Pearson interval of a failure
fraction.

>>> from hssv_casadi.studies import falsification as fz
>>> space = fz.search_space(fz.design_params("ladrc"))
>>> out = fz.falsify(space, fz.parse_spec("divergence"), fz.BatchEvaluator(), budget=240, seed=0)
>>> out.falsified, out.first_failure_run is not None   # doctest: +SKIP
(True, True)

The designs are :data:`DESIGNS`: every named controller of
:data:`hssv_casadi.control.controllers.CONTROLLERS`, each designed at the nominal vehicle and
flown on the perturbed one (as the Monte Carlo does), and ``"mpc"``, the MPC predicting with the
nominal vehicle; it is evaluated by :func:`evaluate_mpc_runs`, the one function a compiled
batch MPC replaces.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import cma
import numpy as np
from scipy import stats

from ..base import validation
from ..base.errors import ParameterError, SimulationDiverged
from ..control import controllers
from ..control.mpc.mpc_loop import MpcOptions, make_controller, simulate_mpc
from ..model.params import Actuators, Params
from ..runtime import load_compiled
from ..runtime.batch import load_batch
from .falsification_space import SearchSpace, search_space
from .falsification_spec import (RunMetrics, Spec, limits_of, metrics_from_batch, parse_spec,
                                 robustness)

__all__ = ["DESIGNS", "BatchEvaluator", "MpcEvaluator", "FalsificationResult", "design_params",
           "evaluate_mpc_runs", "flown_controller", "falsify", "monte_carlo_search", "failure_interval",
           "search_space", "parse_spec", "evaluator_for"]

#: The designs a search can fly: the named controllers and the MPC.
DESIGNS: tuple[str, ...] = controllers.CONTROLLERS + ("mpc",)
#: CMA-ES's initial step in the unit cube: a third of the box, so that the first generations
#: reach the corners (the box's half-width is 0.5).
SIGMA0 = 0.3
#: The run every search flies: the Monte Carlo's (RunConfig defaults: 2 s at dt = 1e-4 s).
T_FINAL = 2.0
DT = 1.0e-4


def design_params(name: str, base: Params | None = None) -> Params:
    """The Params a design flies, designed at ``base``'s vehicle (default: the nominal
    vehicle with limited servos); for ``"mpc"`` the plant itself (the MPC replaces K and LADRC).

    Raises
    ------
    ParameterError
        A name not in :data:`DESIGNS`.
    """
    if name not in DESIGNS:
        raise ParameterError("design", name, f"one of {DESIGNS}")
    base = base or Params(actuators=Actuators(mode="limited"))
    if name == "mpc":
        return base
    return controllers.by_name(name, base.vehicle).params(base)


@dataclass
class BatchEvaluator:
    """Runs the settings of a generation as ONE :meth:`BatchModel.run` call.

    Attributes
    ----------
    model : BatchModel or None
        The batch library (default :func:`load_batch`).
    t_final, dt : float
        The horizon and RK4 step [s].
    threads : int
        The batch's worker threads.
    calls : int
        Batch calls made (one a generation).
    """

    model: object = None
    t_final: float = T_FINAL
    dt: float = DT
    threads: int = 1
    calls: int = 0

    def __call__(self, space: SearchSpace, values: np.ndarray):
        """(RunMetrics, summary(i) -> dict) of the runs of ``values`` (n, dim)."""
        model = self.model or load_batch()
        params, x0 = space.runs(values)
        res = model.run(params, x0=x0, t_final=self.t_final, dt=self.dt, threads=self.threads,
                        settling=False)
        self.calls += 1
        return metrics_from_batch(res, self.t_final), res.summary


def flown_controller(ctl, plant: Params):
    """The MPC ``ctl`` flying ``plant``: the loop's Params are the plant's with the MPC's K,
    LADRC and x_ref (as :mod:`hssv_casadi.sweeps.mpc_chunks` flies each sample)."""
    loop = dataclasses.replace(plant, K=ctl.K_in, ladrc=ctl.loop_params.ladrc,
                               x_ref=ctl.loop_params.x_ref, delta_ff=(0.0, 0.0))
    return dataclasses.replace(ctl, loop_params=loop)


def evaluate_mpc_runs(base: Params, params: list[Params], x0: np.ndarray, *,
                      options: MpcOptions | None = None, t_final: float = T_FINAL,
                      dt: float = DT, model=None, controller=None):
    """The MPC (predicting with ``base``) flying each ``params[i]`` from ``x0[i]``: the runs'
    :class:`RunMetrics` and their summaries. Today one :func:`simulate_mpc` a run on the
    compiled plant; the compiled batch MPC replaces this function.

    Parameters
    ----------
    base : Params
        The prediction model (the nominal vehicle).
    params : list of Params
        The plants flown.
    x0 : numpy.ndarray
        (n, nx) closed-loop starts.
    options : MpcOptions, optional
        The MPC's settings (``model`` is set to ``base``).
    t_final, dt : float, optional
        Horizon and plant step [s].
    model : CompiledModel, optional
        The compiled plant; default :func:`load_compiled`.
    controller : Controller, optional
        A controller made for ``base`` and these options (reused across calls).

    Returns
    -------
    tuple
        (RunMetrics, list of summary dicts, one a run, with ``diverged_at_s``).
    """
    model = model or load_compiled()
    ctl = controller or make_controller(
        base, dataclasses.replace(options or MpcOptions(), model=base))
    peak_w, ang, rate, err, t_div, summaries = [], [], [], [], [], []
    for p, x in zip(params, x0):
        run_ctl = flown_controller(ctl, p)
        try:
            res = simulate_mpc(p, controller=run_ctl, model=model, x0=x, t_final=t_final, dt=dt)
            s, td, w_exit = dict(res.summary), math.nan, 0.0
        except SimulationDiverged as exc:
            part = exc.partial
            s = dict(part.summary) if part is not None and part.time.size > 1 else {}
            td, w_exit = float(exc.time_s), abs(float(exc.state.get("w", math.inf)))
        s["diverged_at_s"] = None if math.isnan(td) else td
        summaries.append(s)
        t_div.append(td)
        if "peak_abs_w_m_s" in s:
            peak_w.append(max(s["peak_abs_w_m_s"], w_exit))
            ang.append(math.radians(max(s["delta_c"]["peak_deg"], s["delta_f"]["peak_deg"])))
            rate.append(math.radians(max(s["delta_c"]["peak_rate_deg_s"],
                                         s["delta_f"]["peak_rate_deg_s"])))
            err.append(s["final_depth_error_m"])
        else:   # diverged within its first step: nothing but the exit state
            peak_w.append(w_exit)
            ang.append(math.nan)
            rate.append(math.nan)
            err.append(math.nan)
    onset, dmax, rmax = limits_of(params)
    met = RunMetrics(peak_w=np.array(peak_w), peak_angle=np.array(ang),
                     peak_rate=np.array(rate), final_error=np.array(err),
                     diverged_at_s=np.array(t_div), w_onset=onset, delta_max=dmax,
                     rate_max=rmax, t_final=float(t_final))
    return met, summaries


@dataclass
class MpcEvaluator:
    """Runs a generation through :func:`evaluate_mpc_runs` (the MPC's one evaluation).

    Attributes
    ----------
    options : MpcOptions
        The MPC's settings.
    t_final, dt : float
        Horizon and plant step [s].
    calls : int
        Evaluations made (one a generation).
    """

    options: MpcOptions = field(default_factory=MpcOptions)
    t_final: float = T_FINAL
    dt: float = DT
    calls: int = 0
    _ctl: dict = field(default_factory=dict, repr=False)

    def controller(self, base: Params):
        """The MPC predicting with ``base`` (made once, reused across generations)."""
        key = repr(base)
        if key not in self._ctl:
            self._ctl = {key: make_controller(base, dataclasses.replace(self.options,
                                                                        model=base))}
        return self._ctl[key]

    def controller_for(self, base: Params, plant: Params):
        """The MPC predicting with ``base`` flying ``plant`` (its loop's Params replaced)."""
        return flown_controller(self.controller(base), plant)

    def __call__(self, space: SearchSpace, values: np.ndarray):
        """(RunMetrics, summary(i) -> dict) of the runs of ``values`` (n, dim)."""
        params, x0 = space.runs(values)
        met, summaries = evaluate_mpc_runs(space.base, params, x0, t_final=self.t_final,
                                           dt=self.dt, controller=self.controller(space.base))
        self.calls += 1
        return met, summaries.__getitem__


def evaluator_for(design: str, *, threads: int = 1, t_final: float = T_FINAL, dt: float = DT):
    """The evaluator of a design: :class:`MpcEvaluator` for ``"mpc"``, else
    :class:`BatchEvaluator`."""
    if design == "mpc":
        return MpcEvaluator(t_final=t_final, dt=dt)
    return BatchEvaluator(threads=threads, t_final=t_final, dt=dt)


@dataclass(frozen=True)
class FalsificationResult:
    """A search's outcome: the worst run found and the robustness against the run count.

    Attributes
    ----------
    design : str
        The design flown.
    method : str
        ``"cma-es"`` or ``"monte-carlo"``.
    spec : Spec
        The spec minimised.
    space : SearchSpace
        The box searched.
    seed, budget, n_runs : int
        The seed, the run budget and the runs made.
    worst_values : tuple of float
        The worst run's settings (SI, ``space.names`` order).
    worst_robustness : float
        Its robustness (< 0: the spec is violated).
    worst_parts : dict
        Its robustness by part.
    worst_summary : dict
        Its run's metrics (:meth:`BatchResult.summary`).
    first_failure_run : int or None
        The number of runs made up to and including the first violation (None: none).
    history : tuple of (int, float)
        (runs made, least robustness so far) after each generation.
    settings : dict
        The optimiser's settings (population, sigma0, restarts, generations).
    t_final : float
        The runs' horizon [s].
    """

    design: str
    method: str
    spec: Spec
    space: SearchSpace
    seed: int
    budget: int
    n_runs: int
    worst_values: tuple
    worst_robustness: float
    worst_parts: dict
    worst_summary: dict
    first_failure_run: int | None
    history: tuple
    settings: dict
    t_final: float = T_FINAL

    @property
    def falsified(self) -> bool:
        """The search found a run that violates the spec."""
        return self.worst_robustness < 0.0

    def to_json(self) -> dict:
        """The result as JSON-ready data (SI; deviations in %)."""
        return {
            "design": self.design, "method": self.method, "spec": list(self.spec.parts),
            "stl": self.spec.formula(self.t_final), "t_final_s": self.t_final,
            "thresholds": {"w_divergence_m_s": self.spec.w_divergence,
                           "settle_tol_m": self.spec.settle_tol},
            "space": {n: [lo, hi] for n, lo, hi in zip(self.space.names, self.space.low,
                                                       self.space.high)},
            "seed": self.seed, "budget": self.budget, "n_runs": self.n_runs,
            "falsified": self.falsified, "first_failure_run": self.first_failure_run,
            "x0": list(self.space.x0),
            "worst": {"settings": self.space.as_dict(self.worst_values),
                      "deviation_percent": self.space.deviations(self.worst_values),
                      "robustness": self.worst_robustness, "parts": self.worst_parts,
                      "run": self.worst_summary},
            "history": [{"runs": int(n), "robustness": float(r)} for n, r in self.history],
            "settings": self.settings,
        }


class _Tracker:
    """The least robustness so far, the first violation and the history."""

    def __init__(self, space, spec, evaluate, budget):
        self.space, self.spec, self.evaluate, self.budget = space, spec, evaluate, budget
        self.n = 0
        self.best = math.inf
        self.best_values = None
        self.best_parts: dict = {}
        self.best_summary: dict = {}
        self.first_failure = None
        self.history: list = []
        self.t_final = T_FINAL

    def __call__(self, u: np.ndarray) -> np.ndarray:
        values = self.space.decode(u)
        met, summary = self.evaluate(self.space, values)
        rob = robustness(self.spec, met)
        self.t_final = met.t_final
        total = rob["total"]
        bad = np.flatnonzero(total < 0.0)
        if self.first_failure is None and bad.size:
            self.first_failure = self.n + int(bad[0]) + 1
        i = int(np.argmin(total))
        if total[i] < self.best:
            self.best = float(total[i])
            self.best_values = tuple(float(v) for v in values[i])
            self.best_parts = {k: float(v[i]) for k, v in rob.items() if k != "total"}
            self.best_summary = summary(i)
        self.n += len(total)
        self.history.append((self.n, self.best))
        return total

    def result(self, design, method, seed, settings) -> FalsificationResult:
        return FalsificationResult(
            design=design, method=method, spec=self.spec, space=self.space, seed=seed,
            budget=self.budget, n_runs=self.n, worst_values=self.best_values,
            worst_robustness=self.best, worst_parts=self.best_parts,
            worst_summary=self.best_summary, first_failure_run=self.first_failure,
            history=tuple(self.history), settings=settings, t_final=self.t_final)


def _check_search(budget, seed, popsize):
    budget = validation.integer("budget", budget, lo=1, hi=10_000_000)
    seed = validation.integer("seed", seed, lo=0, hi=2**31 - 2)
    if popsize is not None:
        popsize = validation.integer("popsize", popsize, lo=2, hi=100_000)
    return budget, seed, popsize


def falsify(space: SearchSpace, spec: Spec, evaluate, *, budget: int, seed: int = 0,
            popsize: int | None = None, sigma0: float = SIGMA0, stop_on_failure: bool = False,
            design: str = "") -> FalsificationResult:
    """CMA-ES (``cma``) over the unit cube of ``space`` minimising the robustness of ``spec``,
    each generation ONE call of ``evaluate``, restarted with a doubled population (IPOP) from
    a random mean when it stops, until ``budget`` runs are made.

    Parameters
    ----------
    space : SearchSpace
        The box.
    spec : Spec
        The spec whose robustness is minimised.
    evaluate : callable
        ``evaluate(space, values) -> (RunMetrics, summary)``: :class:`BatchEvaluator` or
        :class:`MpcEvaluator`.
    budget : int
        The most runs made (a generation that would pass it is cut to fit and not told).
    seed : int, optional
        The seed (CMA-ES's is ``seed + 1``: ``cma`` reads 0 as "from the clock").
    popsize : int, optional
        The first population; default CMA-ES's ``4 + 3 ln(dim)``, at least 8.
    sigma0 : float, optional
        The initial step in the unit cube.
    stop_on_failure : bool, optional
        Stop at the first generation with a violation (the benchmark's runs to a failure).
    design : str, optional
        The design's name, for the result.

    Returns
    -------
    FalsificationResult
        The worst run found and the robustness against the runs made.

    Raises
    ------
    ParameterError
        A bad budget, seed, population or step.
    """
    budget, seed, popsize = _check_search(budget, seed, popsize)
    sigma0 = validation.positive("sigma0", sigma0)
    d = space.dim
    pop = popsize or max(8, int(4 + 3 * math.log(d)))
    rng = np.random.default_rng(seed)
    track = _Tracker(space, spec, evaluate, budget)
    mean = np.full(d, 0.5)   # the nominal vehicle first
    restarts, generations = 0, 0
    while track.n < budget and not (stop_on_failure and track.first_failure):
        es = cma.CMAEvolutionStrategy(mean, sigma0, {
            "bounds": [0.0, 1.0], "popsize": pop, "seed": seed + 1 + restarts,
            "verbose": -9})
        while not es.stop() and track.n < budget:
            u = np.array(es.ask())
            room = budget - track.n
            if room < len(u):   # the last, partial generation: evaluated, not told
                track(u[:room])
                generations += 1
                break
            es.tell(list(u), track(u).tolist())
            generations += 1
            if stop_on_failure and track.first_failure:
                break
        restarts += 1
        pop *= 2
        mean = rng.uniform(0.0, 1.0, d)
    return track.result(design, "cma-es", seed, {
        "optimiser": f"cma {cma.__version__} CMA-ES, BoundTransform on [0, 1]^d, IPOP restarts",
        "popsize": popsize or max(8, int(4 + 3 * math.log(d))), "sigma0": sigma0,
        "restarts": restarts - 1, "generations": generations})


def monte_carlo_search(space: SearchSpace, spec: Spec, evaluate, *, budget: int,
                       seed: int = 0, batch: int = 64, stop_on_failure: bool = False,
                       design: str = "") -> FalsificationResult:
    """Plain Monte Carlo: uniform samples of ``space`` (``numpy`` generator of ``seed``),
    ``batch`` a call of ``evaluate``, until ``budget`` runs: the search's baseline.

    Parameters
    ----------
    space, spec, evaluate, budget, seed, stop_on_failure, design
        As :func:`falsify`.
    batch : int, optional
        Samples a call.

    Returns
    -------
    FalsificationResult
        The worst sample and the robustness against the runs made.
    """
    budget, seed, batch = _check_search(budget, seed, batch)
    rng = np.random.default_rng(seed)
    track = _Tracker(space, spec, evaluate, budget)
    while track.n < budget and not (stop_on_failure and track.first_failure):
        track(rng.uniform(0.0, 1.0, (min(batch, budget - track.n), space.dim)))
    return track.result(design, "monte-carlo", seed, {"sampler": "uniform", "batch": batch})


def failure_interval(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The Clopper-Pearson (exact binomial) interval of a failure fraction: ``k`` failures in
    ``n`` runs, two-sided at ``level``.

    Parameters
    ----------
    k, n : int
        Failures and runs, 0 <= k <= n, n >= 1.
    level : float, optional
        The confidence level in (0, 1).

    Returns
    -------
    tuple of float
        (low, high), 0 <= low <= k/n <= high <= 1.
    """
    n = validation.integer("n", n, lo=1)
    k = validation.integer("k", k, lo=0, hi=n)
    if isinstance(level, bool) or not isinstance(level, float) or not 0.0 < level < 1.0:
        raise ParameterError("level", level, "a confidence level in (0, 1)")
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(stats.beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(stats.beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi
