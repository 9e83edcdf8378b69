"""`hssv export-fmu` (docs/fmu.md): the FMUs FMPy validates and simulates, against the
compiled simulator's trajectories.

Tolerances. The FMI 2.0 FMUs call, inside fmi2DoStep, the generated RK4 step of the
simulator (the closed loop: the same CasADi Functions, hence the same C; the plant: the same
expressions of the plant and servos) on the same values (time t0 + k dt, the same dt, the
same derived coefficients), compiled with -ffp-contract=off as the simulator is: every
operation is the same IEEE operation on the same operands, so the trajectories are compared
for exact equality, not within a tolerance. The FMI 3.0 model-exchange plant is integrated by
FMPy's CVode, another method: it is compared with the simulator's switch-located RK4 within
that RK4's own error (Richardson: dt against dt/2) and CVode's (see the test).
"""

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

import hssv_casadi as hc
from hssv_casadi.base import vectors as layout
from hssv_casadi.base.errors import SimulationDiverged
from hssv_casadi.cli import main
from hssv_casadi.control import controllers
from hssv_casadi.flight.fmu import SIGNAL_OUTPUT_NAMES
from hssv_casadi.model.functions import PLANT_SIGNALS

#: The default export: the recommended design (depth LADRC), limited servos, z0 = 5 cm.
X0 = (0.05, 0.0, 0.0, 0.0)
CL_STATES = layout.cl_states(2)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu")
    assert main(["export-fmu", "--out", str(out)]) == 0
    return {"plant": str(out / "hssv_plant.fmu"), "cl": str(out / "hssv_closed_loop.fmu"),
            "me": str(out / "hssv_plant_me.fmu"), "cl_me": str(out / "hssv_closed_loop_me.fmu")}


def test_fmpy_validates_every_fmu(fmus):
    for path in fmus.values():
        assert validate_fmu(path) == [], path


def _cl_columns(result, rows=slice(None)):
    """The closed loop's states and signals of a SimResult, by FMU output name."""
    out = {s: result.state(s)[rows] for s in CL_STATES}
    for i, s in enumerate(layout.SIGNALS):
        out[SIGNAL_OUTPUT_NAMES.get(s, s)] = result.signals[rows, i]
    return out


def test_closed_loop_fmu_is_the_compiled_simulator_bit_for_bit(fmus):
    r = simulate_fmu(fmus["cl"], stop_time=0.5, output_interval=1e-3)
    params = controllers.by_name("ladrc").params(hc.Params())
    ref = _cl_columns(hc.simulate(params, x0=X0, t_final=0.5, record_every=10))
    assert len(r) == 501
    np.testing.assert_array_equal(r["time"], np.arange(501) * 1e-3)
    for name, col in ref.items():
        np.testing.assert_array_equal(r[name], col, err_msg=name)
    # the LADRC holds the depth within the limits: a real loop, not zeros compared with zeros
    assert abs(r["z"][-1]) < 0.3 * X0[0] and np.max(np.abs(r["delta_f_applied"])) > 0.05
    # the communication step does not move the RK4 grid: 5 ms steps give the same rows
    coarse = simulate_fmu(fmus["cl"], stop_time=0.5, output_interval=5e-3)
    for name in ("z", "zhat3", "planing_force"):
        np.testing.assert_array_equal(coarse[name], ref[name][::5], err_msg=name)


def test_closed_loop_fmu_flies_another_design_from_its_parameters(fmus):
    """The raw parameters are the FMU's: the paper's pole placement, set as start values,
    flies as the simulator flies it (bit for bit), and diverges with the servo limits where
    the simulator does, as an fmi2Error naming the time and the state."""
    pp = controllers.by_name("pp").params(hc.Params())
    start = dict(zip(layout.param_names(), map(float, pp.to_vector())))
    r = simulate_fmu(fmus["cl"], stop_time=0.25, output_interval=1e-3, start_values=start)
    ref = _cl_columns(hc.simulate(pp, x0=X0, t_final=0.25, record_every=10))
    for name, col in ref.items():
        np.testing.assert_array_equal(r[name], col, err_msg=name)
    with pytest.raises(SimulationDiverged) as sim:
        hc.simulate(pp, x0=X0, t_final=0.5)
    log = []
    with pytest.raises(Exception, match="fmi2DoStep"):
        simulate_fmu(fmus["cl"], stop_time=0.5, output_interval=1e-3, start_values=start,
                     logger=lambda env, name, status, cat, msg: log.append(msg.decode()))
    assert any(f"diverged at t = {sim.value.time_s:.6g} s" in m for m in log), log


def test_closed_loop_fmu_refuses_a_step_off_its_grid(fmus):
    log = []
    with pytest.raises(Exception, match="fmi2DoStep"):
        simulate_fmu(fmus["cl"], stop_time=0.01, output_interval=1.5e-4,
                     logger=lambda env, name, status, cat, msg: log.append(msg.decode()))
    assert any("not a whole number of RK4 steps" in m for m in log), log


@pytest.mark.parametrize("name, value, match", [
    ("V", -75.0, "parameter V = -75 is not allowed: expected a number > 0"),
    ("sigma", 0.7, "parameter sigma = 0.69999999999999996 is not allowed: expected sigma < 0.64"),
    ("R", 0.5, "the body does not fit its cavity"),
    ("limits_on", 0.5, "parameter limits_on = 0.5 is not allowed: expected 0 or 1"),
    ("x0_w", 2e3, "the initial state x0_w = 2000 is beyond its bound 1000"),
])
def test_closed_loop_fmu_refuses_the_parameters_simulate_refuses(fmus, name, value, match):
    """A value an importer sets that the Python paths refuse (check_vectors; a start beyond
    the bounds: diverged at t0) is refused at fmi2ExitInitializationMode, named, before any
    step."""
    params = controllers.by_name("ladrc").params(hc.Params())
    if name.startswith("x0_"):   # simulate: diverged at t0
        with pytest.raises(SimulationDiverged):
            hc.simulate(params, x0=(0.0, value, 0.0, 0.0), t_final=0.01)
    else:
        p = params.to_vector()
        p[layout.param_names().index(name)] = value
        with pytest.raises(hc.ParameterError):
            hc.model.params.check_vectors(p[None, :])
    log = []
    with pytest.raises(Exception, match="fmi2ExitInitializationMode"):
        simulate_fmu(fmus["cl"], stop_time=0.01, output_interval=1e-3, start_values={name: value},
                     logger=lambda env, n, status, cat, msg: log.append(msg.decode()))
    assert any(match in m for m in log), log


def test_plant_fmu_is_the_simulators_plant_and_servos_with_both_limits(fmus):
    """The plant FMU under a fin command of +0.5 rad then -0.5 rad (beyond the 20 deg limit,
    and a jump the 600 deg/s rate limit slews) against the simulator's loop with K = 0, the
    LADRC off and the command as its feed-forward, in two segments: bit for bit."""
    t_switch, t_end = 0.05, 0.15
    sig = np.array([(0.0, 0.0, 0.5, 0.0), (t_switch, 0.0, 0.5, 0.0),
                    (t_switch, 0.0, -0.5, 0.0), (t_end, 0.0, -0.5, 0.0)],
                   dtype=[("time", float), ("delta_c_cmd", float), ("delta_f_cmd", float),
                          ("d_w", float)])
    r = simulate_fmu(fmus["plant"], stop_time=t_end, output_interval=1e-3, input=sig)
    first = hc.simulate(hc.Params(delta_ff=(0.0, 0.5)), x0=X0, t_final=t_switch,
                        record_every=10)
    x_switch = [first.state(s)[-1] for s in CL_STATES]
    second = hc.simulate(hc.Params(delta_ff=(0.0, -0.5)), x0=x_switch, t0=t_switch,
                         t_final=t_end, record_every=10)
    k = int(round(t_switch / 1e-3))
    assert len(r) == int(round(t_end / 1e-3)) + 1
    for s in layout.FEEDBACK_STATES:
        np.testing.assert_array_equal(r[s], np.concatenate([first.state(s), second.state(s)[1:]]),
                                      err_msg=s)
    for s in PLANT_SIGNALS:
        i = layout.SIGNALS.index(s)
        # the row at the switch: the outputs after the step to it, before the new command
        np.testing.assert_array_equal(
            r[s], np.concatenate([first.signals[:, i], second.signals[1:, i]]), err_msg=s)
    a = hc.Actuators()
    # the angle limit clips the target: the servo lags up to it (0.5 rad unclipped; within
    # 1e-4 rad of the limit at the switch, its e^(-300 t) approach) and never beyond ...
    assert np.max(np.abs(r["delta_f"])) <= a.delta_max
    assert a.delta_max - 1e-4 < r["delta_f"][k] and r["delta_f"][-1] < 0
    # ... and the rate limit holds the slews at 600 deg/s exactly
    assert np.max(np.abs(r["delta_f_rate"])) == a.rate_max
    assert np.sum(np.abs(r["delta_f_rate"]) == a.rate_max) > 40


def test_me_plant_fmu_within_the_two_integrators_errors(fmus):
    """FMI 3.0 model exchange (CasADi's exporter), integrated by FMPy's CVode at rtol 1e-12,
    against the simulator's switch-located RK4 (order 4 across the limits' corners) at
    dt = 1e-4 s. Their difference is at most the two methods' errors: RK4's, estimated by
    Richardson from the run at dt/2 (|x_dt - x_dt/2| ~ 15/16 of x_dt's error; a factor 2 covers
    the estimate's spread before the asymptotic regime), and CVode's (1e-9 of the state's
    scale: three orders above its rtol, for its error's growth along the run)."""
    cmd = (0.0, 0.5)
    r = simulate_fmu(fmus["me"], stop_time=0.15, output_interval=1e-3, relative_tolerance=1e-12,
                     start_values={"delta_c_cmd": cmd[0], "delta_f_cmd": cmd[1]},
                     output=list(layout.FEEDBACK_STATES))
    p = hc.Params(delta_ff=cmd)
    a = hc.simulate(p, x0=(0, 0, 0, 0), t_final=0.15, record_every=10, locate_switches=True)
    b = hc.simulate(p, x0=(0, 0, 0, 0), t_final=0.15, dt=5e-5, record_every=20,
                    locate_switches=True)
    for s in layout.FEEDBACK_STATES:
        rk4 = np.max(np.abs(a.state(s) - b.state(s)))
        tol = 2.0 * rk4 + 1e-9 * np.max(np.abs(a.state(s)))
        assert np.max(np.abs(r[s] - a.state(s))) <= tol, s
    assert np.max(np.abs(r["z"] - a.z)) < 2e-8   # metres: the 6e-7 m of the prototype
    # its parameters are constants (CasADi's wrapper would check nothing of a value set)
    with pytest.raises(Exception, match="could not be set: V"):
        simulate_fmu(fmus["me"], stop_time=0.01, start_values={"V": -75.0})


def test_me_closed_loop_fmu_within_the_two_integrators_errors(fmus):
    """The closed loop as FMI 3.0 model exchange (the simulator's graph hssv_cl_rhs through
    CasADi's exporter), CVode at rtol 1e-12, against the switch-located RK4: the tolerance of
    the plant's test, for the same reasons."""
    params = controllers.by_name("ladrc").params(hc.Params())
    r = simulate_fmu(fmus["cl_me"], stop_time=0.5, output_interval=1e-3, relative_tolerance=1e-12,
                     output=list(CL_STATES))
    a = hc.simulate(params, x0=X0, t_final=0.5, record_every=10, locate_switches=True)
    b = hc.simulate(params, x0=X0, t_final=0.5, dt=5e-5, record_every=20, locate_switches=True)
    for s in CL_STATES:
        tol = 2.0 * np.max(np.abs(a.state(s) - b.state(s))) + 1e-9 * np.max(np.abs(a.state(s)))
        assert np.max(np.abs(r[s] - a.state(s))) <= tol, s
    assert np.max(np.abs(r["z"] - a.z)) < 1e-10 and abs(r["z"][-1]) < 0.3 * X0[0]


def test_export_fmu_refuses_before_any_work(tmp_path, capsys):
    for argv, match in ((["--dt", "0.1"], "fastest mode"),
                        (["--kind", "plant", "--controller", "open-loop", "--actuators",
                          "no_lag"], "plant FMU")):
        assert main(["export-fmu", "--out", str(tmp_path / "x"), *argv]) == 2
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1, err
    assert not (tmp_path / "x").exists()


def test_plant_fmu_disturbance_input_is_the_simulators_pulse(fmus):
    """The plant's d_w input held at 2 m/s^2 (and a cavitator command) is the simulator's
    disturbance pulse of that amplitude over the whole run (the same value added to w' at
    every stage) with the command as feed-forward: bit for bit."""
    r = simulate_fmu(fmus["plant"], stop_time=0.1, output_interval=1e-3,
                     start_values={"d_w": 2.0, "delta_c_cmd": -0.05})
    ref = hc.simulate(hc.Params(delta_ff=(-0.05, 0.0), disturbance=hc.Disturbance(
        amplitude=2.0, start=0.0, width=1.0)), x0=X0, t_final=0.1, record_every=10)
    for s in layout.FEEDBACK_STATES:
        np.testing.assert_array_equal(r[s], ref.state(s), err_msg=s)
    calm = hc.simulate(hc.Params(delta_ff=(-0.05, 0.0)), x0=X0, t_final=0.1, record_every=10)
    assert abs(r["w"][-1] - calm.w[-1]) > 0.1   # the push changes the run (the planing force answers it)


def test_plant_fmu_outputs_follow_a_new_input_and_reset_starts_afresh(fmus, tmp_path):
    """Through FMPy's low-level FMU2Slave: an output that depends on an input (the rate
    demand omega (clip(cmd) - delta)) is computed again after the input is set; a fixed
    parameter set after initialization is refused; fmi2Reset flies the same run again."""
    from ctypes import byref
    from fmpy import calloc, extract, free, read_model_description
    from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
    from fmpy.logging import addLoggerProxy
    md = read_model_description(fmus["plant"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmus["plant"], str(tmp_path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
    # FMPy's logger proxy keeps the last logger registered (simulate_fmu's of the tests above,
    # gone with them): register a live one, as simulate_fmu does
    log = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(
        lambda env, name, status, cat, msg: log.append(msg.decode()))
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(callbacks))
    fmu.instantiate(callbacks=callbacks)
    a = hc.Actuators()

    def run():
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([vr["delta_f_cmd"]], [0.5])
        for n in range(20):
            fmu.doStep(currentCommunicationPoint=n * 1e-3, communicationStepSize=1e-3)
        return fmu.getReal([vr[s] for s in layout.FEEDBACK_STATES])

    first = run()
    fmu.setReal([vr["delta_f_cmd"]], [0.1])
    demand, delta_f = fmu.getReal([vr["delta_f_rate_demand"], vr["delta_f"]])
    assert demand == a.omega * (0.1 - delta_f)      # one subtraction, one product: exact
    with pytest.raises(Exception):
        fmu.setReal([vr["V"]], [80.0])
    assert "fixed parameter: set before initialization" in log[-1], log
    fmu.reset()
    assert run() == first
    fmu.terminate()
    fmu.freeInstance()
