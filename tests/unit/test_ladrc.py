"""LESO/LADRC matrices, the b study of the paper's wiring, and the default LADRC design."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.analysis.design import ladrc_design
from hssv_casadi.analysis.linear.linearize import plant_jacobians
from hssv_casadi.analysis.design.lqr import augmented_model, lqr_rate_penalty
from hssv_casadi.analysis.design.placement import place_scipy
from hssv_casadi.base.paper import PAPER_POLES
from hssv_casadi.model.leso_ladrc import leso_matrices


def test_paper_case_is_eqs_63_64_exactly():
    A_o, B_o, C_o, L_o, K_o = leso_matrices(2, 10.0, 6.0, 8.0)
    assert L_o.tolist() == [24.0, 192.0, 512.0]
    assert B_o.ravel().tolist() == [0.0, 10.0, 0.0]
    assert K_o.tolist() == [3.6, 1.2, 0.1]
    assert (A_o - np.outer(L_o, C_o)).tolist() == [[-24.0, 1.0, 0.0], [-192.0, 0.0, 1.0],
                                                   [-512.0, 0.0, 0.0]]


def _charpoly(M):
    """Characteristic polynomial coefficients by Faddeev-LeVerrier (traces, no eigenvalues)."""
    n = M.shape[0]
    c = [1.0]
    Mk = np.zeros_like(M)
    for k in range(1, n + 1):
        Mk = M @ Mk + c[-1] * np.eye(n)
        c.append(-np.trace(M @ Mk) / k)
    return np.array(c)


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
def test_generic_order_polynomials(order):
    b, wc, wo = 2.5, 4.0, 7.0
    A_o, B_o, C_o, L_o, K_o = leso_matrices(order, b, wc, wo)
    # observer error dynamics: (s + omega_o)^(p+1)
    want_o = [math.comb(order + 1, i) * wo**i for i in range(order + 2)]
    np.testing.assert_allclose(_charpoly(A_o - np.outer(L_o, C_o)), want_o, rtol=1e-12)
    # controller on the ideal plant y^(p) = b u with exact states and f cancelled by the
    # last gain: u = -K_o[:p] x / ... -> closed loop (s + omega_c)^p
    Ap = np.eye(order, k=1)
    Bp = np.zeros((order, 1))
    Bp[-1, 0] = b
    want_c = [math.comb(order, i) * wc**i for i in range(order + 1)]
    np.testing.assert_allclose(_charpoly(Ap - Bp @ K_o[:order][None, :]), want_c, rtol=1e-12)
    assert K_o[order] * b == pytest.approx(1.0, rel=1e-15)   # u cancels f / b


@pytest.fixture(scope="module")
def yt():
    A, B = plant_jacobians(hc.Params())
    K, _ = place_scipy(A, B, PAPER_POLES, method="YT")
    return K, A, B


def test_b_study_eigenvalues_as_measured(yt):
    # docs/model.md §6 / issue 5: +138.7 1/s for b = 10 (independent implementation);
    # values asserted to the digits measured here (eigenvalues of a 9x9 exact Jacobian:
    # round-off ~1e-12 relative, so 1e-6 relative is far above the numerics).
    K, A, B = yt
    base = hc.Params(actuators=hc.Actuators(mode="ideal"), K=K)
    st = ladrc_design.b_study(base, A, B)
    assert st["b_paper"]["max_real_part"] == pytest.approx(138.70173767, rel=1e-6)
    lead = complex(st["b_paper"]["eigenvalues"][0])
    assert abs(lead.imag) == pytest.approx(469.08326872, rel=1e-6)
    assert st["b_model"]["b"] == pytest.approx(3 * 300 * K[0] @ B[:, 0], rel=1e-12)
    assert st["b_model"]["b"] == pytest.approx(3.6536219e5, rel=1e-6)
    # model-derived b: u is negligible; the LESO's extended state leaves one eigenvalue at
    # +2.934e-4 1/s (a drift with a time constant of ~1 h, measured, not zero)
    assert st["b_model"]["max_real_part"] == pytest.approx(2.9336e-4, rel=1e-3)
    assert st["pp_alone"]["max_real_part"] == pytest.approx(-4.9916611, rel=1e-6)


def test_b_study_peaks(model, yt):
    K, A, B = yt
    base = hc.Params(actuators=hc.Actuators(mode="ideal"), K=K)
    pp = model.simulate(base).summary
    assert pp["delta_c"]["peak_deg"] == pytest.approx(2.32, abs=0.005)
    assert pp["delta_c"]["peak_rate_deg_s"] == pytest.approx(316.5, abs=0.1)
    assert pp["delta_f"]["peak_deg"] == pytest.approx(7.23, abs=0.005)
    assert pp["delta_f"]["peak_rate_deg_s"] == pytest.approx(1588.9, abs=0.1)
    bm = ladrc_design.paper_model_b(A, B, K)
    mb = model.simulate(dataclasses.replace(base, ladrc=ladrc_design.paper_ladrc(K, b=bm)))
    for act in ("delta_c", "delta_f"):
        assert mb.summary[act]["peak_rate_deg_s"] == pytest.approx(
            pp[act]["peak_rate_deg_s"], rel=1e-3)
    with pytest.raises(hc.SimulationDiverged):
        model.simulate(dataclasses.replace(base, ladrc=ladrc_design.paper_ladrc(K)))


def test_lqr_rate_penalty_matches_riccati_optimum(yt):
    _, A, B = yt
    Q, Rr = np.diag([100.0, 1, 1, 10]), 0.01 * np.eye(2)
    K = lqr_rate_penalty(A, B, Q, Rr)
    assert K.shape == (2, 6)
    Aa, Ba = augmented_model(A, B)
    assert np.all(np.linalg.eigvals(Aa + Ba @ K).real < 0)
    # independent: python-control's lqr with the same cross-weighted cost
    import control

    Cr = np.hstack([np.zeros((2, 4)), -300.0 * np.eye(2)])
    Dr = 300.0 * np.eye(2)
    Qa = scipy.linalg.block_diag(Q, np.zeros((2, 2))) + Cr.T @ Rr @ Cr
    Kc, _, _ = control.lqr(Aa, Ba, Qa, Dr.T @ Rr @ Dr + 1e-6 * np.eye(2), Cr.T @ Rr @ Dr)
    np.testing.assert_allclose(K, -np.asarray(Kc), rtol=1e-6, atol=1e-9)


def _default(mode="ideal", **kw):
    c = controllers.ladrc()
    return dataclasses.replace(c.params(), actuators=hc.Actuators(mode=mode), **kw)


def test_default_ladrc_stable_and_lowers_rates(model, pp_gain):
    p = _default()
    assert ladrc_design.closed_loop_eigenvalues(p).real.max() < 0
    lad = model.simulate(p).summary
    pp = model.simulate(hc.Params(actuators=hc.Actuators(mode="ideal"), K=pp_gain)).summary
    for act in ("delta_c", "delta_f"):
        assert lad[act]["peak_rate_deg_s"] < pp[act]["peak_rate_deg_s"]
    # with the limits active and with the disturbance: within 20 deg and 600 deg/s, no
    # divergence (pole placement alone diverges at 0.286 s)
    from hssv_casadi.scenarios.paper_runs import DISTURBANCE

    for dist in (hc.Disturbance(), DISTURBANCE):
        s = model.simulate(_default("limited", disturbance=dist)).summary
        for act in ("delta_c", "delta_f"):
            assert s[act]["peak_deg"] < 20.0
            assert s[act]["peak_rate_deg_s"] < 600.0
            assert s[act]["time_at_rate_limit_s"] == 0.0
        assert abs(s["final_depth_error_m"]) < 1e-3   # the LESO removes the gravity offset
    with pytest.raises(hc.SimulationDiverged):
        model.simulate(hc.Params(K=pp_gain))


def test_leso_tracks_y_and_ydot(model):
    """r = 0, default LADRC (Y = z), ideal servos. With f := Y'' - b u the estimation error
    e = [Y, Y', f] - z_hat obeys e' = (A_o - L_o C_o) e + E f' exactly, so

        e(t) = exp(A_e t) e(0) + int_0^t h(t - s) f'(s) ds,   h(t) = exp(A_e t) E,

    with ||h_1||_1 = 1/omega_o^3 (the observer bandwidth sets how much of the disturbance
    rate leaks into the estimate). Y' = w - V theta exactly;
    f and f' come from finite differences of the recorded trajectory (dt = 1e-4 s), and
    the convolution is a rectangle rule on that grid: the 2 % tolerance covers their O(dt)
    error where f' jumps (the command steps at t = 0; measured residuals 0.08 % and 0.8 %).
    """
    p = _default()
    res = model.simulate(p, dt=1e-4)
    lad = p.ladrc
    A_o, B_o, C_o, L_o, _ = leso_matrices(2, lad.b, lad.omega_c, lad.omega_o)
    Ae = A_o - np.outer(L_o, C_o)
    t = res.time
    dt = t[1] - t[0]
    y = res.signal("ladrc_y")
    np.testing.assert_array_equal(y, res.z)
    ydot = res.w - p.vehicle.V * res.theta
    f = np.gradient(ydot, t) - lad.b * res.signal("ladrc_u")
    fdot = np.gradient(f, t)
    e = np.column_stack([y - res.zhat1, ydot - res.zhat2, f - res.zhat3])
    step = scipy.linalg.expm(Ae * dt)
    Phi = np.empty((t.size, 3, 3))
    Phi[0] = np.eye(3)
    for k in range(1, t.size):
        Phi[k] = step @ Phi[k - 1]
    h = Phi[:, :, 2]
    assert np.trapezoid(np.abs(h[:, 0]), t) == pytest.approx(1 / lad.omega_o**3, rel=1e-3)
    sub = slice(None, None, 100)
    trans = Phi[sub] @ e[0]
    late = t[sub] >= 0.5
    for i in range(2):
        conv = (scipy.signal.fftconvolve(h[:, i], fdot)[:t.size] * dt)[sub]
        conv_abs = (scipy.signal.fftconvolve(np.abs(h[:, i]), np.abs(fdot))[:t.size] * dt)[sub]
        scale = np.max(np.abs(e[:, i]))
        # the error is what the observer's linear dynamics predict ...
        np.testing.assert_allclose(e[sub, i], trans[:, i] + conv, rtol=0, atol=0.02 * scale)
        # ... so it is bounded by the transient plus the leaked disturbance rate
        assert np.all(np.abs(e[sub, i]) <= np.abs(trans[:, i]) + 1.02 * conv_abs + 1e-9)
        assert np.max(np.abs(e[sub, i][late])) <= np.max(np.abs(trans[late, i])
                                                         + 1.02 * conv_abs[late])
    # in numbers (t >= 0.5 s, about 9 observer time constants): |Y - z_hat_1| < 1 mm,
    # |Y' - z_hat_2| < 2 cm/s (measured 0.33 mm and 1.5 cm/s; bounds above 1.5 mm, 6.5 cm/s)
    assert np.max(np.abs(e[t >= 0.5, 0])) < 1e-3
    assert np.max(np.abs(e[t >= 0.5, 1])) < 2e-2


def test_lqr_hamiltonian_schur_path_matches_scipy(yt, monkeypatch):
    """The Schur fallback gives scipy's solution where scipy succeeds."""
    from hssv_casadi.analysis.design import lqr

    _, A, B = yt
    Q, Rr = np.diag([100.0, 1, 1, 10]), 0.01 * np.eye(2)
    K_scipy = lqr_rate_penalty(A, B, Q, Rr)

    def fail(*a, **k):
        raise ValueError("Reordering of (A, B) failed")

    monkeypatch.setattr(lqr.scipy.linalg, "solve_continuous_are", fail)
    K_schur = lqr_rate_penalty(A, B, Q, Rr)
    np.testing.assert_allclose(K_schur, K_scipy, rtol=1e-7, atol=1e-9 * np.abs(K_scipy).max())


def test_lqr_zero_rate_weight_is_solved(yt):
    """R_rate = 0 (scipy: "Reordering of (A, B) failed"): a stabilising gain whose Riccati
    residual is at rounding level of the equation's largest term."""
    from hssv_casadi.analysis.design import lqr

    _, A, B = yt
    Q = np.diag([1e4, 1, 1, 100])
    K = lqr_rate_penalty(A, B, Q, [0.0, 0.0])
    Aa, Ba = augmented_model(A, B)
    assert np.all(np.linalg.eigvals(Aa + Ba @ K).real < 0)
    Qa = scipy.linalg.block_diag(Q, np.zeros((2, 2)))
    Ra = 1e-6 * np.eye(2)
    P = lqr._care(Aa, Ba, Qa, Ra, np.zeros((6, 2)))
    quad = P @ Ba @ np.linalg.solve(Ra, Ba.T @ P)
    res = Aa.T @ P + P @ Aa - quad + Qa
    scale = max(np.abs(quad).max(), np.abs(Aa.T @ P).max(), np.abs(Qa).max())
    assert np.abs(res).max() <= 1e-10 * scale
    # continuity: a vanishing rate weight gives nearly the same gain
    K_small = lqr_rate_penalty(A, B, Q, [1e-16, 1e-16])
    np.testing.assert_allclose(K, K_small, rtol=1e-4, atol=1e-6 * np.abs(K).max())
