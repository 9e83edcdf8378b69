"""The MPC is a run like the simulator's (issue 20): the same run checks before any work
(horizon, memory budget, record interval, servo angles of x0), internal numerical errors as
counted failed solves or a clear HssvError, a solver's interrupt as an interrupt, and every
run from a reset controller. Each case is small: a few periods, short horizons."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import mpc
from hssv_casadi.base.errors import HssvError, ParameterError
from hssv_casadi.control.mpc import mpc_loop as loop
from hssv_casadi.control.mpc.mpc_solvers import Solve

SHORT = mpc.MpcOptions(horizon=5)


@pytest.mark.parametrize("kw, field", [
    ({"t_final": 1e6}, "record_every"),           # 1e10 rows: beyond the memory budget
    ({"t_final": 0.1, "record_every": 3}, "record_every"),   # does not divide 1000 steps
    ({"t_final": 0.1, "record_every": True}, "record_every"),
    ({"t_final": 0.1, "record_every": 2.0}, "record_every"),
    ({"t_final": 0.1, "dt": 0.005}, "dt"),          # the servo (300 rad/s) unresolved
    ({"t_final": -1.0}, "t_final"),
    ({"t_final": 0.1, "x0": [0.05, 0, 0, 0, math.radians(57), 0, 0, 0, 0]}, "x0[delta_c]"),
    ({"t_final": 0.1, "x0": [0.05, 0, 0, 0, 0, -0.35, 0, 0, 0]}, "x0[delta_f]"),
])
def test_the_simulators_run_checks_refuse_before_any_solve(kw, field, monkeypatch):
    """Refused by name before the first solve (the solver is never called): t_final = 1e6
    used to run for hours with its memory growing, 57 deg servo angles were flown."""
    ctl = mpc.make_controller(hc.Params(), SHORT)
    monkeypatch.setattr(ctl, "step", lambda *a, **k: pytest.fail("solved before the check"))
    with pytest.raises(ParameterError) as exc:
        mpc.simulate_mpc(hc.Params(), controller=ctl, **kw)
    assert exc.value.name == field


def test_the_memory_budget_holds_the_mpc(monkeypatch):
    monkeypatch.setenv("HSSV_MEMORY_BUDGET", str(10_000))
    with pytest.raises(ParameterError, match="memory budget"):
        mpc.simulate_mpc(hc.Params(), SHORT, t_final=0.1)
    # the same horizon recorded every 50 steps fits (21 rows)
    res = mpc.simulate_mpc(hc.Params(), SHORT, t_final=0.1, record_every=50)
    assert res.states.shape[0] == 21
    # 2.5 s recorded every 500 steps: 51 rows fit, the 500 periods' command log (25 B each)
    # does not
    with pytest.raises(ParameterError, match="MPC command log") as exc:
        mpc.simulate_mpc(hc.Params(), SHORT, t_final=2.5, record_every=500)
    assert exc.value.name == "t_final"


def test_a_servo_start_within_the_limit_flies(monkeypatch):
    x0 = [0.05, 0, 0, 0, math.radians(19.9), 0, 0, 0, 0]
    res = mpc.simulate_mpc(hc.Params(), SHORT, x0=x0, t_final=0.02)
    assert res.states[0, 4] == pytest.approx(math.radians(19.9))


@pytest.mark.parametrize("period", ["0.005", True, 5e-3 + 0j])
def test_a_period_that_is_not_a_real_number_is_refused(period):
    with pytest.raises(ParameterError, match="mpc period"):
        mpc.MpcOptions(period=period)


def test_recording_every_kth_step_keeps_the_same_rows():
    """The loop keeps only the recorded rows (memory bounded by the record interval): they are
    bitwise the rows of the run recorded at every step."""
    full = mpc.simulate_mpc(hc.Params(), SHORT, t_final=0.05)
    for r in (4, 20, 125):    # not dividing the 50 steps of a period, and longer than one
        part = mpc.simulate_mpc(hc.Params(), SHORT, t_final=0.05, record_every=r)
        assert np.array_equal(part.states, full.states[::r])
        assert np.array_equal(part.signals, full.signals[::r])
        # time is t0 + k r dt with the record index k, as the simulator's
        assert np.array_equal(part.time, 1e-4 * r * np.arange(part.states.shape[0]))
    # a divergence mid-period (|w| peaks at 0.09 m/s): the partial run keeps the same rows
    parts = {}
    for r in (1, 5):
        with pytest.raises(hc.SimulationDiverged) as exc:
            mpc.simulate_mpc(hc.Params(), SHORT, t_final=0.05, record_every=r,
                             bounds={"w": 0.05})
        parts[r] = exc.value
    assert parts[5].time_s == parts[1].time_s
    assert parts[5].partial.record_every == 5
    assert np.array_equal(parts[5].partial.states, parts[1].partial.states[::5])


@pytest.mark.parametrize("solver", ["rti", "fatrop", "ipopt"])
def test_an_error_inside_a_solver_is_a_counted_failed_solve(solver, monkeypatch):
    """CasADi raising inside a solve (before: a RuntimeError traceback out of the run) is a
    failed solve: counted, with its status, the shifted plan flown instead."""
    ctl = mpc.make_controller(hc.Params(), mpc.MpcOptions(horizon=5, solver=solver))
    s = ctl.solver
    name = "_step" if solver == "rti" else "_solver"
    real = getattr(s, name)
    calls = {"n": 0}

    def flaky(*a, **k):
        calls["n"] += 1
        if calls["n"] in (3, 4):
            raise RuntimeError("Error in Function::call for 'x' [MX] at .../casadi.cpp:1:\n"
                               "   NaN detected")
        return real(*a, **k)
    monkeypatch.setattr(s, name, flaky)
    if solver != "rti":      # NlpSolver.solve asks the solver for its stats after a call
        monkeypatch.setattr(s, "_solver", type("S", (), {"__call__": staticmethod(flaky),
                                                         "stats": real.stats})())
    res = mpc.simulate_mpc(hc.Params(), controller=ctl, t_final=0.05)
    m = res.extra["mpc"]
    assert m["failed_solves"] == 2
    assert [f["t_s"] for f in m["failures"]] == pytest.approx([0.01, 0.015])
    assert all(f["status"].startswith("error: ") and "NaN detected" in f["status"]
               for f in m["failures"])
    assert np.all(np.isfinite(res.states))


def test_a_solvers_interrupted_status_is_an_interrupt(monkeypatch):
    """A solve the solver reports as stopped from outside raises KeyboardInterrupt; it is not
    counted as a failed solve and the run does not go on."""
    ctl = mpc.make_controller(hc.Params(), SHORT)
    real = ctl.step
    calls = {"n": 0}

    def stopped(x6, plan, first):
        calls["n"] += 1
        new, v, sol = real(x6, plan, first)
        if calls["n"] == 3:
            sol = Solve(sol.w, False, sol.seconds, "User_Requested_Stop")
        return new, v, sol
    monkeypatch.setattr(ctl, "step", stopped)
    with pytest.raises(KeyboardInterrupt, match="t = 0.01 s"):
        mpc.simulate_mpc(hc.Params(), controller=ctl, t_final=0.05)
    assert calls["n"] == 3


def test_the_watch_leaves_the_callers_sigint_handler_alone():
    """With Python's default handler the watch installs its own for the loop and restores the
    default after it; a handler of the caller's own is never replaced."""
    import signal
    saved = signal.getsignal(signal.SIGINT)
    try:
        signal.signal(signal.SIGINT, signal.default_int_handler)
        with loop.InterruptWatch() as w:
            assert signal.getsignal(signal.SIGINT) == w._handler
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        mpc.simulate_mpc(hc.Params(), SHORT, t_final=0.01)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler

        def own(signum, frame):
            pass
        signal.signal(signal.SIGINT, own)
        with loop.InterruptWatch():
            assert signal.getsignal(signal.SIGINT) is own
        assert signal.getsignal(signal.SIGINT) is own
    finally:
        signal.signal(signal.SIGINT, saved)


@pytest.mark.parametrize("solver", ["rti", "fatrop", "ipopt"])
def test_reset_forgets_the_warm_start(solver):
    """A controller that flew another run, once reset, flies a run bitwise as a new one (the
    sweep's determinism rests on it; before, IPOPT's multipliers survived reset())."""
    opts = mpc.MpcOptions(horizon=5, solver=solver)
    kw = dict(t_final=0.03, x0=(0.05, 0.1, 0.0, 0.0))
    fresh = mpc.simulate_mpc(hc.Params(), opts, **kw)
    ctl = mpc.make_controller(hc.Params(), opts)
    mpc.simulate_mpc(hc.Params(), controller=ctl, t_final=0.03, x0=(-0.04, -0.2, 0.1, 0.0))
    again = mpc.simulate_mpc(hc.Params(), controller=ctl, **kw)
    assert np.array_equal(again.states, fresh.states)
    assert np.array_equal(again.extra["mpc_commands"], fresh.extra["mpc_commands"])


def test_a_vehicle_without_a_terminal_cost_is_a_clear_error(monkeypatch):
    """scipy's Riccati solver failing inside the OCP's construction is an HssvError naming
    the cause, not a LinAlgError traceback."""
    import scipy.linalg
    from hssv_casadi.control.mpc import mpc_ocp as O

    def broken(*a, **k):
        raise np.linalg.LinAlgError("Failed to find a finite solution.")
    monkeypatch.setattr(scipy.linalg, "solve_discrete_are", broken)
    with pytest.raises(HssvError, match="LQR"):
        O.build_ocp(hc.Params(), N=5)


def test_save_run_keeps_the_mpcs_statistics(tmp_path):
    # save_run of an MPC result writes its statistics (extra["mpc"]) into summary.json, under
    # the summary's hash; load_run gives them back
    res = mpc.simulate_mpc(hc.Params(), mpc.MpcOptions(), t_final=0.02, x0=[0.1, 0, 0, 0])
    hc.save_run(tmp_path / "run", res)
    back = hc.load_run(tmp_path / "run").summary["mpc"]
    assert back["solves"] == res.extra["mpc"]["solves"] == 4
    assert back["solve_time_ms"] == pytest.approx(res.extra["mpc"]["solve_time_ms"], rel=1e-15)
    assert back["failed_solves"] == res.extra["mpc"]["failed_solves"]
