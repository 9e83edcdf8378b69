"""The MPC in C (hssv_casadi.flight.mpc_export, mpc_c_loop; docs/mpc.md "The MPC in C"): the
exported unit's build flags and undefined symbols, its closed loop against the Python RTI (with
the same QP solver bit for bit, with PIQP to the QP's tolerance), the fallback, the threads'
determinism, the prefix, the refusals of a stale build."""

from __future__ import annotations

import ctypes
import dataclasses
import os
import shutil
import signal
import subprocess
import threading
import time

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.base.errors import LibraryError, ParameterError
from hssv_casadi.control.mpc import mpc_loop as L, mpc_ocp as O
from hssv_casadi.control.mpc.mpc_solvers import RtiSolver
from hssv_casadi.flight import mpc_c_loop as C, mpc_export as X
from hssv_casadi.reproduction import mpc_study as M
from hssv_casadi.runtime.library import default_library_dir

pytestmark = pytest.mark.integration

#: What the flight code may call: libm, memcpy, memset (the issue's rule).
ALLOWED = {"memcpy", "memset", "sqrt", "pow", "fmax", "fmin", "fabs", "exp", "log", "sin",
           "cos", "tan", "atan", "atan2", "tanh", "floor", "ceil", "fmod", "sinh", "cosh",
           "asin", "acos", "log1p", "expm1", "erf", "copysign", "hypot", "cbrt"}
X0 = (0.05, 0.0, 0.0, 0.0)


@pytest.fixture(scope="module")
def lib():
    return C.load_flight_mpc()


@pytest.fixture(scope="module")
def model():
    return hc.load_compiled()


def _undefined(obj) -> set:
    out = subprocess.run(["nm", "-u", str(obj)], check=True, capture_output=True, text=True)
    return {line.split()[-1] for line in out.stdout.splitlines() if line.strip()}


def test_the_built_unit_calls_only_libm_memcpy_memset():
    # generated/mpc_flight.o: make build compiles it with -std=c99 -Wall -Wextra -Werror
    # -pedantic (CFLAGS_FLIGHT); the test below compiles two exports with them again
    undefined = _undefined(default_library_dir() / "mpc_flight.o")
    assert undefined and undefined <= ALLOWED, undefined - ALLOWED


def _python_qrqp(plant, model, t_final):
    ctl = L.make_controller(plant, L.MpcOptions(functions="symbolic"))
    ctl.solver = X.rti_solver(ctl.ocp, stage_jac=ctl.solver.graph["stage_jac"])
    return L.simulate_mpc(plant, model=model, controller=ctl, x0=X0, t_final=t_final, dt=1e-4)


def test_the_c_loop_is_the_python_rti_with_qrqp_bit_for_bit_and_piqp_to_its_tolerance(
        lib, model):
    # 0.05 s: the transient, where the rate limit is active (the solves change active sets)
    plant = hc.Params()
    rc = C.simulate_mpc_c(plant, model=model, library=lib, x0=X0, t_final=0.05, dt=1e-4)
    rq = _python_qrqp(plant, model, 0.05)
    # the same arithmetic (the VM's qrqp is CasADi's same C, the C of the rest is the
    # Python's operation for operation, no FMA): equal, not close
    assert np.array_equal(rc.states, rq.states)
    assert np.array_equal(rc.extra["mpc_commands"], rq.extra["mpc_commands"])
    assert rc.extra["mpc"]["failed_solves"] == 0 and rc.extra["mpc"]["capped_solves"] == 0
    rp = L.simulate_mpc(plant, model=model, x0=X0, t_final=0.05, dt=1e-4)   # PIQP
    # PIQP is an interior-point method stopped at eps_abs 1e-8: its plan is within the
    # RTI's acceptance tolerance of the QP's solution, the active set's vertex
    dc = np.max(np.abs(rc.extra["mpc_commands"] - rp.extra["mpc_commands"]))
    assert 0.0 < dc < RtiSolver.QP_FEASIBILITY_TOL
    assert rc.summary.keys() == rp.summary.keys()


def test_a_failed_qp_flies_the_shifted_plan_projected_onto_the_limits(lib):
    ws = lib.new_workspace()
    st, u0, _, _ = lib.step(ws, [0.05, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0, reset=True)
    assert st == C.OK
    a = hc.Params().actuators
    # servos far beyond the angle limit: no plan keeps |delta_1| <= delta_max (the rate
    # limit moves them at most rate_max Ts), so the QP is infeasible
    y = np.array([0.05, 0.0, 0.0, 0.0, 3 * a.delta_max, -3 * a.delta_max])
    st, u, _, qrc = lib.step(ws, y, 0.0)
    assert st == C.FALLBACK and qrc != 0
    b = O.LIMIT_BACKOFF
    rstep = a.rate_max * (1 - b) / a.omega
    dmax = a.delta_max * (1 - b)
    # Controller.project: the rate step from the measured angles (beyond the limit) and
    # then the angle limit, which wins here
    assert np.all(np.abs(u - y[4:6]) > rstep) and np.array_equal(u, [dmax, -dmax])
    st, _, _, _ = lib.step(ws, [np.nan] * 6, 0.0)
    assert st == -3    # ERR_INPUT


def test_many_runs_on_threads_do_not_depend_on_the_thread_count(lib, model):
    plants = [hc.Params(vehicle=hc.Vehicle(V=v)) for v in (72.0, 75.0, 78.0)]
    opts = L.MpcOptions(model=hc.Params())
    one = C.run_many(plants, [X0] * 3, opts, threads=1, model=model, library=lib,
                     t_final=0.03, dt=1e-4)
    two = C.run_many(plants, [X0] * 3, opts, threads=3, model=model, library=lib,
                     t_final=0.03, dt=1e-4)
    for a, b in zip(one, two):
        assert np.array_equal(a.states, b.states) and np.array_equal(a.signals, b.signals)


def test_the_c_loop_refuses_what_the_python_loop_refuses_and_another_ocp(lib, model):
    with pytest.raises(ParameterError, match="mpc period"):
        C.simulate_mpc_c(hc.Params(), model=model, library=lib, x0=X0, t_final=0.1,
                         dt=4e-4)
    with pytest.raises(ParameterError, match="exported"):
        C.simulate_mpc_c(hc.Params(), L.MpcOptions(horizon=10), model=model, library=lib,
                         x0=X0, t_final=0.05, dt=1e-4)
    with pytest.raises(ParameterError, match="cascade"):
        C.controller_for(hc.Params(), L.MpcOptions(cascade=True))


def test_a_stale_or_edited_flight_build_is_refused(tmp_path):
    src = default_library_dir()
    shutil.copy(src / X.MANIFEST, tmp_path / X.MANIFEST)
    shutil.copytree(src / X.FLIGHT_DIR, tmp_path / X.FLIGHT_DIR)
    C.check_manifest(tmp_path)
    with pytest.raises(LibraryError, match="no compiled flight MPC library"):
        C.FlightMpc(tmp_path)
    c = tmp_path / X.FLIGHT_DIR / X.SOURCE
    c.write_text(c.read_text().replace("#define NXS 6", "#define NXS 6 "))
    with pytest.raises(LibraryError, match="edited"):
        C.check_manifest(tmp_path)
    m = (tmp_path / X.MANIFEST).read_text()
    (tmp_path / X.MANIFEST).write_text(m.replace('"qp_max_iter": 50', '"qp_max_iter": 20'))
    with pytest.raises(LibraryError, match="iteration cap"):
        C.check_manifest(tmp_path)


def test_two_exported_mpcs_with_their_prefixes_link_into_one_program(tmp_path):
    # an export with its own prefix (N = 2: small) and the default build's (hssv_mpc_, N = 20,
    # compiled by make with the same flags) in one program
    X.export_mpc(tmp_path / "a", options=L.MpcOptions(horizon=2), prefix="hssv_ma_")
    text = (tmp_path / "a" / X.SOURCE).read_text()
    assert "hssv_mpc_" not in text and "HSSV_MPC_" not in text
    gen = default_library_dir()
    main = tmp_path / "main.c"
    main.write_text('#include "a/hssv_controller.h"\n'
                    f'#include "{gen / X.FLIGHT_DIR / X.HEADER}"\n'
                    "static hssv_ma_workspace wa; static hssv_mpc_workspace wb;\n"
                    "int main(void) { double y[6] = {0.05, 0, 0, 0, 0, 0}, r[2] = {0, 0}, "
                    "u[2], v[2];\n  if (hssv_ma_init(&wa, 0) || hssv_mpc_init(&wb, 0)) "
                    "return 1;\n  return hssv_ma_step(&wa, y, r, u) != HSSV_MA_OK || "
                    "hssv_mpc_step(&wb, y, r, v) != HSSV_MPC_OK || u[0] != u[0] || "
                    "v[0] != v[0];\n}\n")
    # each header guards its own name (the prefix): both include in one file
    flags = ["cc", "-std=c99", "-O0", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    obj = tmp_path / "a.o"
    subprocess.run(flags + ["-c", str(tmp_path / "a" / X.SOURCE), "-o", str(obj)], check=True)
    undefined = _undefined(obj)
    assert undefined <= ALLOWED, undefined - ALLOWED
    assert not {"malloc", "free", "printf", "exit", "calloc", "realloc"} & undefined
    exe = tmp_path / "two"
    subprocess.run(flags + [str(main), str(obj), str(gen / "mpc_flight.o"), "-lm", "-o",
                            str(exe)], check=True, cwd=tmp_path)
    assert subprocess.run([str(exe)]).returncode == 0


def test_export_refuses_a_cascade_a_bad_prefix_and_cap(tmp_path):
    with pytest.raises(ParameterError, match="cascade"):
        X.export_mpc(tmp_path, options=L.MpcOptions(cascade=True))
    with pytest.raises(ParameterError, match="prefix"):
        X.export_mpc(tmp_path, prefix="Bad-")
    with pytest.raises(ParameterError, match="max_iter"):
        X.export_mpc(tmp_path, max_iter=0)


def test_ctrl_c_stops_the_c_loops_within_a_period_of_each_thread(lib, model):
    # SIGINT 0.2 s into a call of 32 runs of 2 s (about 2.5 s of work on 2 quiet cores, so
    # the signal comes inside the call on any machine): KeyboardInterrupt (runtime/interrupt.py
    # sets the flag the loops poll every period), well before the work would end, and the
    # flag is clear afterwards
    # (Python's own SIGINT handler for the test: a process started in the background by a
    # shell without job control inherits SIGINT ignored, and `make test &` must not fail
    # here for a reason that is not the code's; tests/conftest.py says the same for children)
    plants = [hc.Params()] * 32
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        timer = threading.Timer(0.2, os.kill, (os.getpid(), signal.SIGINT))
        t0 = time.perf_counter()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            C.run_many(plants, [X0] * 32, threads=2, model=model, library=lib, t_final=2.0,
                       dt=1e-4)
        assert time.perf_counter() - t0 < 1.5
    finally:
        signal.signal(signal.SIGINT, saved)
    assert ctypes.c_int.in_dll(lib._lib, C.STOP_FLAG).value == 0


def test_a_qp_stopped_without_a_search_direction_is_solved_again_from_zero_multipliers(
        lib, model):
    # Monte Carlo sample 6 (mpc_study.mc_samples): at t = 0.01 s qrqp's warm start stops
    # without a search direction (PIQP solves that QP); the retry from zero multipliers
    # solves it, in C and in the Python reference alike
    plant = dataclasses.replace(hc.Params(), vehicle=M.mc_samples(200)[6].vehicle)
    opts = L.MpcOptions(model=hc.Params())
    rc = C.run_many([plant], [X0], opts, model=model, library=lib, t_final=0.015,
                    dt=1e-4)[0]
    assert rc.extra["mpc"]["retried_solves"] == 1 and rc.extra["mpc"]["failed_solves"] == 0
    ctl = L.make_controller(hc.Params(), L.MpcOptions(functions="symbolic"))
    ctl = dataclasses.replace(ctl, loop_params=dataclasses.replace(ctl.loop_params,
                                                                   vehicle=plant.vehicle))
    ctl.solver = X.rti_solver(ctl.ocp, stage_jac=ctl.solver.graph["stage_jac"])
    rq = L.simulate_mpc(plant, model=model, controller=ctl, x0=X0, t_final=0.015, dt=1e-4)
    assert rq.extra["mpc"]["failed_solves"] == 0
    assert np.array_equal(rc.extra["mpc_commands"], rq.extra["mpc_commands"])


def test_hssv_export_controller_mpc_writes_the_flight_mpc(tmp_path, capsys):
    # `hssv export --controller mpc` is export_mpc (docs/mpc.md §9): the same three files with
    # the command's prefix; the cascade is refused by name, one line, exit 2
    from hssv_casadi.cli import main

    assert main(["export", "--controller", "mpc", "--out", str(tmp_path / "m"),
                 "--prefix", "veh1_"]) == 0
    assert "the RTI MPC, qrqp inside" in capsys.readouterr().out
    header = (tmp_path / "m" / "hssv_controller.h").read_text()
    assert "veh1_step" in header and "VEH1_WORKSPACE_BYTES" in header
    assert main(["export", "--controller", "mpc-cascade", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cascade" in err[0]
