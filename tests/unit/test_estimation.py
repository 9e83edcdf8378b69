"""Sampled output feedback (docs/estimation.md): the controller Functions against direct numpy,
the refusal of an unobservable suite, the Kalman filter's covariance and the loop's noise
statistics against Monte Carlo, the discretised LESO against the continuous one."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from hssv_casadi.analysis.sampled.loop_analysis import closed_loop, loop_noise
from hssv_casadi.analysis.sampled.sampled_plant import sampled_plant
from hssv_casadi.base.errors import UnobservableSuite
from hssv_casadi.control.estimation.output_feedback import (law_of, leso_zoh,
                                                             output_feedback)
from hssv_casadi.control.estimation.reference import reference_step
from hssv_casadi.control import controllers
from hssv_casadi.model import sensors
from hssv_casadi.model.params import Params

SUITE = sensors.SUITES["depth+pitch+q"]


@pytest.fixture(scope="module")
def kf_lqr():
    return output_feedback("lqr-rate", SUITE, "kf")


_CACHE = {}


#: An anti-windup of ladrc-aw's size (its LMI synthesis, 2 s, is not what these tests check:
#: the values are the shipped design's, rounded).
AW = ((-0.0235, 315.16, -3.773, 1.873), (-0.031, -625.21, -57.32, -26.28))


def _ctrl(design, kind):
    """Controllers built once for the module."""
    if (design, kind) not in _CACHE:
        import dataclasses
        d = dataclasses.replace(controllers.ladrc(), name="ladrc-aw", anti_windup=AW) \
            if design == "ladrc-aw" else design
        _CACHE[(design, kind)] = output_feedback(d, SUITE, kind)
    return _CACHE[(design, kind)]


def _random_inputs(ctrl, rng):
    y = rng.normal(size=ctrl.plant.ny) * 0.1
    r = rng.normal(size=2) * 0.1
    xhat = ctrl.xhat0 + np.concatenate([rng.normal(size=6) * 0.05,
                                        np.zeros(ctrl.xhat0.size - 6)])
    if ctrl.kind == "leso":
        xhat[6:] = rng.normal(size=3) * 0.05
    return y, r, xhat


@pytest.mark.parametrize("design,kind", [("lqr-rate", "kf"), ("pp-slow", "tvkf"),
                                         ("ladrc", "leso"), ("ladrc-aw", "leso")])
def test_controller_functions_equal_direct_numpy(design, kind):
    """hssv_ctrl_<kind> (CasADi, from pc) equals the numpy implementation written from the
    design's matrices. Tolerance 1e-12 relative: both evaluate the same dozen products of
    order-1 numbers in a different order (rounding 1e-16 each, amplified by the innovation
    gain |M| <= 1e2 and the inverse of S for tvkf, cond(S) <= 1e2)."""
    ctrl = _ctrl(design, kind)
    rng = np.random.default_rng(3)
    for _ in range(5):
        y, r, xhat = _random_inputs(ctrl, rng)
        if design == "ladrc-aw":      # drive both dead-zones: a command beyond the limits
            y = y + np.array([0.5, 0.0, 0.0])
        u, xn = ctrl.step(y, r, xhat)
        u_ref, xn_ref = reference_step(ctrl, y, r, xhat)
        scale = 1.0 + np.abs(xn_ref)
        assert np.allclose(u, u_ref, rtol=1e-12, atol=1e-12)
        assert np.all(np.abs(xn - xn_ref) <= 1e-12 * scale)


def test_ladrc_aw_anti_windup_is_active_in_the_check():
    """The comparison above is not vacuous for ladrc-aw: the anti-windup changes the LESO."""
    ctrl = _ctrl("ladrc-aw", "leso")
    plain = _ctrl("ladrc", "leso")
    y, r, xhat = np.array([0.5, 0.0, 0.0]), np.zeros(2), np.concatenate([ctrl.xhat0[:6],
                                                                         np.zeros(3)])
    assert not np.allclose(ctrl.step(y, r, xhat)[1][6:], plain.step(y, r, xhat)[1][6:])
    assert plain.linear is not None and ctrl.linear is None


def test_linear_law_is_the_function(kf_lqr):
    """The affine form (from the Function's exact Jacobians) reproduces the Function."""
    rng = np.random.default_rng(5)
    for _ in range(3):
        y, r, xhat = _random_inputs(kf_lqr, rng)
        u, xn = kf_lqr.step(y, r, xhat)
        ul, xl = kf_lqr.linear.step(y, r, xhat)
        assert np.allclose(u, ul, rtol=1e-12, atol=1e-13)
        assert np.allclose(xn, xl, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("names,states", [("pitch", ("z",)), ("q", ("z", "theta")),
                                          ("q+accel", ("z", "theta")),
                                          ("pitch+q", ("z",))])
def test_unobservable_suite_is_refused_naming_the_state(names, states):
    with pytest.raises(UnobservableSuite) as e:
        output_feedback("lqr-rate", sensors.suite(names), "kf")
    assert set(e.value.states) == set(states)
    for s in states:
        assert s in str(e.value)


def test_depth_alone_is_accepted():
    """Depth alone leaves one combination of the servo angles unobservable (both share the
    eigenvalue exp(-omega Ts)), which decays: detectable, accepted."""
    pl = sampled_plant(Params(), sensors.SUITES["depth"])
    obs = pl.observability()
    assert obs.unobservable.shape[1] == 1 and obs.detectable
    assert obs.smallest_kept > 1e6 and obs.largest_dropped < 1.0
    output_feedback("lqr-rate", sensors.SUITES["depth"], "kf")


#: Monte Carlo: runs and steps. The slowest mode of the loop (plant, servos, filter) at 1 kHz
#: has |lambda| = 0.9975, so from a deterministic start the covariance reaches its stationary
#: value to 0.9975^(2 * 1500) = 5e-4 relative after 1500 steps, 20 times below the chi-square
#: interval's half-width (+-8.7 % at 4000 runs, alpha = 1e-4).
MC_RUNS, MC_STEPS = 4000, 1500


@pytest.fixture(scope="module")
def monte_carlo(kf_lqr):
    """The linear discrete plant with its noises and the kf, in numpy, vectorised over runs,
    from the estimate at rest (x = x_hat, no error): the posterior errors, the commands and
    the states at the last step."""
    ctrl = kf_lqr
    rng = np.random.default_rng(11)
    pl, kf, lin = ctrl.plant, ctrl.kalman, ctrl.linear
    Lq = np.linalg.cholesky(pl.Qd)
    Lr = np.linalg.cholesky(pl.R)
    xp = np.tile(ctrl.xhat0, (MC_RUNS, 1))
    x = xp.copy()
    for k in range(MC_STEPS + 1):
        y = x @ pl.C.T + pl.y0 + rng.standard_normal((MC_RUNS, pl.ny)) @ Lr.T
        u = xp @ lin.Cu.T + y @ lin.Dy.T + lin.u0
        if k == MC_STEPS:
            xf = xp + (y - xp @ pl.C.T - pl.y0) @ kf.M.T
            return x - xf, u, x
        xp = xp @ lin.Ac.T + y @ lin.By.T + lin.c
        x = x @ pl.Ad.T + u @ pl.Bd.T + pl.cd + rng.standard_normal((MC_RUNS, 6)) @ Lq.T


def _chi2_interval(n, alpha):
    """Two-sided interval of s^2 / sigma^2 for n Gaussian samples."""
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], n - 1)
    return lo / (n - 1), hi / (n - 1)


def test_kalman_covariance_equals_its_monte_carlo(kf_lqr, monte_carlo):
    """The posterior error covariance of the DARE equals the sample variance over the runs of
    the linear plant with its noises, per state, within the chi-square interval of a
    Gaussian variance (the errors are Gaussian: linear system, Gaussian noises; two-sided,
    alpha = 1e-4 per state, 6e-4 for the six)."""
    e, _, _ = monte_carlo
    lo, hi = _chi2_interval(MC_RUNS, 1e-4)
    ratio = np.var(e, axis=0, ddof=1) / np.diag(kf_lqr.kalman.P_post)
    assert np.all((ratio >= lo) & (ratio <= hi)), (ratio, lo, hi)


def test_loop_noise_equals_its_monte_carlo(kf_lqr, monte_carlo):
    """The discrete Lyapunov equation's command and fin angle variances equal the Monte
    Carlo's within the chi-square interval (alpha = 1e-4 each); the eigenvalues of the
    augmented loop are the state feedback's and the filter's (the separation principle)."""
    ln = loop_noise(kf_lqr.plant, kf_lqr.linear, Params().actuators.omega, Qd=kf_lqr.plant.Qd)
    assert max(np.abs(ln.eigenvalues)) ** (2 * MC_STEPS) < 1e-3
    _, u, x = monte_carlo
    lo, hi = _chi2_interval(MC_RUNS, 1e-4)
    r_u = np.var(u, axis=0, ddof=1) / np.diag(ln.u_cov)
    r_f = np.var(x[:, 5], ddof=1) / ln.fin_angle_rms ** 2
    assert np.all((r_u >= lo) & (r_u <= hi)), (r_u, lo, hi)
    assert lo <= r_f <= hi, (r_f, lo, hi)
    pl, law = kf_lqr.plant, law_of(controllers.lqr_rate())
    sf = np.linalg.eigvals(pl.Ad + pl.Bd @ law.K)
    est = np.linalg.eigvals(pl.Ad - pl.Ad @ kf_lqr.kalman.M @ pl.C)
    union = np.sort_complex(np.concatenate([sf, est]))
    Acl, _, _ = closed_loop(pl, kf_lqr.linear)
    # the 12 eigenvalues agree to 1e-7: the servo pair exp(-omega Ts) is double in both
    # parts (a cluster whose eigenvalues are computed to about sqrt(eps) = 1.5e-8)
    assert np.allclose(np.sort_complex(np.linalg.eigvals(Acl)), union, atol=1e-7)


def test_discretised_leso_converges_at_first_order():
    """The LESO discretised exactly with its inputs held (ZOH) against the continuous LESO
    (RK4 at 4e-5 s, error (omega_o dt)^4 = 3e-13, as the plant's loop integrates it) driven by smooth Y(t), u(t): the
    dynamics are sampled exactly, so the only error is the hold of the inputs, first order
    in Ts: e(Ts) = a Ts + b Ts^2 + ..., so the local slope log2(e(Ts) / e(Ts / 2)) is
    1 + O(Ts) and its distance to 1 halves with Ts. Measured over Ts = 4, 2, 1, 0.5 ms:
    local slopes 0.92, 0.96, 0.98 (distances 0.081, 0.039, 0.019). Asserted: the finest local
    slope within 0.05 of 1, and each distance 0.35 .. 0.65 of the previous (1/2 up to the
    next order's O(Ts) share)."""
    law = law_of(controllers.ladrc())
    from hssv_casadi.model.leso_ladrc import leso_matrices
    A_o, B_o, C_o, _, _ = leso_matrices(2, law.b, 1.0, 1.0)
    F = A_o - law.L_o.reshape(3, 1) @ C_o

    def Y(t):
        return 0.05 * np.sin(3.0 * t) + 0.01 * t

    def u(t):
        return 1e-4 * np.cos(5.0 * t)

    def rhs(z, t):
        return F @ z + B_o[:, 0] * u(t) + law.L_o * Y(t)

    T, dt = 0.2, 4e-5
    z = np.zeros(3)
    for k in range(int(round(T / dt))):
        t = k * dt
        k1 = rhs(z, t)
        k2 = rhs(z + 0.5 * dt * k1, t + 0.5 * dt)
        k3 = rhs(z + 0.5 * dt * k2, t + 0.5 * dt)
        k4 = rhs(z + dt * k3, t + dt)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    errors, periods = [], [4e-3, 2e-3, 1e-3, 5e-4]
    for Ts in periods:
        Phi, Gu, GY, _ = leso_zoh(law, Ts)
        zs = np.zeros(3)
        for k in range(int(round(T / Ts))):
            zs = Phi @ zs + Gu * u(k * Ts) + GY * Y(k * Ts)
        errors.append(np.max(np.abs(zs - z) / (1.0 + np.abs(z))))
    local = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert abs(local[-1] - 1.0) < 0.05, (local, errors)
    dist = np.abs(local - 1.0)
    assert np.all((dist[1:] / dist[:-1] > 0.35) & (dist[1:] / dist[:-1] < 0.65)), local


def test_sampled_loop_plant_is_the_exact_discrete_model():
    """The Python-hosted loop's held-command plant (the model's own RK4 step, Ts / dt = 10
    steps) against the exact ZOH model the filters are designed on, tick by tick, on a run
    that stays away from planing and the servo limits (where the model is affine): equal to
    RK4's error, (omega dt)^5 / 5! = 2e-11 relative per step at omega = 300 rad/s, dt = 1e-4 s
    (1e-9 over the run's 1,000 steps, asserted with a factor 10)."""
    from hssv_casadi.control.estimation.sampled_loop import simulate_sampled
    ctrl = output_feedback("lqr-rate", SUITE, "kf")
    run = simulate_sampled(ctrl, x0=(0.002, 0.0, 0.0, 0.0), t_final=0.1, seed=3)
    assert not run.diverged
    assert np.max(np.abs(run.signal("planing_force"))) == 0.0
    assert np.max(np.abs(run.signal("delta_f_rate_demand"))) < ctrl.limits[2]
    pl = ctrl.plant
    n = 10
    xk = run.x[::n][:len(run.u)]
    pred = xk[:-1] @ pl.Ad.T + run.u[:-1] @ pl.Bd.T + pl.cd
    err = np.abs(pred - xk[1:]) / (1.0 + np.abs(xk[1:]))
    assert np.max(err) < 1e-8, np.max(err)
    # the measurement the controller read is the sensors' chain on the true state: within
    # 6 sigma of the white noise and half a quantum of it (the biases are 1e-4 of sigma here)
    white = np.array([c.white_sigma(ctrl.Ts) for c in SUITE.channels])
    half_q = np.array([c.quantum / 2 for c in SUITE.channels])
    dev = np.abs(run.y - (xk @ pl.C.T + pl.y0))
    assert np.all(dev <= 6 * white + half_q), dev.max(axis=0)
    assert np.all(dev.max(axis=0) > 0.5 * white)        # and the noise is there


def test_sensor_chain_is_the_sensors_python_twin():
    """The Python-hosted loop's incremental sensor chain equals, bit for bit, the sensors'
    twin of the C sensor model (runtime.sampled.measure) on the same noise-free values, with
    noise, both biases, quantisation, a delay and a decimation."""
    from hssv_casadi.control.estimation.sampled_loop import SensorChain
    from hssv_casadi.runtime import sampled
    suite = sensors.suite("depth,pitch,q,accel", rate_hz=500.0,
                          depth={"delay": 2, "decimation": 3},
                          pitch={"random_walk": 1e-3, "quantum": 1e-4},
                          q={"bias_instability": 1e-3, "bias_time": 0.05, "delay": 1})
    n = 60
    rng = np.random.default_rng(4)
    y_true = rng.normal(size=(n, len(sensors.CHANNELS))) * 0.1
    twin = sampled.measure(sampled.channel_constants(suite, suite.Ts), 5, 7, y_true)
    chain = SensorChain(suite, suite.Ts, 5, 7, n)
    mine = np.array([chain.read(k, y_true[k]) for k in range(n)])
    assert mine.tobytes() == twin.tobytes()


def test_ekf_is_the_tvkf_where_the_model_is_affine():
    """Away from planing and the servo limits the model is affine and the depth, pitch and
    gyro channels linear, so the EKF (RK4 over Ts in 4 sub-steps of the CasADi graph, its exact
    Jacobian) is the time-varying Kalman filter on the exact ZOH, up to RK4's error: the
    command equal to rounding (the correction uses the same P and H = C), the prediction and
    covariance to (omega h)^5 / 5! per sub-step, 2e-8 at omega = 300 rad/s, h = 0.25 ms,
    4 sub-steps: asserted 1e-6 relative (a factor 10 over the sum)."""
    ekf, tv = _ctrl("lqr-rate", "ekf"), _ctrl("lqr-rate", "tvkf")
    rng = np.random.default_rng(8)
    for _ in range(3):
        y, r, xhat = _random_inputs(tv, rng)
        xhat[:6] *= 0.1                    # small: no planing (|w| far below the onset)
        y *= 0.1
        u_e, x_e = ekf.step(y, r, xhat)
        u_t, x_t = tv.step(y, r, xhat)
        assert np.allclose(u_e, u_t, rtol=1e-12, atol=1e-14)
        assert np.all(np.abs(x_e - x_t) <= 1e-6 * (np.abs(x_t) + np.max(np.abs(x_t[6:]))))
        assert not np.array_equal(x_e, x_t)          # two computations, not one
