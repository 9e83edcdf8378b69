"""The exported flight code (docs/flight-code.md): built with the strict flags, calling only
libm, memcpy and memset, keeping its API's promises (codegen/flight/api_check.c), linking with a
second design, flying the generated plant in C (codegen/flight/harness.c) exactly as the
Python-hosted sampled loop does in CasADi's VM, and building for a Cortex-M7."""

from __future__ import annotations

import json
import platform
import subprocess

import numpy as np
import pytest

from hssv_casadi.cli import main
from hssv_casadi.control import controllers as cc
from hssv_casadi.flight import harness, target
from hssv_casadi.flight.export import SOURCE, export_controller
from hssv_casadi.jobs.export_job import design_for
from hssv_casadi.flight.sampled_loop import fly_sampled
from hssv_casadi.control.estimation.output_feedback import output_feedback
from hssv_casadi.control.estimation.sampled_loop import simulate_sampled
from hssv_casadi.model import sensors
from hssv_casadi.model.params import Params, Reference

#: Two designs, one from each source: pp with control/estimation's steady-state Kalman filter
#: reading depth, pitch and q (hssv_ctrl_kf, the export's default), and the depth LADRC with
#: this branch's filter and discrete LESO (hssv_ctrl_ladrc, --estimator builtin).
DESIGNS = ("pp", "ladrc")
ESTIMATOR = {"pp": "kf", "ladrc": "builtin"}
#: A 0.3 s flight: a 5 cm depth step at 0.1 s from the zero state (both designs settle).
N_PERIODS, STEP, STEP_TIME = 300, 0.05, 0.1
#: What the exported object may call: libm, memcpy and memset (docs/flight-code.md §1).
LIBM = {"sqrt", "pow", "fmin", "fmax", "fabs", "sin", "cos", "tan", "exp", "log", "tanh",
        "sinh", "cosh", "atan", "atan2", "asin", "acos", "floor", "ceil", "erf", "log1p",
        "expm1", "cbrt", "hypot", "copysign", "fmod", "round", "trunc"}
ALLOWED = LIBM | {"memcpy", "memset"}


def _prefix(name):
    return f"hssv_{name.replace('-', '_')}_"


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """Each design exported, with the harness and the API check built and run, and the
    Python-hosted loop of the same scenario."""
    out = {}
    for name in DESIGNS:
        d = design_for(name, None, None, 1e-3, ESTIMATOR[name])
        folder = tmp_path_factory.mktemp(name)
        export_controller(d.fn, d.blocks, folder, _prefix(name), xhat0=d.xhat0,
                          period=d.period, description=d.description)
        xhat0 = np.zeros(d.xhat0.size)
        harness.write_harness(folder, d, Params(), np.zeros(6), n_periods=N_PERIODS,
                              step=STEP, step_time=STEP_TIME, xhat0=xhat0, prefix=_prefix(name))
        exes = harness.build(folder, mains=("harness.c", "api_check.c"))
        c_run = harness.run_harness(folder, N_PERIODS)
        py_run = fly_sampled(d, Params(), np.zeros(6), N_PERIODS, step=STEP,
                             step_time=STEP_TIME, xhat0=xhat0)
        out[name] = (folder, exes, c_run, py_run, d)
    return out


@pytest.mark.parametrize("name", DESIGNS)
def test_the_c_harness_flies_the_python_loop(flights, name):
    _, _, c_run, py_run, _ = flights[name]
    # the trajectory moved (a depth step of 5 cm followed) and stayed bounded
    assert abs(c_run.x[-1, 0] - py_run.x[0, 0]) > 1e-3 and np.all(np.abs(c_run.x[:, 0]) < 1.0)
    # 1e-8: the tolerance; on x86-64 with -ffp-contract=off the C performs the VM's
    # operations on the same doubles with the same libm: equal bit for bit
    assert np.max(np.abs(c_run.x - py_run.x)) <= 1e-8
    assert np.max(np.abs(c_run.u - py_run.u)) <= 1e-8
    assert np.array_equal(c_run.t, py_run.t)
    if platform.machine() in ("x86_64", "AMD64"):
        assert np.array_equal(c_run.x, py_run.x) and np.array_equal(c_run.u, py_run.u)


def test_the_c_harness_flies_the_estimators_simulate_sampled(flights):
    """The reference loop of control/estimation (its own plant path: the model's closed-loop
    step with the law replaced by the held command; its sensor chain), with noise-free
    sensors, against the exported kf flown in C."""
    _, _, c_run, _, _ = flights["pp"]
    quiet = {n: {"noise_density": 0.0, "bias_instability": 0.0, "random_walk": 0.0,
                 "quantum": 0.0} for n in ("depth", "pitch", "q")}
    sc = output_feedback("pp", sensors.SUITES["depth+pitch+q"], "kf", Ts=1e-3)
    run = simulate_sampled(sc, Params(reference=Reference(step=STEP, step_time=STEP_TIME)),
                           x0=np.zeros(6), t_final=N_PERIODS * 1e-3,
                           suite=sensors.suite("depth+pitch+q", **quiet), xhat0=np.zeros(6))
    x_samples = run.x[::10][:N_PERIODS]          # ten plant steps a period
    # 1e-8 (the issue's); the same operations in the same order (K = 0 and no LADRC add
    # exact zeros to the held command): bit for bit on x86-64
    assert np.max(np.abs(x_samples - c_run.x)) <= 1e-8
    assert np.max(np.abs(run.u - c_run.u)) <= 1e-8
    if platform.machine() in ("x86_64", "AMD64"):
        assert np.array_equal(x_samples, c_run.x) and np.array_equal(run.u, c_run.u)


@pytest.mark.parametrize("name", DESIGNS)
def test_the_api_keeps_its_promises(flights, name):
    folder, exes, _, _, _ = flights[name]
    r = subprocess.run([str(exes["api_check.c"])], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stdout


@pytest.mark.parametrize("name, opt", [("pp", "-O2"), ("ladrc", "-O2"), ("ladrc", "-O0")])
def test_the_object_calls_only_libm_memcpy_memset(flights, name, opt):
    folder = flights[name][0]
    obj = folder / "hssv_controller.o"       # the fixture's build: STRICT has -O2
    if opt != "-O2":                         # at -O0 memcpy and memset are calls
        obj = harness.compile_object(folder, SOURCE, flags=(*harness.STRICT, opt),
                                     obj=f"controller{opt}.o")
    undefined = subprocess.run(["nm", "-u", str(obj)], capture_output=True, text=True,
                               check=True).stdout.split()
    names = {w for w in undefined if w != "U"}
    # (the kf at -O2 calls nothing at all: a matrix product, memcpy inlined)
    assert names <= ALLOWED, names - ALLOWED
    if opt == "-O0":                         # memcpy and memset are real calls here
        assert {"memcpy", "memset"} <= names


def test_two_designs_link_into_one_program(flights, tmp_path):
    objs = []
    for name in DESIGNS:
        objs.append(str(flights[name][0] / "hssv_controller.o"))  # built by the fixture
    main_c = tmp_path / "two.c"
    a, b = (_prefix(n) for n in DESIGNS)
    main_c.write_text(
        f'#include "{DESIGNS[0]}/hssv_controller.h"\n#include "{DESIGNS[1]}/hssv_controller.h"\n'
        f"static {a}workspace wa;\nstatic {b}workspace wb;\n"
        "int main(void) {\n  double y[8] = {0}, r[2] = {0}, u[2];\n"
        f"  if ({a}init(&wa, 0) || {b}init(&wb, 0)) return 1;\n"
        f"  if ({a}step(&wa, y, r, u) < 0 || {b}step(&wb, y, r, u) < 0) return 2;\n"
        "  return 0;\n}\n")
    for name in DESIGNS:                     # the folders side by side under their names
        link = tmp_path / name
        link.symlink_to(flights[name][0], target_is_directory=True)
    exe = tmp_path / "two"
    subprocess.run(["cc", *harness.STRICT, "-I", str(tmp_path), str(main_c), *objs, "-lm",
                    "-o", str(exe)], check=True, capture_output=True, text=True)
    assert subprocess.run([str(exe)], timeout=60).returncode == 0


@pytest.mark.skipif(not target.have_arm_compiler(),
                    reason="arm-none-eabi-gcc not installed (apt-get install gcc-arm-none-eabi)")
@pytest.mark.parametrize("name", DESIGNS)
def test_it_builds_for_a_cortex_m7_with_no_static_ram(flights, name):
    folder = flights[name][0]
    size = target.arm_size(folder, _prefix(name))
    n = json.loads((folder / "export.json").read_text())["sizes"]
    # all state lives in the caller's workspace: no static RAM at all; code and constants
    # are flash; the workspace holds at least pc, xhat (3 copies) and the work vector w
    assert size.static_ram == 0 and 1000 < size.flash < 100_000
    assert size.workspace >= 8 * (n["np"] + 3 * n["nx"] + n["sz_w"])
    assert 0 < size.stack_step < 4096
    undefined = subprocess.run(["arm-none-eabi-nm", "-u", str(folder / "cortex_m7.o")],
                               capture_output=True, text=True, check=True).stdout.split()
    assert {w for w in undefined if w != "U"} <= ALLOWED


def test_hssv_export_writes_the_folder_and_refuses_in_one_line(tmp_path, capsys):
    assert main(["export", "--controller", "lqr-rate", "--out", str(tmp_path / "e")]) == 0
    assert "hssv_lqr_rate_" in capsys.readouterr().out
    for f in ("hssv_controller.h", "hssv_controller.c", "README.md", "export.json"):
        assert (tmp_path / "e" / f).stat().st_size > 0
    gains = tmp_path / "K.json"
    gains.write_text(json.dumps(cc.lqr_rate().K.tolist()))
    assert main(["export", "--gains", str(gains), "--estimator", "builtin", "--out",
                 str(tmp_path / "g")]) == 0
    assert "hssv_gains_" in capsys.readouterr().out
    assert "double K[12];" in (tmp_path / "g" / "hssv_controller.h").read_text()
    assert main(["export", "--controller", "nope", "--out", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--controller" in err and not (tmp_path / "f").exists()
