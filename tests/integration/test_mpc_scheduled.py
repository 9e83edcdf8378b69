"""The MPC along a profile (hssv_casadi.control.mpc.mpc_scheduled, docs/envelope.md §2): a constant
profile is the plain MPC; along a speed change the scheduled prediction model is the plant's
(nothing for the disturbance estimate to absorb) while the first point's is not; refusals."""

from __future__ import annotations

import json

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import mpc
from hssv_casadi.control.mpc.mpc_scheduled import make_scheduled_controller, simulate_mpc_profile
from hssv_casadi.model.profiles import Profile

LIMITED = hc.Params(actuators=hc.Actuators(mode="limited"))


def test_a_constant_profile_is_the_plain_mpc():
    """The parametric QP with the OCP's own numbers, the profile loop on a constant table:
    the plain MPC's run (the linear cost is formed in numpy instead of the graph: rounding)."""
    x0 = np.zeros(9)
    x0[0] = 0.05
    c = make_scheduled_controller(LIMITED, Profile(speed="0:75,1:75"), schedule="grid")
    x0[4:6] = c.x_t[4:6]
    a = simulate_mpc_profile(c, x0=x0, t_final=0.3)
    b = mpc.simulate_mpc(LIMITED, mpc.MpcOptions(), x0=x0, t_final=0.3)
    assert a.states.shape == b.states.shape
    np.testing.assert_allclose(a.states, b.states, rtol=0, atol=1e-9)
    assert a.extra["mpc"]["failed_solves"] == 0


def test_scheduled_prediction_follows_the_speed():
    """Decelerating 100 -> 80 m/s in 1 s: the scheduled MPC predicts with the plant's own
    (V, sigma) at every solve, so once V stops (at a grid node) its disturbance estimate is
    back near zero and the depth held to tens of micrometres (measured 39 um: the prediction
    is held over the horizon and the trim interpolated on the grid while V moves); the
    100 m/s MPC flown unchanged holds the depth only through a large estimate (5.5 m/s^2 on
    w': its trim and model are the 100 m/s ones)."""
    prof = Profile(speed="0:100,1:80")
    out = {}
    for sch in ("grid", "none"):
        c = make_scheduled_controller(LIMITED, prof, schedule=sch)
        r = simulate_mpc_profile(c, t_final=1.2, record_every=10)
        out[sch] = (np.abs(r.z).max(), np.abs(r.extra["mpc"]["final_disturbance_estimate"]))
        assert r.extra["mpc"]["failed_solves"] == 0 and r.extra["mpc"]["schedule"] == sch
    assert out["grid"][0] < 1e-4 and out["grid"][1].max() < 1e-5
    assert out["none"][1].max() > 1.0 and out["none"][0] > out["grid"][0]


@pytest.mark.parametrize("kw, word", [
    (dict(options=mpc.MpcOptions(cascade=True)), "mpc cascade"),
    (dict(options=mpc.MpcOptions(solver="ipopt")), "mpc solver"),
    (dict(schedule="lpv"), "schedule"),
])
def test_refusals(kw, word):
    with pytest.raises(hc.ParameterError) as exc:
        make_scheduled_controller(LIMITED, Profile(speed="0:70,1:80"), **kw)
    assert word in str(exc.value)


def test_cli_mpc_along_a_profile(capsys):
    from hssv_casadi.cli import main
    rc = main(["simulate", "--controller", "mpc", "--speed-profile", "0:60,0.5:70",
               "--depth-profile", "0:0,0.5:0.2", "--schedule", "grid", "--t-final", "1",
               "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["profile"]["schedule"] == "grid" and s["mpc"]["schedule"] == "grid"
    assert s["mpc"]["failed_solves"] == 0 and s["mpc"]["solves"] == 200
    assert s["final_depth_setpoint_m"] == pytest.approx(0.2, abs=1e-12)
    assert s["diverged_at_s"] is None
    # the cascade has no scheduled form: refused by name, one line, exit 2
    rc = main(["simulate", "--controller", "mpc-cascade", "--speed-profile", "0:60,0.5:70",
               "--t-final", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "cascade" in err[0]


def test_mpc_frozen_at_75():
    from hssv_casadi.control.mpc import mpc_scheduled as ms
    prof = Profile(speed="0:50,5:100")
    ctl = make_scheduled_controller(LIMITED, prof, schedule="none", frozen_at=75.0)
    d0, d1 = ctl.at(0.0), ctl.at(4.0)
    assert d0["p"][ms._I_V] == 75.0 and d1["p"][ms._I_V] == 75.0   # held, not the profile's
    first = make_scheduled_controller(LIMITED, prof, schedule="none")
    assert first.at(4.0)["p"][ms._I_V] == 50.0
    assert not np.allclose(d0["u_trim0"], first.at(0.0)["u_trim0"])  # the trim of 75 m/s
    with pytest.raises(hc.ParameterError, match="frozen_at"):
        make_scheduled_controller(LIMITED, prof, schedule="grid", frozen_at=75.0)
    with pytest.raises(hc.ParameterError, match="frozen_at"):
        make_scheduled_controller(LIMITED, prof, schedule="none", frozen_at=-1.0)


def test_scheduled_loop_refuses_what_the_plain_loop_refuses():
    # one period loop for both (mpc.loop.run_periods): a dt the servo cannot follow
    # (omega dt = 300 x 5e-3 > 1) is refused by name before any step, as the plain MPC does
    prof = Profile(speed="0:60,0.5:70")
    ctl = make_scheduled_controller(LIMITED, prof)
    with pytest.raises(hc.ParameterError, match="dt"):
        simulate_mpc_profile(ctl, t_final=0.1, dt=5e-3)
    with pytest.raises(hc.ParameterError, match="dt"):
        mpc.simulate_mpc(LIMITED, t_final=0.1, dt=5e-3)
