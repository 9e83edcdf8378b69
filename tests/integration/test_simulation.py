"""The compiled simulator against scipy's solve_ivp, and its behaviour on the paper's scenario."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hssv_casadi as hc
from hssv_casadi.model.functions import build


def reference_solution(params, x0, t_final):
    rhs = build()["hssv_cl_rhs"]
    p = params.to_vector()
    zero = np.zeros(3)

    def f(t, x):
        return np.array(rhs(x, zero, t, p)[0]).ravel()

    return solve_ivp(f, (0.0, t_final), x0, method="DOP853", rtol=1e-12, atol=1e-13,
                     dense_output=True, max_step=1e-3)


def rk4_errors(model, params, x0, t_final, dts):
    ref = reference_solution(params, x0, t_final)
    assert ref.success
    errs = []
    for dt in dts:
        r = model.simulate(params, x0=x0, t_final=t_final, dt=dt)
        exact = ref.sol(r.time).T[:, :6]
        scale = np.maximum(np.max(np.abs(exact), axis=0), 1e-3)   # per state, its own size
        errs.append(float(np.max(np.abs(r.states[:, :6] - exact) / scale)))
    return errs, r


@pytest.mark.parametrize("case", ["smooth", "planing", "contact_onset"])
def test_rk4_matches_solve_ivp(model, pp_gain, case):
    x0 = np.zeros(model.nx)
    x0[:4] = {"smooth": [0.05, 0, 0, 0], "planing": [0.0, 3.0, 0, 0],
              "contact_onset": [0.0, 1.9, 0, 0]}[case]
    params = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal"))
    errs, r = rk4_errors(model, params, x0, 0.5, [2e-4, 1e-4])
    planing_time = r.summary["time_in_planing_s"]
    if case == "smooth":
        assert planing_time == 0.0
    else:
        assert planing_time > 0.0
    # RK4 is fourth order on smooth pieces (16x per halving); a crossing of the planing kink
    # lowers it to about second order (docs/performance.md): require at least 1.5.
    order = np.log2(errs[0] / errs[1])
    assert order > (3.5 if case != "contact_onset" else 1.5), errs
    assert errs[1] < (1e-8 if case != "contact_onset" else 1e-6), errs   # relative to size


def test_paper_scenario_ideal_actuators(model, pp_gain):
    """docs/model.md §9's independent check of the first scenario, and issue 5's numbers:
    no planing, |w| < 0.2 m/s, peaks 2.3 deg / 316 deg/s (cavitator), 7.2 deg / 1589 deg/s
    (fin), given to 3-4 digits."""
    r = model.simulate(hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal")),
                       x0=(0.05, 0, 0, 0), t_final=2.0, dt=1e-4)
    s = r.summary
    assert s["time_in_planing_s"] == 0.0
    assert s["peak_abs_w_m_s"] < 0.2
    assert s["delta_c"]["peak_deg"] == pytest.approx(2.3, abs=0.05)
    assert s["delta_c"]["peak_rate_deg_s"] == pytest.approx(316, abs=0.5)
    assert s["delta_f"]["peak_deg"] == pytest.approx(7.2, abs=0.05)
    assert s["delta_f"]["peak_rate_deg_s"] == pytest.approx(1589, abs=0.5)
    assert s["delta_f"]["time_at_rate_limit_s"] > 0.0   # asks for more than 600 deg/s
    # converged in dt: halving the step changes the peaks by far less than their digits
    r2 = model.simulate(hc.Params(K=pp_gain, actuators=hc.Actuators(mode="ideal")),
                        x0=(0.05, 0, 0, 0), t_final=2.0, dt=5e-5)
    assert r2.summary["delta_f"]["peak_rate_deg_s"] == pytest.approx(
        s["delta_f"]["peak_rate_deg_s"], rel=1e-3)


def test_limited_actuators_respect_limits(model, pp_gain):
    p = hc.Params(K=pp_gain)
    try:
        r = model.simulate(p, x0=(0.05, 0, 0, 0), t_final=2.0, dt=1e-4)
    except hc.SimulationDiverged as exc:
        r = exc.partial
    a = p.actuators
    for name in ("delta_c", "delta_f"):
        assert np.max(np.abs(r.signal(name))) <= a.delta_max * (1 + 1e-12)
        assert np.max(np.abs(r.signal(f"{name}_rate"))) <= a.rate_max * (1 + 1e-12)


def test_divergence_is_an_error_naming_time_and_state(model):
    # open loop: the vehicle falls away (gravity, unstable pitch); a tight bound trips early
    with pytest.raises(hc.SimulationDiverged, match=r"diverged at t = [0-9.]+ s .*\|z\|.*z="):
        model.simulate(hc.Params(), x0=(0.0, 0, 0, 0), t_final=2.0, dt=1e-4,
                       bounds={"z": 0.01})
    try:
        model.simulate(hc.Params(), x0=(0.0, 0, 0, 0), t_final=2.0, dt=1e-4, bounds={"z": 0.01})
    except hc.SimulationDiverged as exc:
        assert exc.partial is not None
        assert np.all(np.isfinite(exc.partial.states))
        assert np.all(np.abs(exc.partial.state("z")) <= 0.01)
        assert exc.time_s > exc.partial.time[-1]


def test_nan_is_caught(model, pp_gain):
    x0 = np.zeros(model.nx)
    x0[0] = np.nan
    with pytest.raises(hc.ParameterError, match="x0"):
        model.simulate(hc.Params(K=pp_gain), x0=x0)
    huge = hc.Params(K=np.full((2, 4), 1e6), actuators=hc.Actuators(mode="ideal"))
    with pytest.raises(hc.SimulationDiverged):
        model.simulate(huge, t_final=1.0, dt=1e-4)


def test_named_arrays(model, pp_gain):
    r = model.simulate(hc.Params(K=pp_gain), t_final=0.01, dt=1e-4, record_every=10)
    assert r.time.shape == (11,)
    assert r.z.shape == r.delta_f_rate.shape == r.planing_force.shape == (11,)
    assert r.time[-1] == pytest.approx(0.01)
    with pytest.raises(AttributeError, match="no attribute or named array 'nope'"):
        r.nope


def test_no_lag_mode_applies_the_command(model, pp_gain):
    p = hc.Params(K=pp_gain, actuators=hc.Actuators(mode="no_lag"))
    r = model.simulate(p, t_final=0.2, dt=1e-4)
    K = p.gain
    cmd = r.states[:, :6] @ K.T
    np.testing.assert_allclose(r.signal("delta_c"), cmd[:, 0], rtol=1e-12, atol=1e-15)
    # its rate is d(cmd)/dt, exactly: compare with a finite difference of the trajectory
    fd = np.gradient(r.signal("delta_f"), r.time)
    np.testing.assert_allclose(r.signal("delta_f_rate")[5:-5], fd[5:-5], rtol=1e-3, atol=1e-3)
