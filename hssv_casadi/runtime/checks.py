"""The one check of a run's inputs, for the single-run and the batch paths alike.

Every refusal happens here, before any C is called: the horizon and step (dt divides it), the
step against the fastest linear mode (servo, observer) and against the reference sinusoid,
the initial state and the divergence bounds.
"""

from __future__ import annotations

import numpy as np

from .. import layout, validation
from ..errors import ParameterError
from ..functions import MAX_HALF_PHASE_STEP
from ..params import check_positive  # one check of "finite and > 0"

#: Default sane bound on |state| per closed-loop state; beyond it a run is called diverged.
DEFAULT_BOUNDS = {"z": 1.0e3, "w": 1.0e3, "q": 1.0e3, "theta": 1.0e2,
                  "delta_c": 1.0e2, "delta_f": 1.0e2}
LESO_BOUND = 1.0e12
#: RK4 is stable for |lambda dt| below about 2.78; refuse steps that come close to it.
MAX_STIFFNESS = 1.0


def step_count(dt, t_final, t0=0.0) -> tuple[float, int]:
    """(dt, number of RK4 steps) for a horizon [t0, t_final] that dt must divide; the count
    must fit the C ``long`` of the compiled loops."""
    dt = check_positive("dt", dt)
    t_final = validation.real("t_final", t_final)
    t0 = validation.real("t0", t0)
    if not t_final > t0:
        raise ParameterError("t_final", t_final, f"a time > t0 = {t0:g} s")
    horizon = t_final - t0
    n_float = horizon / dt
    if not n_float < validation.C_LONG_MAX - 1:
        raise ParameterError("dt", dt, f"a step giving at most {validation.C_LONG_MAX - 2} "
                                       f"steps over {horizon:g} s (the C long): this asks for "
                                       f"{n_float:.3g}")
    n_steps = int(round(n_float))
    if n_steps < 1 or abs(n_float - n_steps) > 1e-9 * max(1.0, n_float):
        raise ParameterError("dt", dt, f"a step that divides t_final - t0 = {horizon:g} s")
    return dt, n_steps


def prepare_x0(x0, names: tuple[str, ...]) -> np.ndarray:
    """Closed-loop initial state from a plant state (4), or a full one (len(names))."""
    nx = len(layout.PLANT_STATES)
    a = validation.real_array("x0", x0, ((nx,), (len(names),)),
                              f"{nx} plant states {layout.PLANT_STATES} or {len(names)} "
                              f"closed-loop states {names}")
    if a.shape == (nx,):
        a = np.concatenate([a, np.zeros(len(names) - nx)])
    return a


def check_servo_start(x: np.ndarray, names: tuple[str, ...], delta_max: float,
                      where: str = "x0") -> None:
    """Refuse a closed-loop initial state whose servo angles (``delta_c``, ``delta_f`` of
    ``names``) lie beyond the angle limit ``delta_max`` [rad]: a servo cannot stand there, and
    a loop that constrains the angle (the MPC's OCP bounds |delta| at every stage) has no
    feasible plan from it."""
    for s in layout.INPUTS:
        v = float(x[layout.index(names, s, where)])
        if not abs(v) <= delta_max:
            raise ParameterError(f"{where}[{s}]", v,
                                 f"a servo angle within +-{np.degrees(delta_max):g} deg (the "
                                 f"servo angle limit; this is {np.degrees(v):.4g} deg)")


def check_budget(name: str, value: object, n_items: int, item_bytes: int, what: str,
                 advice: str) -> None:
    """Refuse, before any work, ``n_items`` of ``item_bytes`` bytes each that would not fit
    the memory budget (:func:`hssv_casadi.validation.memory_budget`, ``$HSSV_MEMORY_BUDGET``);
    ``name``/``value`` are what the user set that asks for them, ``advice`` what to change.
    The check of :func:`record_count` for what is not a trajectory (sweep samples, design
    samples)."""
    need = int(n_items) * int(item_bytes)
    budget = validation.memory_budget()
    if need > budget:
        raise ParameterError(name, value, f"{what} within the memory budget of {budget} B "
                                          f"($HSSV_MEMORY_BUDGET); this asks for {need} B "
                                          f"({n_items} x {item_bytes} B): {advice}")


def record_count(record_every, n_steps: int, row_bytes: int) -> int:
    """The record interval checked (an integer >= 1 within the C long that divides the steps)
    and the rows it keeps against the memory budget; returns it as an int."""
    r = validation.integer("record_every", record_every, lo=1,
                           allowed=f"a positive integer that divides the {n_steps} steps")
    if n_steps % r:
        raise ParameterError("record_every", record_every,
                             f"a positive integer that divides the {n_steps} steps")
    validation.allocation("record_every", record_every, n_steps // r + 1, row_bytes,
                          "trajectory")
    return r


def bound_vector(names, bounds: dict | None, where: str = "bounds") -> np.ndarray:
    """The sane bound on |x| of each state in ``names``: :data:`DEFAULT_BOUNDS` (LESO_BOUND
    for the observer states) overridden by ``bounds`` (state name -> bound > 0)."""
    if bounds is not None and not isinstance(bounds, dict):
        raise ParameterError(where, bounds, "a dict of state name -> bound")
    bound = np.array([DEFAULT_BOUNDS.get(n, LESO_BOUND) for n in names])
    for k, v in (bounds or {}).items():
        if not isinstance(k, str):
            raise ParameterError(f"{where} key", k, f"a state name, one of {tuple(names)}")
        bound[layout.index(names, k, f"{where} key")] = check_positive(f"{where}[{k!r}]", v)
    return bound


_I_OMEGA_A = layout.index(layout.param_names(), "omega_a")
_I_OMEGA_O = layout.index(layout.param_names(), "omega_o")
_I_SIN_OMEGA = layout.index(layout.param_names(), "r_sin_omega")


def check_run(p: np.ndarray, *, dt, t_final, t0, ladrc_order: int) -> tuple[float, int]:
    """Check a run (or a batch of runs) before any work; return (dt, number of RK4 steps).

    ``p`` is one parameter vector or an (n, N_PARAMS) matrix (:meth:`Params.to_vector`
    rows); ``ladrc_order`` is the order the library was built for. Refuses a dt that does
    not divide the horizon, that comes near RK4's stability limit for the fastest mode of any
    run (servo omega_a or observer (order + 1) omega_o), or whose half phase step of any run's
    reference sinusoid exceeds :data:`~hssv_casadi.functions.MAX_HALF_PHASE_STEP`.

    >>> import hssv_casadi as hc
    >>> check_run(hc.Params().to_vector(), dt=1e-4, t_final=2.0, t0=0.0, ladrc_order=2)
    (0.0001, 20000)
    """
    dt, n_steps = step_count(dt, t_final, t0)
    p = np.atleast_2d(np.asarray(p, dtype=float))
    fastest = float(np.max(np.maximum(p[:, _I_OMEGA_A], p[:, _I_OMEGA_O] * (ladrc_order + 1))))
    if fastest * dt > MAX_STIFFNESS:
        raise ParameterError("dt", dt, f"dt <= {MAX_STIFFNESS / fastest:.3g} s for the fastest "
                                       f"mode ({fastest:g} rad/s: servo or observer)")
    sin_omega = float(np.max(np.abs(p[:, _I_SIN_OMEGA])))
    if sin_omega * dt / 2.0 > MAX_HALF_PHASE_STEP:
        raise ParameterError("dt", dt, f"dt <= {2 * MAX_HALF_PHASE_STEP / sin_omega:.3g}"
                                       f" s for the reference sinusoid of {sin_omega:g} rad/s")
    return dt, n_steps


_I_L = layout.index(layout.param_names(), "L")
_I_V = layout.index(layout.param_names(), "V")


def check_cavity_memory(knots, dt: float, *, copies: int = 1, where: str | None = None) -> None:
    """The cavity memory's rules for the runs flown (docs/envelope.md §5), before any work:
    ``knots`` one (n_knots, N_PARAMS) array of the raw vectors a run flies (one row at
    constant parameters). One body length a run; dt below every run's shortest delay
    L / max V; the histories the C keeps at once (``copies``: 1 for a single run, threads x
    lanes for the batch; each as long as the longest delay L / min V, 16 B a step, as
    hssv_hist_init) within the memory budget. ``where`` names the run's table in a refusal
    (default ``profile[i]``, the batch's i-th)."""
    L, v_max, v_min = [], [], []
    for i, k in enumerate(knots):
        k = np.atleast_2d(np.asarray(k, float))
        if np.any(k[:, _I_L] != k[0, _I_L]):
            raise ParameterError(where or f"profile[{i}]",
                                 "a knot table with varying L",
                                 "one body length with cavity_memory")
        L.append(k[0, _I_L])
        v_max.append(k[:, _I_V].max())
        v_min.append(k[:, _I_V].min())
    L, v_max, v_min = map(np.array, (L, v_max, v_min))
    tau = L / v_max
    if not np.all(dt < tau):
        raise ParameterError("dt", dt, f"dt < every run's cavity delay L/V (shortest "
                                       f"{tau.min():.4g} s) with cavity_memory")
    ring = int(np.ceil(float(np.max(L / v_min)) / dt)) + 4
    need = ring * 16 * max(int(copies), 1)
    budget = validation.memory_budget()
    if need > budget:
        raise ParameterError("dt", dt, f"a cavity history within the memory budget of "
                                       f"{budget} B ($HSSV_MEMORY_BUDGET): {max(int(copies), 1)} "
                                       f"history(ies) x {ring} steps of the longest delay ask "
                                       f"for {need} B; a larger dt or fewer threads")
