"""Ctrl-C reaches a long compiled run within a bounded time: the plain single run is cut into
slices (bitwise the results of one C call); the batch and the profile, memory and located
loops poll a stop flag (bitwise the plain call)."""

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.runtime import library as runtime
from conftest import sigint_as_a_terminal_sends_it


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
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_as_a_terminal_sends_it)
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


@pytest.mark.parametrize("options", ["locate_switches=True",
                                     "locate_switches=True, engine='scalar'",
                                     "cavity_memory=True, profile=Profile(speed='0:60,1:90')"],
                         ids=["located", "located_scalar", "profile_memory"])
def test_ctrl_c_stops_a_long_envelope_batch(options):
    # the batch's located and profile-memory loops poll hssv_batch_stop as the others do
    dt, code, out, err = _interrupt_after(HEADER.replace(
        "import sys, hssv_casadi as hc",
        "import sys, hssv_casadi as hc\n    from hssv_casadi.profiles import Profile") + f"""
        load_batch().run([P] * 4, t_final=1e4, dt=1e-4, threads=2, {options})
    """ + FOOTER)
    assert code == 130 and "interrupted" in out, (code, out, err[-2000:])
    assert dt < 10.0


# ---- the profile, memory and located loops: one C call that polls hssv_run_stop -----------

from hssv_casadi.profiles import Profile  # noqa: E402

LOOPS = {
    "profile": dict(profile=Profile(speed="0:60,0.2:90", sigma="0:0.03,0.2:0.034")),
    "profile_memory": dict(profile=Profile(speed="0:60,0.2:90"), cavity_memory=True),
    "memory": dict(cavity_memory=True),
    "located": dict(locate_switches=True),
    "located_memory": dict(locate_switches=True, cavity_memory=True),
}


def _in_thread(fn):
    """fn() in a worker thread: there the C loop is a plain call (no helper thread, no flag
    handling), the reference for the interruptible path of the main thread."""
    import threading
    out = []
    th = threading.Thread(target=lambda: out.append(fn()))
    th.start()
    th.join()
    return out[0]


@pytest.mark.parametrize("record_every", [1, 8, 50])
@pytest.mark.parametrize("kind", sorted(LOOPS))
def test_stoppable_loops_are_bitwise_the_plain_call(model, kind, record_every):
    from hssv_casadi.controllers import pole_placement_gain
    # bounded for the whole horizon; the pulse's edges are steps the located loop splits
    p = hc.Params(K=pole_placement_gain(method="YT"), actuators=hc.Actuators(mode="ideal"),
                  disturbance=hc.Disturbance(amplitude=5.0, start=0.05, width=0.02))
    # 10^4 steps: the loop passes the flag's poll (every 4096 steps) twice
    kw = dict(t_final=1.0, dt=1e-4, record_every=record_every, **LOOPS[kind])
    main = model.simulate(p, **kw)                        # helper thread, flag polled
    plain = _in_thread(lambda: model.simulate(p, **kw))   # the plain call
    assert main.states.shape[0] == 10**4 // record_every + 1
    assert np.array_equal(main.states, plain.states)
    assert np.array_equal(main.signals, plain.signals)
    assert np.array_equal(main.time, plain.time)


@pytest.mark.parametrize("symbol", ["hssv_run_profile", "hssv_run_profile_memory",
                                    "hssv_run_memory", "hssv_run_located",
                                    "hssv_run_located_memory"])
def test_the_stop_flag_stops_each_loop(model, symbol, monkeypatch):
    # with the flag already set the loop returns HSSV_STOPPED (3) at its first poll, and
    # _run_whole turns that into a KeyboardInterrupt (worker thread: the flag is not reset)
    import ctypes
    stop = ctypes.c_int.in_dll(model._lib, "hssv_run_stop")
    kind = {"hssv_run_profile": "profile", "hssv_run_profile_memory": "profile_memory",
            "hssv_run_memory": "memory", "hssv_run_located": "located",
            "hssv_run_located_memory": "located_memory"}[symbol]
    seen = []
    real = runtime.CompiledModel._run_whole

    def spy(self, sym, *a, **k):
        seen.append(sym)
        return real(self, sym, *a, **k)
    monkeypatch.setattr(runtime.CompiledModel, "_run_whole", spy)

    def run():
        stop.value = 1
        try:
            model.simulate(hc.Params(), t_final=0.5, dt=1e-4, **LOOPS[kind])
        except KeyboardInterrupt as e:
            return e
        finally:
            stop.value = 0
        return None
    err = _in_thread(run)
    assert isinstance(err, KeyboardInterrupt) and symbol in str(err)
    assert seen == [symbol]
    # and with the flag clear the same call runs to its end
    assert _in_thread(lambda: model.simulate(hc.Params(), t_final=0.01, dt=1e-4,
                                             **LOOPS[kind])).states.shape[0] == 101


@pytest.mark.parametrize("kind", ["memory", "profile", "located_memory"])
def test_ctrl_c_stops_a_long_profile_or_memory_run(kind):
    extra = {"memory": "cavity_memory=True",
             "profile": "profile=Profile(speed='0:70,1e4:80')",
             "located_memory": "cavity_memory=True, locate_switches=True"}[kind]
    dt, code, out, err = _interrupt_after(HEADER.replace(
        "import sys, hssv_casadi as hc",
        "import sys, hssv_casadi as hc\n    from hssv_casadi.profiles import Profile") + f"""
        hc.load_compiled().simulate(P, t_final=1e4, dt=1e-4, record_every=10**6, {extra})
    """ + FOOTER)
    assert code == 130 and "interrupted" in out, (code, out, err[-2000:])
    print(f"{kind}: SIGINT to exit {dt:.3f} s")
    assert dt < 10.0   # a poll every 4096 steps is ~10 ms; generous for a loaded machine


# ---- the MPC's loop: Ctrl-C within a solve of every solver (issue 20) ----------------------

@pytest.mark.parametrize("solver", ["rti", "fatrop", "ipopt"])
def test_ctrl_c_stops_the_mpc_on_every_solver(solver):
    """IPOPT and fatrop caught the KeyboardInterrupt inside a solve (IPOPT as a failed solve,
    fatrop as nothing at all) and the run went on to its end and exited 0 with a changed
    result; now the interrupt is checked after every solve and ends the run within one solve:
    the child says so within 1 s of SIGINT (measured 6-25 ms with the host at load 8.5; the
    exit after it, the interpreter's teardown, took 1.3-1.7 s there, 0.3-0.7 s at load 2)."""
    code = textwrap.dedent(HEADER.replace(
        "import sys, hssv_casadi as hc",
        "import sys, hssv_casadi as hc\n    from hssv_casadi import mpc") + f"""
        r = mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(solver={solver!r}, horizon=10),
                             t_final=60.0, record_every=100)
        print("failed solves", r.extra["mpc"]["failed_solves"], flush=True)
    """ + FOOTER)
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_as_a_terminal_sends_it)
    try:
        assert proc.stdout.readline().strip() == "started", proc.stderr.read()
        time.sleep(1.5)
        assert proc.poll() is None, "the run ended before it was interrupted"
        t = time.perf_counter()
        proc.send_signal(signal.SIGINT)
        got = []                                   # the child's next word, read aside
        reader = threading.Thread(target=lambda: got.append(
            (proc.stdout.readline().strip(), time.perf_counter())), daemon=True)
        reader.start()
        reader.join(10.0)          # before: the run went on for minutes (IPOPT, fatrop)
        assert got, "no word from the child 10 s after SIGINT: the run went on"
        line, seen = got[0][0], got[0][1] - t
        out, err = proc.communicate(timeout=30)
        gone = time.perf_counter() - t
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert line == "interrupted" and proc.returncode == 130, (line, out, err[-2000:])
    print(f"mpc {solver}: SIGINT to the interrupt {seen:.3f} s, to the exit {gone:.3f} s")
    assert seen < 1.0
    assert gone < 10.0   # the exit, as the other Ctrl-C tests: generous for a loaded machine
