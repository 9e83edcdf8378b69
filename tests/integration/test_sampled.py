"""The sampled loop in the compiled engines (docs/sensors.md): the generator in C against numpy,
the sensor model against its Python twin, single run = scalar batch = SIMD batch bit for bit,
chunks, the ideal (default) loop unchanged, the convergence to the continuous loop, refusals."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base.errors import ParameterError
from hssv_casadi.control import controllers
from hssv_casadi.control.mpc.mpc_loop import simulate_mpc
from hssv_casadi.control.sampled import kalman_state_feedback, static_state_feedback
from hssv_casadi.model import noise, sensors
from hssv_casadi.model.functions import build
from hssv_casadi.runtime import sampled

_U64 = ctypes.POINTER(ctypes.c_uint64)


@pytest.fixture(scope="module")
def lqr():
    c = controllers.by_name("lqr-rate")
    return c, c.params(hc.Params())


@pytest.fixture(scope="module")
def kf_setup(lqr):
    c, P = lqr
    suite = sensors.SUITES["depth+pitch+q+accel"].with_rate(500.0)
    return P, suite, kalman_state_feedback(P, c.K, suite)


def test_c_generator_is_numpys_philox_and_the_python_normals(model):
    lib = model._lib
    rng = np.random.default_rng(7)
    for _ in range(20):
        ctr = rng.integers(0, 2**63, 4, dtype=np.int64).astype(np.uint64) * np.uint64(2) \
            + np.uint64(1)
        key = rng.integers(0, 2**63, 2, dtype=np.int64).astype(np.uint64)
        out = np.zeros(4, dtype=np.uint64)
        lib.hssv_philox_block(ctr.ctypes.data_as(_U64), key.ctypes.data_as(_U64),
                              out.ctypes.data_as(_U64))
        g = np.random.Philox(key=key)
        st = g.state
        st["state"]["counter"] = ctr - np.array([1, 0, 0, 0], dtype=np.uint64)
        g.state = st
        np.testing.assert_array_equal(out, g.random_raw(4))
    f = lib.hssv_noise_normals
    f.argtypes = [ctypes.c_uint64] * 3 + [ctypes.c_long, ctypes.c_uint64, ctypes.c_uint64,
                                          ctypes.POINTER(ctypes.c_double)]
    n = 5000
    c_out = np.zeros((n, 4))
    f(2**64 - 3, 12345, 2**40, n, 4, 1, c_out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)))
    py = noise.normals(2**64 - 3, 12345, np.arange(n, dtype=np.uint64) + np.uint64(2**40), 4,
                       stream=1)
    assert c_out.tobytes() == py.tobytes()      # identical doubles


def test_ideal_sensors_are_todays_loop(model, batch_model, pp_gain):
    """The default (no sensors, no sampled controller) is the loop of the graph's step: the
    compiled run equals, bit for bit, hssv_step evaluated by CasADi step after step (the
    sampled machinery is not entered: no extra signals), and the batch engines equal it."""
    P = hc.Params(K=pp_gain)
    res = model.simulate(P, t_final=0.01, dt=1e-4)
    assert res.aux is None
    step, p = build()["hssv_step"], P.to_vector()
    x = res.states[0]
    for k in range(res.time.size - 1):
        x = np.array(step(x, k * 1e-4, 1e-4, p)[0]).ravel()
        assert x.tobytes() == res.states[k + 1].tobytes(), f"step {k}"
    for engine in ("scalar", "simd"):
        b = batch_model.run(P, res.states[0][:4], t_final=0.01, dt=1e-4, engine=engine)
        assert b.x_final[0].tobytes() == res.states[-1].tobytes()
        assert b.sampled is None


def test_noisy_sampled_run_single_scalar_simd_and_chunks(model, batch_model, kf_setup):
    P, suite, kf = kf_setup
    rng = np.random.default_rng(1)
    x0 = rng.normal(size=(9, 4)) * [0.05, 0.2, 0.1, 0.01]
    kw = dict(t_final=0.2, dt=1e-4, sensors=suite, controller=kf, noise_seed=11,
              noise_run=40)
    a = batch_model.run(P, x0, engine="scalar", **kw)
    b = batch_model.run(P, x0, engine="simd", **kw)
    assert a.raw.tobytes() == b.raw.tobytes() and a.x_final.tobytes() == b.x_final.tobytes()
    # a chunk of the same sweep (its first run index) gives the same numbers
    c = batch_model.run(P, x0[4:], engine="simd", **{**kw, "noise_run": 44})
    assert c.raw.tobytes() == b.raw[4:].tobytes()
    for i in (0, 6):
        r = model.simulate(P, x0=x0[i], **{**kw, "noise_run": 40 + i})
        assert r.states[-1].tobytes() == b.x_final[i].tobytes()
    t = b.trajectory(6)
    assert t.states[-1].tobytes() == b.x_final[6].tobytes()
    # the noise is really there: another seed moves the final state
    d = batch_model.run(P, x0, engine="simd", **{**kw, "noise_seed": 12})
    assert not np.array_equal(d.x_final, b.x_final)


def test_sensor_model_equals_its_python_twin(model, lqr):
    """Depth, pitch, gyro with noise, bias instability, random walk, quantisation, a delay and
    a decimation: the measurement the C loop records at each tick is, bit for bit, the Python
    twin's (runtime.sampled.measure) applied to the recorded states."""
    c, P = lqr
    suite = sensors.suite("depth,pitch,q", rate_hz=1000.0,
                          depth={"delay": 2, "decimation": 3},
                          pitch={"random_walk": 1e-3, "quantum": 1e-4},
                          q={"bias_instability": 1e-3, "bias_time": 0.05, "delay": 1})
    kf = kalman_state_feedback(P, c.K, suite)
    dt = 1e-4
    r = model.simulate(P, t_final=0.1, dt=dt, sensors=suite, controller=kf, noise_seed=3,
                       noise_run=8)
    nsub = 10
    ticks = np.arange(0, r.time.size, nsub)
    y_true = np.zeros((ticks.size, len(sensors.CHANNELS)))
    for name, state in (("depth", "z"), ("pitch", "theta"), ("q", "q")):
        y_true[:, sensors.CHANNELS.index(name)] = r.state(state)[ticks]
    consts = sampled.channel_constants(suite, nsub * dt)
    twin = sampled.measure(consts, 3, 8, y_true)
    got = np.column_stack([r.signal(f"meas_{n}")[ticks] for n in suite.measurement_names()])
    assert got.tobytes() == twin.tobytes()
    assert r.unit("meas_q") == "rad/s" and r.unit("xhat_e_w") == "m/s"


def test_sampled_loop_converges_to_the_continuous_loop(model, lqr):
    """The full-state law sampled and held (noise-free suite with the reference channel w)
    approaches the continuous loop at first order in the period: the zero-order hold delays
    the command by Ts/2 on average, so the error scales with the period: the ratio of two
    errors is the ratio of the periods (0.5, then 0.4) up to an O(Ts) remainder, bounded here
    by +-10 % of it (seen: 0.48 and 0.39)."""
    c, P = lqr
    ref = model.simulate(P, t_final=0.5, dt=1e-4)
    err = []
    for rate in (1000.0, 2000.0, 5000.0):
        full = sensors.suite("depth,w,q,pitch,delta_c,delta_f", rate_hz=rate).ideal()
        r = model.simulate(P, t_final=0.5, dt=1e-4, sensors=full,
                           controller=static_state_feedback(c.K, full))
        err.append(np.max(np.abs(r.z - ref.z)))
    for ratio, (e0, e1) in zip((0.5, 0.4), zip(err, err[1:])):
        assert 0.9 * ratio < e1 / e0 < 1.1 * ratio, err


def test_refusals_name_the_field(model, lqr, kf_setup):
    c, P = lqr
    _, suite, kf = kf_setup
    with pytest.raises(ParameterError, match="controller"):
        hc.simulate(P, model=model, sensors=suite)
    with pytest.raises(ParameterError, match="sample rate"):
        model.simulate(P, t_final=0.3, dt=3e-4, sensors=suite, controller=kf)
    with pytest.raises(ParameterError, match="controller.rate_hz"):
        model.simulate(P, t_final=0.1, sensors=suite.with_rate(1000.0), controller=kf)
    with pytest.raises(ParameterError, match="cavity_memory"):
        model.simulate(P, t_final=0.1, sensors=suite, controller=kf, cavity_memory=True)
    with pytest.raises(ParameterError, match="sensors"):
        simulate_mpc(P, model=model, sensors=suite, controller=kf)
    # a gyro alone leaves the depth unobservable: refused naming the state
    with pytest.raises(ParameterError, match="unobservable: z"):
        kalman_state_feedback(P, c.K, sensors.suite("q", rate_hz=500.0))


def test_cli_and_scenario_table(tmp_path, capsys, model, lqr):
    """``hssv simulate --sensors ... --sample-rate ... --noise-seed ...`` and a scenario file's
    ``[sensors]`` table fly the same sampled run as the API (same final depth, bit for bit);
    a bad table is one line naming the file and the field (exit 2)."""
    import json

    from hssv_casadi.cli import main

    c, P = lqr
    assert main(["simulate", "--controller", "lqr-rate", "--sensors", "depth,pitch,q",
                 "--sample-rate", "500", "--noise-seed", "3", "--t-final", "0.2",
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["sensors"]["channels"] == ["depth", "pitch", "q"]
    suite = sensors.suite("depth,pitch,q", rate_hz=500.0)
    # the CLI flies control/estimation's steady-state Kalman filter, compiled (the one filter
    # of `--sensors` with or without `--estimator kf`, and of a sweep's [sensors])
    from hssv_casadi.control.controllers import Controller
    from hssv_casadi.control.estimation.output_feedback import compiled, output_feedback

    kf = compiled(output_feedback(Controller.of_params(P), suite, "kf", P))
    r = model.simulate(P, t_final=0.2, sensors=suite, controller=kf, noise_seed=3)
    assert summary["final_depth_m"] == float(r.z[-1])
    assert main(["simulate", "--controller", "lqr-rate", "--sensors", "depth,pitch,q",
                 "--sample-rate", "500", "--noise-seed", "3", "--t-final", "0.2",
                 "--estimator", "kf", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["final_depth_m"] == float(r.z[-1])
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\ncontroller = "lqr-rate"\nt_final = 0.2\n'
                 '[sensors]\nchannels = "depth,pitch,q"\nrate_hz = 500\nnoise_seed = 3\n')
    assert main(["simulate", "--scenario", str(f), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["final_depth_m"] == float(r.z[-1])
    f.write_text('name = "s"\ncontroller = "lqr-rate"\n[sensors]\nchannels = "depth"\n'
                 '[sensors.depth]\nnoise_density = -1.0\n')
    assert main(["simulate", "--scenario", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "s.toml: sensors.depth.noise_density" in err[0]


def test_sweep_with_sensors_is_reproducible_across_chunks(tmp_path, batch_model, kf_setup):
    """A sampled sweep: sample i's noise is keyed by its global index, so chunks of 2 and one
    chunk of 6 give the same bits, and those of the batch run of the same samples."""
    from hssv_casadi.model.profiles import Profile
    from hssv_casadi.sweeps import Grid, Sweep, run_sweep

    P, suite, kf = kf_setup
    zs = [0.02, 0.04, 0.06, 0.08, 0.10, 0.12]
    res = []
    for chunk in (2, 6):
        sw = Sweep(base=P, samples=Grid({"x0.z": zs}), t_final=0.1, chunk_size=chunk,
                   sensors=suite, controller=kf, noise_seed=9, settling=False)
        res.append(run_sweep(sw, tmp_path / f"c{chunk}", progress=False))
    assert res[0].x_final.tobytes() == res[1].x_final.tobytes()
    x0 = np.array([[z, 0.0, 0.0, 0.0] for z in zs])
    b = batch_model.run(P, x0, t_final=0.1, sensors=suite, controller=kf, noise_seed=9,
                        settling=False)
    assert res[0].x_final.tobytes() == b.x_final.tobytes()
    with pytest.raises(ParameterError, match="Sweep.sensors"):
        Sweep(base=P, samples=Grid({"x0.z": zs}), sensors=suite, controller=kf,
              profile=Profile(speed="0:75,1:80"))
