"""A certificate is checked by simulation: the nonlinear closed loop from many starts, in one
call of the batch engine, each start classified as converged, diverged or other.

Analysis (:mod:`hssv_casadi.analysis.lure.riccati_roa`) gives the estimate and the starts
(:func:`~hssv_casadi.analysis.lure.riccati_roa.grid_starts`); this module runs them.
"""

from __future__ import annotations

import dataclasses as dc
import math
from dataclasses import dataclass

import numpy as np

from ..base import vectors as layout
from ..analysis.lure.lure import LureSystem
from ..base.errors import ParameterError
from ..runtime.batch import BatchModel, load_batch
from ..runtime.checks import DEFAULT_BOUNDS


#: Convergence tolerances on |x(t_final) - x_eq| per plant state (z [m], w [m/s], q [rad/s],
#: theta [rad]): physical, about 1/50 of the paper's 5 cm initial offset and well above the
#: RK4 error of the step (docs/performance.md, item 6).
CONVERGED_TOL = {"z": 1e-3, "w": 1e-3, "q": 1e-3, "theta": 1e-4}


#: A run counts as diverged when a state leaves its simulator bound, taken as the larger of
#: :data:`hssv_casadi.runtime.checks.DEFAULT_BOUNDS` and DIVERGE_FACTOR times the start's offset.
DIVERGE_FACTOR = 100.0


@dataclass(frozen=True)
class SimCheck:
    """Outcome of simulations from a set of initial states.

    Attributes
    ----------
    x0 : (m, n) initial states (n = the estimate's dimension)
    outcome : (m,) "converged" | "diverged" (left the bounds, see :data:`DIVERGE_FACTOR`) |
        "other" (bounded
        but not within :data:`CONVERGED_TOL` of x_eq at t_final)
    mode : actuator mode simulated
    t_final, dt : horizon and step [s]
    final_error : (m, 4) |x(t_final) - x_eq| over the plant states (NaN when diverged)
    """

    x0: np.ndarray
    outcome: np.ndarray
    mode: str
    t_final: float
    dt: float
    final_error: np.ndarray

    @property
    def fraction_converged(self) -> float:
        """The fraction of the starts that converged (nan when there are none)."""
        return float(np.mean(self.outcome == "converged")) if self.outcome.size else math.nan

    def counts(self) -> dict:
        """How many starts converged, diverged, or neither (``other``)."""
        return {k: int(np.sum(self.outcome == k)) for k in ("converged", "diverged", "other")}


def simulate_starts(lure: LureSystem, x0s, model=None, *, mode: str | None = None,
                    t_final: float = 4.0, dt: float = 1e-4, threads: int = 2) -> SimCheck:
    """Simulate the nonlinear closed loop (K of ``lure``) from each row of ``x0s`` with the
    compiled batch engine (one call for all starts) and classify the outcome.

    ``model``: a BatchModel, a CompiledModel (its directory's batch library is used) or None
    (the default library). ``mode``: actuator mode ("no_lag" is the 4-state linear part's
    theory, "ideal" the 6-state one's, "limited" the real servos); default: the lure system's
    own. A 4-state start with servos gets the servo angles at their commanded value
    delta = K x0 (equilibrium of the servo), a 6-state one its own angles. A start has
    diverged when some state grew to DIVERGE_FACTOR times the start's offset from the
    equilibrium (at least the simulator's default bounds): a large start is not a blow-up by
    itself. The batch engine is bitwise equal to the single-run simulator, so the outcome is
    the one :func:`hssv_casadi.runtime.single_run.simulate` gives, run by run.
    """
    x0s = np.atleast_2d(np.asarray(x0s, float))
    n = lure.n
    if x0s.ndim != 2 or x0s.shape[1] != n:
        raise ParameterError("x0s", f"array of shape {x0s.shape}", f"(m, {n}) initial states")
    if not isinstance(model, BatchModel):
        model = load_batch(None if model is None else model.directory)
    mode = mode or lure.params.actuators.mode
    base = lure.params.actuators
    # the lure's own servos (bandwidth and limits) in the mode asked
    params = dc.replace(lure.params, actuators=dc.replace(base, mode=mode))
    nx, nu = len(layout.PLANT_STATES), len(layout.INPUTS)
    names = model.cl_states
    x_eq4 = lure.x_eq[:nx]
    K = params.gain
    full = np.zeros((x0s.shape[0], len(names)))
    full[:, :n] = x0s
    if n == nx and mode != "no_lag":
        # row by row, as a single start is set up (a matrix product may round differently)
        full[:, nx:nx + nu] = [K[:, :nx] @ x[:nx] for x in x0s]
    eq_full = np.zeros(len(names))
    eq_full[:nx] = x_eq4
    eq_full[nx:nx + nu] = K[:, :nx] @ x_eq4 if n == nx else lure.x_eq[nx:nx + nu]
    bounds = [{nm: max(DEFAULT_BOUNDS[nm], abs(eq_full[i])
                       + DIVERGE_FACTOR * abs(row[i] - eq_full[i]))
               for i, nm in enumerate(names[:nx + nu])} for row in full]
    res = model.run(params, full, t_final=t_final, dt=dt, bounds=bounds, threads=threads,
                    settling=False)
    err = np.abs(res.x_final[:, :nx] - x_eq4)
    tol = np.array([CONVERGED_TOL[s] for s in layout.PLANT_STATES])
    div = res.diverged
    err[div] = np.nan
    out = np.where(div, "diverged", np.where(np.all(err <= tol, axis=1), "converged", "other"))
    return SimCheck(x0=x0s, outcome=out.astype(object), mode=mode, t_final=t_final, dt=dt,
                    final_error=err)
