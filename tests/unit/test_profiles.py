"""Speed and cavitation-number profiles (docs/envelope.md §1): the profile loops against the
constant-parameter loops (bit for bit when the profile is constant), against the symbolic
graph stepped in Python (exact: -ffp-contract=off), the batch engines against the single run
(bit for bit), an independent Python RK4 of the time-varying model, and the refusals."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.runtime.batch import load_batch
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.model.functions import build
from hssv_casadi.model.profiles import MAX_PROFILE_KNOTS, KnotTable, Profile, interp, knot_table

ACCEL = Profile(speed="0:50,0.15:100,0.3:100", sigma="0:0.03,0.2:0.035")


def _params(pp_gain, mode="limited", ladrc=False):
    """The pole-placement loop, or the LADRC-depth design (LADRC on, inner 2x6 gain)."""
    K, lad = pp_gain, hc.Ladrc()
    if ladrc:
        from hssv_casadi.control import controllers

        c = controllers.ladrc()
        K, lad = c.K, c.ladrc
    return hc.Params(K=K, actuators=hc.Actuators(mode=mode), ladrc=lad,
                     reference=hc.Reference(sin_amp=0.01, sin_omega=3.0),
                     disturbance=hc.Disturbance(amplitude=8.0, start=0.05, width=0.05))


@pytest.mark.parametrize("mode", ["limited", "ideal", "no_lag"])
def test_constant_profile_is_bit_for_bit_the_constant_run(model, pp_gain, mode):
    """Both paths: a constant profile through simulate (the fast path), and the profile loop
    itself forced on a constant table (every knot the same vector)."""
    params = _params(pp_gain, mode, ladrc=mode != "no_lag")
    x0 = np.zeros(model.nx)
    # the ideal and no-lag loops start in planing contact (the limited one diverges there)
    x0[:4] = [0.05, 0.0, 0.0, 0.0] if mode == "limited" else [0.05, 1.8, 0.0, 0.0]
    ref = model.simulate(params, x0=x0, t_final=0.3, dt=1e-4)
    const = Profile(speed=[(0.0, 75.0), (0.2, 75.0)], sigma="0.1:0.03")
    via = model.simulate(params, x0=x0, t_final=0.3, dt=1e-4, profile=const)
    np.testing.assert_array_equal(via.states, ref.states)
    np.testing.assert_array_equal(via.signals, ref.signals)
    table = knot_table(params, const)
    assert table.constant
    raw = model.run_raw_profile(x0, np.array(table.times), table.vectors(), t0=0.0, dt=1e-4,
                                n_steps=3000, record_every=1, bound=np.full(model.nx, 1e9))
    np.testing.assert_array_equal(raw.x, ref.states)
    np.testing.assert_array_equal(raw.signals, ref.signals)


def test_profile_loop_equals_stepping_the_graph(model, pp_gain):
    """The C profile loop against hssv_step_prof and hssv_derive stepped from Python, with the
    knot interpolation of profiles.interp: exact (same operations, no fused multiply-add)."""
    params = _params(pp_gain, "ideal", ladrc=True)
    prof = Profile(speed="0:50,0.004:100,0.006:90", sigma="0:0.03,0.005:0.036")
    table = knot_table(params, prof)
    fns = build(model.options)
    step, derive = fns["hssv_step_prof"], fns["hssv_derive"]
    V = table.vectors()
    cols = [list(zip(table.times, V[:, j])) for j in range(V.shape[1])]

    def pd_at(t):
        p = np.array([interp(c, t) for c in cols])
        return np.array(derive(p)).ravel()

    x = np.zeros(model.nx)
    x[:4] = [0.05, 2.5, 0.1, 0.01]
    dt, n = 1e-4, 80
    raw = model.run_raw_profile(x, np.array(table.times), V, t0=0.0, dt=dt, n_steps=n,
                                record_every=1, bound=np.full(model.nx, 1e9))
    assert raw.status == 0
    pd0 = pd_at(0.0)
    for k in range(n):
        t = 0.0 + k * dt
        pd1 = pd_at(0.0 + (k + 1) * dt)
        xn, sig = step(x, t, dt, pd0, pd_at(t + 0.5 * dt), pd1)
        np.testing.assert_array_equal(raw.x[k], x)
        np.testing.assert_array_equal(raw.signals[k], np.array(sig).ravel())
        x, pd0 = np.array(xn).ravel(), pd1
    np.testing.assert_array_equal(raw.x[n], x)


def test_profile_follows_the_time_varying_model(model, pp_gain):
    """Against an independent RK4 in plain Python whose coefficients are rebuilt from the
    vehicle at each stage time (reference_python, no CasADi): the knots interpolate V and
    sigma linearly, so the two models agree to the RK4 error (the coefficient derivation is
    the same function of V and sigma)."""
    from hssv_casadi.model.profiles import params_at
    from hssv_casadi.model.reference_python import PythonClosedLoop

    params = _params(pp_gain, "ideal")
    prof = Profile(speed="0:60,0.05:95", sigma="0:0.03,0.05:0.034")
    x0 = np.zeros(model.nx)
    x0[:4] = [0.05, 2.2, 0.0, 0.0]
    res = model.simulate(params, x0=x0, t_final=0.05, dt=1e-4, profile=prof)

    def f(x, t):
        return PythonClosedLoop(params_at(params, prof, t)).rhs(x, t)

    x, dt = list(x0), 1e-4
    for k in range(500):
        t = k * dt
        k1 = f(x, t)
        k2 = f([a + 0.5 * dt * b for a, b in zip(x, k1)], t + 0.5 * dt)
        k3 = f([a + 0.5 * dt * b for a, b in zip(x, k2)], t + 0.5 * dt)
        k4 = f([a + dt * b for a, b in zip(x, k3)], t + dt)
        x = [a + dt / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4)]
    # the two differ by rounding only (same stage times, same coefficients up to rounding)
    np.testing.assert_allclose(res.states[-1], x, rtol=1e-9, atol=1e-11)
    assert res.extra["profile"]["speed"] == [[0.0, 60.0], [0.05, 95.0]]
    assert abs(res.time[-1] - 0.05) < 1e-12


def test_batch_profiles_equal_single_runs(model, pp_gain):
    batch = load_batch()
    rng = np.random.default_rng(3)
    params = [dataclasses.replace(_params(pp_gain, "limited", ladrc=i % 3 == 0),
                                  vehicle=hc.Vehicle(L=float(rng.uniform(1.7, 1.9))))
              for i in range(11)]
    x0 = rng.normal(size=(11, 4)) * [0.02, 0.8, 0.1, 0.005]
    x0[::2] *= 0.1
    res = {}
    engines = ["scalar"] + (["simd"] if batch.simd_width > 1 else [])
    for eng in engines:
        res[eng] = batch.run(params, x0=x0, t_final=0.3, engine=eng, profile=ACCEL)
    for eng in engines[1:]:
        np.testing.assert_array_equal(res[eng].x_final, res["scalar"].x_final)
        np.testing.assert_array_equal(res[eng].raw, res["scalar"].raw)
    for i in (0, 4, 10):
        single = model.simulate(params[i], x0=x0[i], t_final=0.3, profile=ACCEL)
        np.testing.assert_array_equal(res["scalar"].x_final[i], single.states[-1])
        assert res["scalar"].summary(i)["delta_f"] == single.summary["delta_f"]
    # a constant profile keeps the constant engine: bit for bit the run without one
    flat = batch.run(params, x0=x0, t_final=0.3, profile=Profile(speed="0:75"))
    plain = batch.run(params, x0=x0, t_final=0.3)
    np.testing.assert_array_equal(flat.raw, plain.raw)


@pytest.mark.parametrize("kwargs, field", [
    ({"speed": "0:50,5:-1"}, "profile.speed[1]"),
    ({"speed": "0:50,0:60"}, "profile.speed[1].t"),
    ({"speed": "0:50,2:60,1:70"}, "profile.speed[2].t"),
    ({"speed": "0:50;5:100"}, "profile.speed"),
    ({"sigma": "0:0.0"}, "profile.sigma[0]"),
    ({"speed": ",".join(f"{i}:60" for i in range(MAX_PROFILE_KNOTS + 1))}, "profile.speed"),
])
def test_bad_profiles_are_refused_by_name(kwargs, field):
    with pytest.raises(ParameterError) as exc:
        Profile(**kwargs)
    assert exc.value.name == field


def test_profile_outside_the_cavity_domain_is_refused_before_the_run(model, pp_gain):
    params = _params(pp_gain)
    # towards sigma = 0.2 the cavity closes on the body long before the knot: found between
    with pytest.raises(ParameterError, match=r"profile\.sigma at t = 0\.0[0-9]+ s"):
        model.simulate(params, t_final=2.0, profile=Profile(sigma="0:0.03,1:0.2"))
    with pytest.raises(ParameterError, match="profile.depth"):
        model.simulate(_params(pp_gain, ladrc=True), profile=Profile(depth="0:0,1:1"))
    with pytest.raises(ParameterError, match="knot table"):
        KnotTable((0.0, 0.0), (params, params))
