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
