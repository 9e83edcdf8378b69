"""The cavity's memory (docs/envelope.md §5): at constant w it is the memoryless immersion,
and the compiled loop agrees with an independent method-of-steps solution of the delay
equation (scipy DOP853 on the plain-Python closed loop, segment by segment of one delay)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hssv_casadi as hc
from hssv_casadi.base import vectors as layout
from hssv_casadi.model.functions import build
from hssv_casadi.model import closed_loop
from hssv_casadi.model.coefficients import derived_size, unpack
from hssv_casadi.model.reference_python import PythonDelayedLoop
from hssv_casadi.control.controllers import pole_placement_gain


def _rhs_functions():
    n = len(layout.cl_states(2))
    x, t, zd = ca.SX.sym("x", n), ca.SX.sym("t"), ca.SX.sym("zd")
    pd = ca.SX.sym("pd", derived_size(2))
    c = unpack(pd, 2)
    v = ca.DM.zeros(len(layout.CL_INPUTS), 1)
    mem = ca.Function("mem", [x, t, pd, zd], list(closed_loop.closed_loop(x, v, t, c, 2,
                                                                          z_delayed=zd)))
    plain = ca.Function("plain", [x, t, pd], list(closed_loop.closed_loop(x, v, t, c, 2)))
    return mem, plain


def test_constant_w_memory_is_the_memoryless_immersion(rng):
    """With the cavitator on a straight path (constant w - V theta), the centreline laid
    down tau = L/V earlier is at z - tau (w - V theta): the offset is L w/(R V) exactly, so the
    closed loop is the memoryless one (to rounding), in and out of planing contact."""
    mem, plain = _rhs_functions()
    derive = build()["hssv_derive"]
    worst = 0.0
    for _ in range(200):
        params = hc.Params(vehicle=hc.Vehicle(V=float(rng.uniform(55, 95))),
                           K=rng.normal(size=(2, 6)) * 0.3, actuators=hc.Actuators(mode="ideal"))
        pd = np.array(derive(params.to_vector())).ravel()
        x = rng.normal(size=9) * [0.1, 3.0, 1.0, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1]
        V, L = params.vehicle.V, params.vehicle.L
        zd = x[0] - L / V * (x[1] - V * x[3])
        a = [np.array(v).ravel() for v in mem(x, 0.3, pd, zd)]
        b = [np.array(v).ravel() for v in plain(x, 0.3, pd)]
        for u, w in zip(a, b):
            worst = max(worst, float(np.max(np.abs(u - w) / np.maximum(np.abs(w), 1.0))))
    assert worst < 1e-10


def test_compiled_memory_against_method_of_steps(model, method_of_steps):
    params = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    x0 = np.zeros(9)
    x0[:4] = [0.05, 2.2, 0.0, 0.0]          # starts in planing contact
    t_end = 0.3
    ts = np.linspace(0.0, t_end, 61)
    z_ref = method_of_steps(params, x0, t_end, ts)
    errs = []
    for dt in (2e-4, 1e-4):
        r = model.simulate(params, x0=x0, t_final=t_end, dt=dt, cavity_memory=True,
                           record_every=int(round(0.005 / dt)))
        errs.append(np.max(np.abs(r.z - z_ref)) / np.max(np.abs(z_ref)))
    plain = model.simulate(params, x0=x0, t_final=t_end, dt=1e-4, record_every=50)
    memoryless_gap = np.max(np.abs(plain.z - z_ref)) / np.max(np.abs(z_ref))
    # the compiled memory converges to the delay equation's solution, far closer than the
    # memoryless model is to it
    assert errs[1] < 1e-6 and errs[1] < errs[0]
    assert memoryless_gap > 1e3 * errs[1]


def test_memory_refuses_a_step_beyond_the_delay(model):
    with pytest.raises(hc.ParameterError, match="cavity delay"):
        # V = 1000 m/s: tau = 1.8 ms, below a step the servo still allows
        model.simulate(hc.Params(vehicle=hc.Vehicle(V=1000.0)), t_final=0.1, dt=2.5e-3,
                       cavity_memory=True)


def test_memory_checks_the_speed_flown(model, monkeypatch):
    # a constant profile flies its own speed (1000 m/s: delay 1.8 ms), not the Params' 75 m/s
    # (delay 24 ms): the step is checked against the delay flown, as the batch does
    from hssv_casadi.model.profiles import Profile
    with pytest.raises(hc.ParameterError, match="cavity delay"):
        model.simulate(hc.Params(), t_final=0.1, dt=2.5e-3, cavity_memory=True,
                       profile=Profile(speed="0:1000"))
    # and the single run's history is held to the memory budget before any work
    monkeypatch.setenv("HSSV_MEMORY_BUDGET", "4096")
    with pytest.raises(hc.ParameterError, match="cavity history within the memory budget"):
        # two recorded rows fit; the 24 ms history at dt = 5e-5 (484 steps, 7.7 kB) does not
        model.simulate(hc.Params(), t_final=0.1, dt=5e-5, cavity_memory=True,
                       record_every=2000)


def test_batch_memory_equals_single_runs(model):
    """The batch engines keep one history a trajectory: scalar and SIMD bit for bit, and
    both the single-run memory loop, for vehicles of different delays (L, V vary)."""
    from hssv_casadi.runtime.batch import load_batch

    batch = load_batch()
    rng = np.random.default_rng(5)
    params = [hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"),
                        vehicle=hc.Vehicle(L=float(rng.uniform(1.7, 1.9)),
                                           V=float(rng.uniform(65, 85))))
              for _ in range(11)]
    x0 = np.zeros((11, 4))
    x0[:, 0] = 0.05
    x0[:, 1] = rng.uniform(1.5, 2.5, size=11)       # most start in contact
    engines = ["scalar"] + (["simd"] if batch.simd_width > 1 else [])
    res = {e: batch.run(params, x0=x0, t_final=0.3, engine=e, cavity_memory=True)
           for e in engines}
    for e in engines[1:]:
        np.testing.assert_array_equal(res[e].x_final, res["scalar"].x_final)
        np.testing.assert_array_equal(res[e].raw, res["scalar"].raw)
    for i in (0, 5, 10):
        single = model.simulate(params[i], x0=x0[i], t_final=0.3, cavity_memory=True)
        np.testing.assert_array_equal(res["scalar"].x_final[i], single.states[-1])
        assert res["scalar"].summary(i)["time_in_planing_s"] == \
            single.summary["time_in_planing_s"]
    plain = batch.run(params, x0=x0, t_final=0.3)
    assert not np.array_equal(plain.x_final, res["scalar"].x_final)


def test_memory_along_a_speed_profile_against_method_of_steps(model):
    """V from 60 to 90 m/s in 0.3 s: the delay follows the distance travelled (the cavitator
    was a body length behind at t_q, integral of V over [t_q, t] = L). Independent solution:
    scipy DOP853 on the plain-Python loop with the coefficients of V(t), t_q by brentq on the
    exact distance, segments of the shortest delay."""
    from scipy.optimize import brentq

    from hssv_casadi.model.profiles import Profile, params_at

    params = hc.Params(K=pole_placement_gain(), actuators=hc.Actuators(mode="ideal"))
    prof = Profile(speed="0:60,0.3:90")
    x0 = np.zeros(9)
    x0[:4] = [0.05, 2.2, 0.0, 0.0]
    L = params.vehicle.L
    V0, a = 60.0, 100.0                      # V(t) = 60 + 100 t on [0, 0.3]

    def dist(t):                             # distance from t = 0 (V held at 60 before)
        return V0 * t if t <= 0 else V0 * t + 0.5 * a * t * t

    def t_delayed(t):
        return brentq(lambda s: dist(t) - dist(s) - L, t - L / 55.0, t)

    segments = []
    zd0 = x0[1] - V0 * x0[3]

    def history(t):
        if t <= 0.0:
            return x0[0] + t * zd0
        for lo, hi, sol in segments:
            if lo - 1e-12 <= t <= hi + 1e-12:
                return float(sol(t)[0])
        raise AssertionError(f"history at {t} not yet computed")

    def rhs(t, y):
        loop = PythonDelayedLoop(params_at(params, prof, t), history)
        loop.tau = t - t_delayed(t)
        return loop.rhs(y, t)

    t_end, x, lo = 0.3, x0.copy(), 0.0
    step = L / 90.0
    while lo < t_end - 1e-12:
        hi = min(lo + step, t_end)
        sol = solve_ivp(rhs, (lo, hi), x, method="DOP853", rtol=1e-11, atol=1e-13,
                        dense_output=True)
        segments.append((lo, hi, sol.sol))
        x, lo = sol.y[:, -1], hi
    ts = np.linspace(0.0, t_end, 61)
    z_ref = np.array([history(t) for t in ts])
    r = model.simulate(params, x0=x0, t_final=t_end, dt=1e-4, cavity_memory=True,
                       profile=prof, record_every=50)
    err = np.max(np.abs(r.z - z_ref)) / np.max(np.abs(z_ref))
    const = model.simulate(params, x0=x0, t_final=t_end, dt=1e-4, cavity_memory=True,
                           record_every=50)  # the same memory at a constant 75 m/s
    assert err < 1e-6
    assert np.max(np.abs(const.z - z_ref)) / np.max(np.abs(z_ref)) > 1e3 * err
