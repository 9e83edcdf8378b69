"""The rate-bounded parameter-dependent Lyapunov check (docs/envelope.md §2): it refuses a
time-varying system that is unstable although every frozen point is stable, and a certificate
it gives for a scheduled loop holds along a simulated trajectory of the time-varying loop."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

import hssv_casadi as hc
from hssv_casadi.analysis.lpv.lpv_stability import loop_jacobians, max_certified_decay, rate_bounded_lyapunov
from hssv_casadi.model.profiles import Profile
from hssv_casadi.control.scheduling import design_grid, design_params_at


def _markus_yamabe(phi):
    """Markus-Yamabe: frozen eigenvalues -0.25 +- 0.66j at every phi, yet with phi = t the
    solution e^(t/2) (-cos t, sin t) grows."""
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[-1 + 1.5 * c * c, 1 - 1.5 * s * c], [-1 - 1.5 * s * c, -1 + 1.5 * s * s]])


def test_the_rate_matters_and_a_frozen_unstable_point_is_refused():
    phis = np.linspace(0.0, np.pi / 4, 9)
    As = [_markus_yamabe(p) for p in phis]
    assert all(np.linalg.eigvals(A).real.max() < 0 for A in As)
    slow = max_certified_decay(As, phis, 0.0, hi=1.0)
    fast = max_certified_decay(As, phis, 1.0, hi=1.0)
    assert slow > 0.05 and fast < slow
    # at phi' = 1 (the growing solution's rate) no decay at all can be certified over a
    # quarter turn of a state that grows by e^(pi/8) meanwhile
    assert not rate_bounded_lyapunov(As, phis, 1.0, decay=0.0)["feasible"]
    bad = As[:-1] + [np.array([[0.3, 1.0], [0.0, -1.0]])]  # one frozen point unstable
    assert np.linalg.eigvals(bad[-1]).real.max() > 0
    assert not rate_bounded_lyapunov(bad, phis, 0.0)["feasible"]


def test_certificate_holds_along_the_time_varying_loop():
    """lqr-rate scheduled on 50..100 m/s, |V'| <= 10 m/s^2: with the certified decay a, the
    Lyapunov function x' P(V(t)) x of the linear time-varying loop with V = 50 + 10 t decays at
    least as exp(-2 a t) along a simulated trajectory."""
    veh = hc.Vehicle()
    Vs = np.linspace(50.0, 100.0, 9)
    grid = design_grid("lqr-rate", veh, Profile(speed="0:50,5:100"))
    at = design_params_at("lqr-rate", veh, grid=grid)
    As = loop_jacobians(at, Vs)
    decay = 2.0
    cert = rate_bounded_lyapunov(As, Vs, 10.0, decay=decay)
    assert cert["feasible"]
    P0, P1 = cert["P0"], cert["P1"]

    def P(V):
        return P0 + (V - 75.0) / 25.0 * P1

    def A(t):  # the same Jacobians, interpolated in V as the C loop interpolates the gains
        V = 50.0 + 10.0 * t
        i = min(int((V - 50.0) / 6.25), 7)
        f = (V - Vs[i]) / (Vs[i + 1] - Vs[i])
        return (1 - f) * As[i] + f * As[i + 1]

    rng = np.random.default_rng(0)
    x0 = rng.normal(size=As[0].shape[0])
    sol = solve_ivp(lambda t, x: A(t) @ x, (0.0, 5.0), x0, rtol=1e-10, atol=1e-12,
                    dense_output=True, method="DOP853")
    ts = np.linspace(0.0, 5.0, 201)
    v = np.array([sol.sol(t) @ P(50.0 + 10.0 * t) @ sol.sol(t) for t in ts])
    assert np.all(v > 0)
    # between grid speeds A is interpolated, not gridded: allow the rounding of the ODE only
    assert np.all(v[1:] <= v[0] * np.exp(-2.0 * decay * ts[1:]) * (1.0 + 1e-6))
