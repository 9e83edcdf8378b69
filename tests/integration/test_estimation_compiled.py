"""The compiled sampled loop flying the estimators' controllers (docs/estimation.md §5): the
compiled single run with ``compiled(kf)`` (hssv_ctrl_linear with the kf's pc) against the
Python-hosted sampled loop (the CasADi VM plant and the CasADi controller Function)."""

from __future__ import annotations

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.control.estimation.output_feedback import compiled, output_feedback
from hssv_casadi.control.estimation.sampled_loop import simulate_sampled
from hssv_casadi.model import sensors


def test_compiled_loop_flies_the_kf_as_the_python_loop(model):
    """lqr-rate with the steady-state filter on depth + pitch + gyro at 500 Hz, noise on,
    0.3 s from a 5 cm offset: the compiled run's states equal the Python-hosted loop's to
    1e-9 (two evaluations of the same arithmetic in a different order, C against the CasADi
    VM: rounding, 1e-16 relative per operation, carried by a stable loop over 1,500 ticks and
    amplified by the filter gain |M| <= 1e2 and the command gain |K M| <= 1e2 on the noise)."""
    suite = sensors.SUITES["depth+pitch+q"].with_rate(500.0)
    ctrl = output_feedback("lqr-rate", suite, "kf")
    P = hc.Params()
    ref = simulate_sampled(ctrl, P, x0=(0.05, 0.0, 0.0, 0.0), t_final=0.3, seed=9, run=2)
    got = model.simulate(P, x0=[0.05, 0.0, 0.0, 0.0], t_final=0.3, dt=1e-4, sensors=suite,
                         controller=compiled(ctrl), noise_seed=9, noise_run=2)
    n = min(len(ref.t), got.time.size)
    for i, name in enumerate(("z", "w", "q", "theta", "delta_c", "delta_f")):
        a, b = got.state(name)[:n], ref.x[:n, i]
        assert np.max(np.abs(a - b)) <= 1e-9 * (1.0 + np.max(np.abs(b))), name
    meas = np.column_stack([got.signal(f"meas_{c}") for c in suite.measurement_names()])
    ticks = np.arange(0, n - 1, 20)
    assert np.allclose(meas[ticks], ref.y[:ticks.size], rtol=0, atol=1e-9)


def test_a_law_that_does_not_fit_the_compiled_controller_is_refused():
    """The LADRC's 6 + 3 states exceed hssv_ctrl_linear's NXH_MAX; the tvkf is not affine."""
    suite = sensors.SUITES["depth+pitch+q"]
    with pytest.raises(ParameterError, match="at most 8"):
        compiled(output_feedback("ladrc", suite, "leso"))
    with pytest.raises(ParameterError, match="affine"):
        compiled(output_feedback("lqr-rate", suite, "tvkf"))


def test_mpc_fed_by_the_estimate(model):
    """The RTI MPC fed by the Kalman estimate (depth + pitch + gyro at the MPC's 200 Hz), its
    transom bound tightened by 2 sigma_w: the bound is w_max - 2 sigma_w of the DARE; the run
    (0.4 s from the 5 cm offset, noise, both limits) stays off the cavity wall; the estimate
    of w fed to the MPC is within 5 sigma_w of the true w at every period (Gaussian: 6e-7 a
    period to leave it) once the filter has converged (after 0.1 s, 20 periods)."""
    from hssv_casadi.control.estimation.mpc_estimated import simulate_mpc_estimated
    run = simulate_mpc_estimated(hc.Params(), sensors.SUITES["depth+pitch+q"], k_sigma=2.0,
                                 t_final=0.4, seed=4, model=model)
    sw = run.kalman.std("w")
    assert run.w_max_tightened == pytest.approx(run.w_max - 2 * sw, rel=1e-15)
    assert run.w_max == pytest.approx(0.9 * hc.Params().vehicle.planing_onset_w)
    res = run.result
    assert np.max(np.abs(res.signal("planing_force"))) == 0.0
    spp = 50
    w_true = res.state("w")[::spp][:len(run.estimates)]
    err = np.abs(run.estimates[:, 1] - w_true)
    assert np.all(err[20:] <= 5 * sw), (err.max(), sw)
    assert np.max(err) > 0.0


def test_cli_estimator_flies_and_refuses(capsys):
    """hssv simulate --sensors ... --estimator: the LADRC's leso flies in the Python-hosted
    loop (the summary names the Function); an unobservable suite and --estimator without
    --sensors are one line on stderr and exit 2."""
    import json
    from hssv_casadi.cli import main
    assert main(["simulate", "--controller", "ladrc", "--sensors", "depth,pitch,q",
                 "--sample-rate", "500", "--estimator", "leso", "--t-final", "0.1",
                 "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["sensors"]["controller_function"] == "hssv_ctrl_leso"
    assert main(["simulate", "--controller", "lqr-rate", "--sensors", "pitch", "--estimator",
                 "kf", "--t-final", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "leaves z unobservable" in err[0]
    assert main(["simulate", "--controller", "lqr-rate", "--estimator", "kf",
                 "--t-final", "0.1"]) == 2
    assert "--estimator" in capsys.readouterr().err


def test_sampled_certificate_is_checked_by_simulation_with_noise():
    """pp-slow with its kf on depth + pitch + gyro at 200 Hz: the certificate with both servo
    limits of the sampled output-feedback loop (estimation error in the state) passes its
    numpy re-check (level 1: every inclusion holds at the solver's ellipsoid) and its
    simulation check: 2 starts on 0.99 x its boundary, flown with noise, planing and both
    limits, stay off the wall and end within the certificate's decay plus 5 noise sigmas."""
    from hssv_casadi.analysis.sampled.sampled_certificate import certify_sampled
    from hssv_casadi.control.estimation.certificate_check import check_sampled
    P = hc.Params()
    a = P.actuators
    ctrl = output_feedback("pp-slow", sensors.SUITES["depth+pitch+q"].with_rate(200.0), "kf")
    cert = certify_sampled(ctrl.plant, ctrl.linear, omega=a.omega, delta_max=a.delta_max,
                           rate_max=a.rate_max, w_onset=P.vehicle.planing_onset_w)
    assert cert.residuals["decrease_max_eig_scaled"] < 0
    ic = cert.intercepts()
    assert 0.05 < ic["z"] < 0.41          # below the full-state certificate's 0.409 m
    chk = check_sampled(cert, ctrl, P, n_starts=2, t_final=1.0, seed=2).require()
    assert chk.planing_contacts == 0 and chk.worst_ratio <= 1.0
