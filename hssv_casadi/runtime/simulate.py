"""Closed-loop simulation with the compiled library: inputs checked, results as frozen objects.

>>> import hssv_casadi as hc
>>> res = hc.simulate(hc.Params(K=hc.pole_placement_gain()), t_final=0.1)
>>> res.state("z").shape
(1001,)
"""

from __future__ import annotations

from ..params import Params
from .library import load_compiled
from .results import SimResult


def simulate(params: Params, *, model=None, x0=(0.05, 0.0, 0.0, 0.0), t_final: float = 2.0,
             dt: float = 1.0e-4, t0: float = 0.0, record_every: int = 1,
             bounds: dict | None = None) -> SimResult:
    """Simulate the closed loop with fixed-step RK4 in the compiled library (one C call).

    Parameters
    ----------
    params : Params
    model : CompiledModel, optional (default: :func:`hssv_casadi.load_compiled`)
    x0 : 4 plant states [z, w, q, theta] (actuators and observer start at zero) or the full
        closed-loop state
    t_final : end time [s], > t0
    dt : RK4 step [s], > 0; must divide t_final - t0 and resolve the fastest mode
    record_every : keep every k-th step (k divides the number of steps)
    bounds : per-state sane bound on |x|, overriding :data:`DEFAULT_BOUNDS`

    Raises
    ------
    ParameterError
        Bad input, before any work.
    SimulationDiverged
        A state left its bound or became NaN/Inf: names the time and the state.
    """
    if model is None:
        model = load_compiled()
    return model.simulate(params, x0=x0, t_final=t_final, dt=dt, t0=t0,
                          record_every=record_every, bounds=bounds)
