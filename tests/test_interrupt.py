"""Ctrl-C reaches a long compiled run within a bounded time: the single run is cut into
slices (bitwise the results of one C call), the batch polls a stop flag."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.runtime import library as runtime


@pytest.mark.parametrize("slice_steps", [1, 7, 64, 1000])
@pytest.mark.parametrize("record_every", [1, 4, 10])
def test_slices_are_bitwise_one_call(model, pp_gain, monkeypatch, slice_steps, record_every):
    p = hc.Params(K=pp_gain, ladrc=hc.Ladrc(enabled=True, output_row=(1, 0, 0, 0, 0, 0)),
                  reference=hc.Reference(step=0.01, sin_amp=0.002, sin_omega=3.0),
                  disturbance=hc.Disturbance(amplitude=5.0, start=0.05, width=0.02))
    kw = dict(t_final=0.3, dt=1e-4, record_every=record_every, t0=0.1)
    monkeypatch.setattr(runtime, "SLICE_STEPS", 10**9)
    one = model.simulate(p, **kw)
    monkeypatch.setattr(runtime, "SLICE_STEPS", slice_steps)
    sliced = model.simulate(p, **kw)
    assert one.states.shape == sliced.states.shape == (2000 // record_every + 1, len(one.state_names))
    assert np.array_equal(one.states, sliced.states)
    assert np.array_equal(one.signals, sliced.signals)
    assert np.array_equal(one.time, sliced.time)


def test_sliced_divergence_is_the_same(model, monkeypatch):
    p = hc.Params(K=[[0, 0, 0, 0], [-50.0, 0, 0, 0]], actuators=hc.Actuators(mode="ideal"))
    outs = []
    for s in (10**9, 5):
        monkeypatch.setattr(runtime, "SLICE_STEPS", s)
        with pytest.raises(hc.SimulationDiverged) as e:
            model.simulate(p, t_final=20.0, dt=1e-3, record_every=2)
        outs.append(e.value)
    a, b = outs
    assert a.time_s == b.time_s and a.state == b.state
    assert np.array_equal(a.partial.states, b.partial.states)


def _interrupt_after(code: str, wait_s: float = 1.5):
    """Run ``code`` in a child, send SIGINT after wait_s, return (seconds to exit, result)."""
    proc = subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()          # "started": the long call is about to run
        assert line.strip() == "started", proc.stderr.read()
        time.sleep(wait_s)
        assert proc.poll() is None, "the run ended before it was interrupted"
        t = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        return time.perf_counter() - t, proc.returncode, out, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


HEADER = """
    import sys, hssv_casadi as hc
    from hssv_casadi.runtime.batch import load_batch
    from hssv_casadi.controllers import pole_placement_gain
    # a closed loop that stays bounded for the whole horizon
    P = hc.Params(K=pole_placement_gain(method="YT"), actuators=hc.Actuators(mode="ideal"))
    print("started", flush=True)
    try:
"""
FOOTER = """
    except KeyboardInterrupt:
        print("interrupted", flush=True)
        sys.exit(130)
    print("finished", flush=True)
"""


def test_ctrl_c_stops_a_long_single_run():
    # 10^8 steps (minutes); Ctrl-C must end it between two slices
    dt, code, out, err = _interrupt_after(HEADER + """
        hc.load_compiled().simulate(P, t_final=1e4, dt=1e-4, record_every=10**6)
    """ + FOOTER)
    assert code == 130 and "interrupted" in out, (code, out, err[-2000:])
    assert dt < 10.0   # one slice is ~0.1 s; generous for a loaded 2-core machine


@pytest.mark.parametrize("engine", ["scalar", "auto"])
def test_ctrl_c_stops_a_long_batch(engine):
    dt, code, out, err = _interrupt_after(HEADER + f"""
        load_batch().run([P] * 4, t_final=1e4, dt=1e-4, threads=2,
                         engine={engine!r})
    """ + FOOTER)
    assert code == 130 and "interrupted" in out, (code, out, err[-2000:])
    assert dt < 10.0
