"""Work-precision measurements: error against a tight reference versus wall time for the
compiled loops, scipy's solve_ivp and CasADi's integrators (docs/envelope.md §4). Used by
benchmarks/bench_work_precision.py (the full sweep) and by ``hssv reproduce`` (a small one).
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from ..control import controllers
from ..control.controllers import pole_placement_gain
from ..model.functions import build
from ..model.params import Actuators, Params
from ..model.reference_python import PythonClosedLoop, method_of_steps
from ..scenarios.paper_runs import DISTURBANCE

T_END = 2.0
SAMPLES = np.linspace(0.0, T_END, 201)
ACCURACIES = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
RK4_DTS = (2e-3, 1e-3, 5e-4, 2.5e-4, 1.25e-4, 6.25e-5, 3.125e-5, 1.5625e-5, 7.8125e-6)
#: A method's tighter tolerances are skipped once one run takes longer than this [s].
MAX_RUN_S = 4.0
TOLS = (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11)


def cases():
    """The paper's pole-placement scenario with ideal servos (its limited-servo run diverges at
    0.29 s, docs/model.md §9, so it has no accuracy to compare), the same started in planing
    contact, and the LADRC-depth design with limited servos under the pulse disturbance of
    Figures 16-18 (two jumps of the right-hand side, rate-limit corners)."""
    K = pole_placement_gain()
    x0 = np.zeros(9)
    x0[0] = 0.05
    xp = x0.copy()
    xp[1] = 2.2
    lad = controllers.ladrc()
    return {
        "paper pp (ideal servos, no planing)": (
            Params(K=K, actuators=Actuators(mode="ideal")), x0),
        "pp in planing (ideal, w0 = 2.2 m/s)": (
            Params(K=K, actuators=Actuators(mode="ideal")), xp),
        "ladrc-depth, limited, pulse disturbance": (
            lad.params(Params(disturbance=DISTURBANCE)), x0),
    }


def best_time(fn, repeat: int) -> tuple[float, object]:
    """The best wall time [s] of ``repeat`` calls of ``fn``, and the last call's result.

    Parameters
    ----------
    fn : callable
        Called with no arguments.
    repeat : int
        How many calls (>= 1 for a finite time).

    Returns
    -------
    tuple of (float, object)
        The smallest time [s] and the result of the last call.
    """
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def rel_err(z, zref) -> float:
    """``max |z - zref| / max |zref|``: the relative error of a depth history."""
    return float(np.max(np.abs(np.asarray(z) - zref)) / np.max(np.abs(zref)))


def compiled_rk4(model, params, x0, dt, repeat, located=False):
    """The compiled library's RK4 over [0, T_END] at step ``dt``: best wall time and depth.

    Parameters
    ----------
    model : CompiledModel
        The library to run on.
    params : Params
        The closed loop.
    x0 : array_like
        The closed-loop initial state (SI units, radians).
    dt : float
        The RK4 step [s]; recorded every 0.01 s (every step when dt > 0.01 s).
    repeat : int
        Timed calls (the best is kept).
    located : bool, optional
        Split the steps at the switches (``run_raw_located``).

    Returns
    -------
    tuple of (float, numpy.ndarray)
        The best wall time [s] and the recorded depth z [m].
    """
    p = params.to_vector()
    n = int(round(T_END / dt))
    every = int(round(0.01 / dt)) if dt <= 0.01 else 1
    bound = np.full(model.nx, 1e9)

    def go():
        if located:
            return model.run_raw_located(x0, p, t0=0.0, dt=dt, n_steps=n, record_every=every,
                                         bound=bound)[0]
        return model.run_raw(x0, p, t0=0.0, dt=dt, n_steps=n, record_every=every, bound=bound)

    t, raw = best_time(go, repeat)
    return t, raw.x[:, 0]


def scipy_run(params, x0, method, tol, repeat):
    """SciPy's ``solve_ivp`` on the plain-Python loop: best wall time and depth at SAMPLES.

    Parameters
    ----------
    params : Params
        The closed loop.
    x0 : array_like
        The closed-loop initial state (SI units, radians).
    method : str
        The ``solve_ivp`` method ("RK45", "LSODA", ...).
    tol : float
        Relative tolerance (the absolute one is 1 % of it).
    repeat : int
        Timed calls (the best is kept).

    Returns
    -------
    tuple of (float, numpy.ndarray or None)
        The best wall time [s] and the depth z [m] at :data:`SAMPLES` (None when the
        solver failed).
    """
    py = PythonClosedLoop(params)

    def go():
        return solve_ivp(lambda t, x: py.rhs(x, t), (0.0, T_END), x0, method=method, rtol=tol,
                         atol=tol * 1e-2, t_eval=SAMPLES)

    t, sol = best_time(go, repeat)
    if not sol.success:
        return t, None
    return t, sol.y[0]


def casadi_integrator(params, x0, plugin, tol, repeat):
    """A CasADi integrator on the symbolic closed loop: best wall time and depth at SAMPLES.

    Parameters
    ----------
    params : Params
        The closed loop.
    x0 : array_like
        The 9 closed-loop initial states (SI units, radians).
    plugin : str
        The CasADi integrator plugin ("cvodes", "idas", ...).
    tol : float
        Relative tolerance (the absolute one is 1 % of it).
    repeat : int
        Timed calls (the best is kept).

    Returns
    -------
    tuple of (float, numpy.ndarray)
        The best wall time [s] and the depth z [m] at :data:`SAMPLES`.
    """
    f = build()["hssv_cl_rhs"]
    x = ca.SX.sym("x", 9)
    t = ca.SX.sym("t")
    xdot = f(x, ca.DM.zeros(3), t, params.to_vector())[0]
    dae = {"x": x, "t": t, "ode": xdot} if plugin == "cvodes" else \
        {"x": x, "t": t, "ode": xdot}
    opts = {"abstol": tol * 1e-2, "reltol": tol, "max_num_steps": 1000000}
    F = ca.integrator("F", plugin, dae, 0.0, list(SAMPLES[1:]), opts)

    def go():
        return F(x0=x0)

    tt, out = best_time(go, repeat)
    xf = np.array(out["xf"])
    return tt, np.concatenate([[x0[0]], xf[0]])


def front(points):
    """[(err, time)] -> for each accuracy, the least time with err <= accuracy (or None)."""
    out = {}
    for a in ACCURACIES:
        ok = [t for e, t in points if e is not None and e <= a]
        out[a] = min(ok) if ok else None
    return out




def reference(params, x0) -> np.ndarray:
    """z at SAMPLES from DOP853 at rtol 1e-13 on the pure-Python right-hand side."""
    py = PythonClosedLoop(params)
    ref = solve_ivp(lambda t, x: py.rhs(x, t), (0.0, T_END), x0, method="DOP853",
                    rtol=1e-13, atol=1e-15, t_eval=SAMPLES)
    return ref.y[0]


# --- with the cavity's memory (docs/envelope.md §5): a delay equation ----------------------
def memory_case():
    """The planing case with the cavity's memory."""
    params, x0 = cases()["pp in planing (ideal, w0 = 2.2 m/s)"]
    return params, x0


def scipy_memory_run(params, x0, method, tol, repeat):
    """The delay equation by the method of steps (:func:`reference_python.method_of_steps`)
    with scipy's ``method`` at ``tol``: (best time, z at SAMPLES or None)."""
    def go():
        z = method_of_steps(params, x0, T_END, SAMPLES, method=method, rtol=tol)
        return None if z is None else np.array(z)

    return best_time(go, repeat)


def compiled_memory(model, params, x0, dt, repeat, located=False):
    """The compiled memory loop (plain, or switch-located: hssv_run_located with memory=True)."""
    p = params.to_vector()
    n = int(round(T_END / dt))
    every = int(round(0.01 / dt))
    bound = np.full(model.nx, 1e9)

    def go():
        if located:
            return model.run_raw_located(x0, p, t0=0.0, dt=dt, n_steps=n, record_every=every,
                                         bound=bound, memory=True)[0]
        return model.run_raw_memory(x0, p, t0=0.0, dt=dt, n_steps=n, record_every=every,
                                    bound=bound)

    t, raw = best_time(go, repeat)
    return t, raw.x[:, 0]
