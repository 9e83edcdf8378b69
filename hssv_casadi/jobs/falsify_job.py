"""``hssv falsify``'s work: the worst-case search of one design over the +-10 % box (and
optionally the servos, the start and a pulse), its result as JSON-ready data, written to a
file when asked (docs/falsification.md)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..base.errors import ParameterError
from ..base.files import atomic_write_json, jsonable
from ..studies import falsification as fz

#: The search methods: the worst-case search and its baseline.
METHODS = ("cma-es", "monte-carlo")


@dataclass(frozen=True)
class FalsifyRun:
    """What ``hssv falsify`` did: the search's result, its data and the file written."""

    result: fz.FalsificationResult
    data: dict
    path: Path | None


def falsify_and_write(design: str, spec: str = "default", *, budget: int, seed: int = 0,
                      rel: float = 0.10, servo_rel: float | None = None, starts: bool = False,
                      pulse: bool = False, method: str = "cma-es", popsize: int | None = None,
                      settle_tol: float = fz.parse_spec("default").settle_tol,
                      threads: int = 1, out=None) -> FalsifyRun:
    """Search ``design`` for its worst run against ``spec`` and write the JSON to ``out``.

    Parameters
    ----------
    design : str
        One of :data:`hssv_casadi.studies.falsification.DESIGNS`.
    spec : str
        ``"default"``, ``"all"`` or a comma list of
        :data:`hssv_casadi.studies.falsification_spec.SPEC_PARTS`.
    budget, seed : int
        The most runs and the seed.
    rel, servo_rel : float
        Half-widths of the plant box and of the servo box (None: servos not varied).
    starts, pulse : bool
        Vary the start / a pulse disturbance as well.
    method : str
        ``"cma-es"`` or ``"monte-carlo"`` (the baseline).
    popsize : int, optional
        CMA-ES's first population.
    settle_tol : float
        The settling part's tolerance [m].
    threads : int
        The batch engine's threads.
    out : path, optional
        Where to write the JSON.

    Returns
    -------
    FalsifyRun
        The result, its JSON-ready data and the path written (None without ``out``).

    Raises
    ------
    ParameterError
        A bad design, spec, method or number, before any run.
    """
    if method not in METHODS:
        raise ParameterError("method", method, f"one of {METHODS}")
    the_spec = fz.parse_spec(spec, settle_tol=settle_tol)
    space = fz.search_space(fz.design_params(design), rel, servo_rel=servo_rel, starts=starts,
                            pulse=pulse)
    evaluate = fz.evaluator_for(design, threads=threads)
    if method == "cma-es":
        res = fz.falsify(space, the_spec, evaluate, budget=budget, seed=seed, popsize=popsize,
                         design=design)
    else:
        res = fz.monte_carlo_search(space, the_spec, evaluate, budget=budget, seed=seed,
                                    design=design)
    data = jsonable(res.to_json())
    path = atomic_write_json(Path(out), data) if out else None
    return FalsifyRun(res, data, path)
