"""Starts of a saturated loop flown on the compiled batch engine with both limits and the
full model, about the trim (delta_ff, x_ref set): converged, diverged or neither after the
horizon (docs/saturation.md §4). Shared by the certificates' checks (studies.saturation) and
the contraction test (studies.contraction)."""

from __future__ import annotations

import numpy as np

from ..base import vectors as layout
from ..analysis.saturation.saturation_lmi import SaturatedLoop
from ..base.errors import ParameterError
from ..runtime.batch import BatchModel, load_batch
from ..runtime.checks import DEFAULT_BOUNDS
from .roa_checks import CONVERGED_TOL, DIVERGE_FACTOR

#: Horizon of the checks [s] and step [s] (RK4 as every simulation of the project).
T_FINAL = 10.0
DT = 1e-4
#: Convergence tolerance on the servo angles [rad] (the plant's: analysis.roa.CONVERGED_TOL).
SERVO_TOL = 1e-3


def simulate(loop: SaturatedLoop, x0s, *, model=None, t_final: float = T_FINAL,
             dt: float = DT, threads: int = 2) -> np.ndarray:
    """Outcome ("converged" | "diverged" | "other") of each start (rows of loop states),
    simulated in one batch call with the loop's Params (limited servos, trim law)."""
    x0s = np.atleast_2d(np.asarray(x0s, float))
    if x0s.ndim != 2 or x0s.shape[1] != loop.n:
        raise ParameterError("x0s", f"array of shape {x0s.shape}", f"(m, {loop.n}) states "
                                                                   f"{loop.state_names}")
    if not isinstance(model, BatchModel):   # None, a CompiledModel (its directory) or a path
        model = load_batch(None if model is None else getattr(model, "directory", model))
    full = loop.full_state(x0s)
    eq = loop.full_state(loop.x_eq)[0]
    names = model.cl_states
    nb = len(layout.PLANT_STATES) + len(layout.INPUTS)
    bounds = [{nm: max(DEFAULT_BOUNDS[nm], abs(eq[i]) + DIVERGE_FACTOR * abs(row[i] - eq[i]))
               for i, nm in enumerate(names[:nb])} for row in full]
    res = model.run(loop.params, full, t_final=t_final, dt=dt, bounds=bounds, threads=threads,
                    settling=False)
    npl = len(layout.PLANT_STATES)
    err = np.abs(res.x_final[:, :nb] - eq[:nb])
    tol = np.array([CONVERGED_TOL[s] for s in layout.PLANT_STATES] + [SERVO_TOL] * (nb - npl))
    ok = np.all(err <= tol, axis=1)
    out = np.where(res.diverged, "diverged", np.where(ok, "converged", "other"))
    return out.astype(object)


__all__ = ["simulate", "T_FINAL", "DT", "SERVO_TOL"]
