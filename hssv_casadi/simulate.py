"""Closed-loop simulation with the compiled library: inputs checked, results as frozen objects.

>>> import hssv_casadi as hc
>>> res = hc.load_compiled().simulate(hc.Params(K=...), t_final=2.0)   # doctest: +SKIP
>>> res.state("z")[-1], res.metrics()["delta_f"]["peak_rate_deg_s"]    # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from . import layout
from .errors import ParameterError, SimulationDiverged
from .params import Params
from .params import check_positive  # one check of "finite and > 0"

#: Default sane bound on |state| per closed-loop state; beyond it a run is called diverged.
DEFAULT_BOUNDS = {"z": 1.0e3, "w": 1.0e3, "q": 1.0e3, "theta": 1.0e2,
                  "delta_c": 1.0e2, "delta_f": 1.0e2}
LESO_BOUND = 1.0e12
#: RK4 is stable for |lambda dt| below about 2.78; refuse steps that come close to it.
MAX_STIFFNESS = 1.0


@dataclass(frozen=True)
class SimResult:
    """One closed-loop trajectory, sampled every ``record_every`` steps.

    Attributes
    ----------
    time : (n,) [s]
    states : (n, nx_cl) closed-loop states, columns :attr:`state_names`
    signals : (n, ns) signals at the same times, columns :data:`layout.SIGNALS`
    params : the :class:`Params` simulated
    dt : integration step [s]
    """

    time: np.ndarray
    states: np.ndarray
    signals: np.ndarray
    state_names: tuple[str, ...]
    params: Params
    dt: float
    record_every: int
    extra: dict = field(default_factory=dict)

    def state(self, name: str) -> np.ndarray:
        """Column of a closed-loop state by name (e.g. ``"z"``, ``"zhat1"``)."""
        return self.states[:, layout.index(self.state_names, name)]

    def signal(self, name: str) -> np.ndarray:
        """Column of a signal by name (:data:`layout.SIGNALS`)."""
        return self.signals[:, layout.index(layout.SIGNALS, name)]

    def __getattr__(self, name: str) -> np.ndarray:
        # named arrays: res.z, res.w, res.delta_c_rate, res.planing_force, ...
        if name.startswith("_"):
            raise AttributeError(name)
        if name in layout.SIGNALS:
            return self.signal(name)
        if name in self.state_names:
            return self.state(name)
        raise AttributeError(f"SimResult has no attribute or named array {name!r}")

    @cached_property
    def summary(self) -> dict:
        """The metrics of MODEL.md section 9 (see :func:`hssv_casadi.metrics.summarize`)."""
        from .metrics import summarize

        return summarize(self)

    def metrics(self) -> dict:
        return self.summary


def step_count(dt, t_final, t0=0.0) -> tuple[float, int]:
    """(dt, number of RK4 steps) for a horizon [t0, t_final] that dt must divide."""
    dt = check_positive("dt", dt)
    horizon = check_positive("t_final - t0", float(t_final) - float(t0))
    n_float = horizon / dt
    n_steps = int(round(n_float))
    if n_steps < 1 or abs(n_float - n_steps) > 1e-9 * max(1.0, n_float):
        raise ParameterError("dt", dt, f"a step that divides t_final - t0 = {horizon:g} s")
    return dt, n_steps


def prepare_x0(x0, names: tuple[str, ...]) -> np.ndarray:
    """Closed-loop initial state from a plant state (4), or a full one (len(names))."""
    a = np.asarray(x0, dtype=float)
    nx = len(layout.PLANT_STATES)
    if a.shape == (nx,):
        a = np.concatenate([a, np.zeros(len(names) - nx)])
    if a.shape != (len(names),):
        raise ParameterError("x0", x0, f"{nx} plant states {layout.PLANT_STATES} or "
                                       f"{len(names)} closed-loop states {names}")
    if not np.all(np.isfinite(a)):
        raise ParameterError("x0", x0, "finite numbers")
    return a


def bound_vector(names, bounds: dict | None, where: str = "bounds") -> np.ndarray:
    """The sane bound on |x| of each state in ``names``: :data:`DEFAULT_BOUNDS` (LESO_BOUND
    for the observer states) overridden by ``bounds`` (state name -> bound > 0)."""
    if bounds is not None and not isinstance(bounds, dict):
        raise ParameterError(where, bounds, "a dict of state name -> bound")
    bound = np.array([DEFAULT_BOUNDS.get(n, LESO_BOUND) for n in names])
    for k, v in (bounds or {}).items():
        bound[layout.index(names, k)] = check_positive(f"{where}[{k!r}]", v)
    return bound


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
    if not isinstance(params, Params):
        raise ParameterError("params", params, "a hssv_casadi.Params")
    if model is None:
        from .runtime import load_compiled

        model = load_compiled()
    if params.ladrc.order != model.options.ladrc_order:
        raise ParameterError("Ladrc.order", params.ladrc.order,
                             f"{model.options.ladrc_order}, the order the library was built for "
                             f"(rebuild with `python codegen/generate.py --ladrc-order "
                             f"{params.ladrc.order}` and `make build`)")
    dt, n_steps = step_count(dt, t_final, t0)
    if isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer)) \
            or record_every < 1 or n_steps % record_every:
        raise ParameterError("record_every", record_every,
                             f"a positive integer that divides the {n_steps} steps")
    fastest = max(params.actuators.omega, params.ladrc.omega_o * (params.ladrc.order + 1))
    if fastest * dt > MAX_STIFFNESS:
        raise ParameterError("dt", dt, f"dt <= {MAX_STIFFNESS / fastest:.3g} s for the fastest "
                                       f"mode ({fastest:g} rad/s: servo or observer)")
    from .functions import MAX_HALF_PHASE_STEP

    if params.reference.sin_omega * dt / 2.0 > MAX_HALF_PHASE_STEP:
        raise ParameterError("dt", dt, f"dt <= {2 * MAX_HALF_PHASE_STEP / params.reference.sin_omega:.3g}"
                                       f" s for the reference sinusoid of "
                                       f"{params.reference.sin_omega:g} rad/s")
    names = model.cl_states
    xinit = prepare_x0(x0, names)
    bound = bound_vector(names, bounds)

    raw = model.run_raw(xinit, params.to_vector(), t0=float(t0), dt=dt, n_steps=n_steps,
                        record_every=int(record_every), bound=bound)
    n_rows = raw.x.shape[0]
    if raw.status != 0:
        n_rows = (raw.fail_step - 1) // record_every + 1 if raw.fail_step > 0 else 0
    time = float(t0) + dt * record_every * np.arange(n_rows)
    result = SimResult(time=time, states=raw.x[:n_rows], signals=raw.signals[:n_rows],
                       state_names=names, params=params, dt=dt, record_every=int(record_every))
    if raw.status != 0:
        t_fail = float(t0) + raw.fail_step * dt
        state = dict(zip(names, (float(v) for v in raw.x_fail)))
        bad = [n for n, v, b in zip(names, raw.x_fail, bound) if not abs(v) <= b]
        raise SimulationDiverged(t_fail, state, f"|{', '.join(bad)}| beyond bound or not finite",
                                 partial=result if n_rows > 1 else None)
    return result
