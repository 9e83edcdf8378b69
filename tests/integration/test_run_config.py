"""One run configuration (runtime.run_config.RunConfig) for the single run and the batch: the
same run whether its options come as a config or as keyword arguments, overrides on top of a
config, unknown names and bad values refused before any work."""

import dataclasses

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.runtime.run_config import DEFAULT_X0, RunConfig


def test_a_config_and_keywords_fly_the_same_run(model):
    cfg = RunConfig(x0=(0.1, 0.0, 0.0, 0.0), t_final=0.3, record_every=10)
    a = model.simulate(hc.Params(), cfg)
    b = model.simulate(hc.Params(), x0=(0.1, 0.0, 0.0, 0.0), t_final=0.3, record_every=10)
    c = hc.simulate(hc.Params(), cfg, model=model)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.states, c.states)
    d = model.simulate(hc.Params(), cfg, t_final=0.2)          # a keyword overrides the config
    assert d.time[-1] == pytest.approx(0.2) and np.array_equal(d.states, a.states[:d.time.size])


def test_the_defaults_live_in_one_place(model):
    r = model.simulate(hc.Params(actuators=hc.Actuators(mode="ideal")), t_final=0.01)
    assert tuple(r.states[0, :4]) == DEFAULT_X0
    assert r.dt == RunConfig().dt


def test_the_servo_mode_of_a_config(model, batch_model):
    p = hc.Params(K=hc.pole_placement_gain())
    ideal = model.simulate(p, RunConfig(servos="ideal", t_final=0.2))
    same = model.simulate(dataclasses.replace(p, actuators=hc.Actuators(mode="ideal")),
                          t_final=0.2)
    assert np.array_equal(ideal.states, same.states) and ideal.params.actuators.mode == "ideal"
    b = batch_model.run(p, np.array([[0.05, 0, 0, 0]]), RunConfig(servos="ideal", t_final=0.2),
                        settling=False)
    assert np.array_equal(b.x_final[0], ideal.states[-1])
    with pytest.raises(hc.ParameterError, match="servos"):
        batch_model.run(p.to_vector()[None, :], None, servos="ideal")


@pytest.mark.parametrize("kw, match", [
    ({"t_finale": 1.0}, r"run option = 't_finale' .*one of"),
    ({"t_final": True}, r"t_final = True"),
    ({"dt": -1.0}, r"dt = -1\.0"),
    ({"servos": "fast"}, r"servos = 'fast'"),
    ({"cavity_memory": 1}, r"cavity_memory = 1"),
    ({"bounds": [1.0]}, r"bounds = \[1\.0\] .*a dict"),
])
def test_bad_options_are_refused_by_name(kw, match, model):
    with pytest.raises(hc.ParameterError, match=match):
        RunConfig.of(**kw)
    with pytest.raises(hc.ParameterError, match=match):
        model.simulate(hc.Params(), **kw)


def test_a_batch_keeps_no_trajectory(batch_model):
    with pytest.raises(hc.ParameterError, match="record_every"):
        batch_model.run(hc.Params(), None, record_every=10)
    with pytest.raises(hc.ParameterError, match="config"):
        RunConfig.of({"t_final": 1.0})


def test_the_mpc_and_the_sweep_take_the_same_config(model, batch_model):
    from hssv_casadi.control import mpc
    from hssv_casadi.model.profiles import Profile
    from hssv_casadi.sweeps import Grid, Sweep

    opts = mpc.MpcOptions(horizon=5)
    cfg = RunConfig(t_final=0.02, record_every=10)
    a = mpc.simulate_mpc(hc.Params(), opts, cfg, model=model)
    b = mpc.simulate_mpc(hc.Params(), opts, model=model, t_final=0.02, record_every=10)
    assert np.array_equal(a.states, b.states) and a.time.size == 21
    for kw in ({"t0": 0.5}, {"cavity_memory": True}, {"servos": "ideal"},
               {"profile": Profile(speed="0:75,1:80")}):
        with pytest.raises(hc.ParameterError, match=next(iter(kw))):
            mpc.simulate_mpc(hc.Params(), opts, cfg, model=model, **kw)
    sw = Sweep(base=hc.Params(), samples=Grid({"x0.z": [0.05]}), t_final=0.3)
    assert sw.run_config == RunConfig(t_final=0.3)
    assert Sweep(base=hc.Params(), samples=Grid({"x0.z": [0.05]})).run_config == RunConfig()
