"""Bad input is refused by name before any work; stale, missing or foreign libraries too."""

import hashlib
import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.codegen import identity as codegen_info


@pytest.mark.parametrize("kwargs, match", [
    (dict(L=-1.0), r"Vehicle\.L = -1\.0 is not allowed: expected a number > 0"),
    (dict(V=0.0), r"Vehicle\.V = 0\.0 .*> 0"),
    (dict(rho=float("nan")), r"Vehicle\.rho = nan .*finite"),
    (dict(R=0.0), r"Vehicle\.R = 0\.0"),
    (dict(Rn=-0.01), r"Vehicle\.Rn"),
    (dict(m="heavy"), r"Vehicle\.m = 'heavy' .*a real number"),
    (dict(sigma=0.0), r"Vehicle\.sigma = 0\.0"),
    (dict(sigma=0.7), r"Vehicle\.sigma = 0\.7 .*sigma < 0\.64"),
    (dict(sigma=0.015), r"Vehicle\.sigma = 0\.015 .*K1 = L/Lk - 1 = .* must be > 0"),
    (dict(sigma=0.2), r"Vehicle\.sigma = 0\.2 .*K2 radicand"),
    (dict(sigma=0.05, L=1.8), r"Vehicle\.sigma = 0\.05 .*K2 radicand"),
    (dict(R=0.1), r"Vehicle\.R = 0\.1 .*inside its cavity: R < Rc"),
    (dict(convention="nose-down"), r"Vehicle\.convention = 'nose-down' .*consistent"),
    (dict(g=-9.81), r"Vehicle\.g = -9\.81 .*>= 0"),
])
def test_bad_vehicle(kwargs, match):
    with pytest.raises(hc.ParameterError, match=match):
        hc.Vehicle(**kwargs)


def test_parameter_error_is_a_value_error_with_fields():
    with pytest.raises(ValueError) as info:
        hc.Vehicle(V=-3.0)
    assert info.value.name == "Vehicle.V" and info.value.value == -3.0


@pytest.mark.parametrize("kwargs, match", [
    (dict(mode="fast"), r"Actuators\.mode = 'fast' .*limited"),
    (dict(delta_max=-0.1), r"Actuators\.delta_max = -0\.1 .*> 0"),
    (dict(rate_max=0.0), r"Actuators\.rate_max = 0\.0"),
    (dict(omega=float("inf")), r"Actuators\.omega = inf"),
])
def test_bad_actuators(kwargs, match):
    with pytest.raises(hc.ParameterError, match=match):
        hc.Actuators(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(b=0.0), r"Ladrc\.b = 0\.0 .*!= 0"),
    (dict(omega_o=-1.0), r"Ladrc\.omega_o"),
    (dict(order=0), r"Ladrc\.order = 0 .*integer from 1 to 6"),
    (dict(output_row=[1, 2]), r"Ladrc\.output_row .*6 numbers"),
    (dict(enabled="yes"), r"Ladrc\.enabled = 'yes'"),
])
def test_bad_ladrc(kwargs, match):
    with pytest.raises(hc.ParameterError, match=match):
        hc.Ladrc(**kwargs)


@pytest.mark.parametrize("K, match", [
    (np.zeros((2, 5)), r"Params\.K = 'array of shape \(2, 5\)' .*shape \(2, 4\)"),
    (np.zeros(4), r"Params\.K .*shape"),
    ([[0, 0, 0, np.inf]] * 2, r"Params\.K .*finite"),
    ("K", r"Params\.K"),
    # the stored form (tuples of floats), which Params accepts without re-parsing
    (((0.0,) * 5 + (float("nan"),), (0.0,) * 6), r"Params\.K .*finite"),
    (((0.0,) * 6,), r"Params\.K .*shape"),
])
def test_bad_gain(K, match):
    with pytest.raises(hc.ParameterError, match=match):
        hc.Params(K=K)


def test_gain_stored_as_floats_whatever_it_was_given_as():
    for K in (((0.0,) * 6, (0.0,) * 5 + (1,)), np.eye(2, 6), [[0, 0, 0, 1]] * 2):
        stored = hc.Params(K=K).K
        assert all(type(v) is float for row in stored for v in row)
        assert np.array_equal(np.asarray(stored)[:, :np.shape(K)[1]], K)


def test_no_lag_refuses_actuator_feedback():
    with pytest.raises(hc.ParameterError, match=r"Params\.K .*no_lag"):
        hc.Params(K=np.ones((2, 6)), actuators=hc.Actuators(mode="no_lag"))


def test_bad_exogenous():
    with pytest.raises(hc.ParameterError, match=r"Disturbance\.width = -1"):
        hc.Disturbance(width=-1)
    with pytest.raises(hc.ParameterError, match=r"Reference\.sin_omega"):
        hc.Reference(sin_omega=-2.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(dt=0.0), r"dt = 0\.0 .*> 0"),
    (dict(dt=-1e-4), r"dt = -0\.0001"),
    (dict(dt=3e-4, t_final=1.0), r"dt = 0\.0003 .*divides"),
    (dict(t_final=0.0), r"t_final = 0\.0 .*a time > t0"),
    (dict(t_final=float("nan")), r"t_final = nan .*finite"),
    (dict(t_final=None), r"t_final = None .*not NoneType"),
    (dict(t_final="2"), r"t_final = '2' .*not str"),
    (dict(dt=5e-324), r"dt = 5e-324 .*>= 1e-12"),
    (dict(dt=1e-9, t_final=2.0), r"record_every = 1 .*memory budget of 4 GiB.*asks for \d+ GiB"),
    (dict(t_final=1e12, dt=1e-12 * 4), r"dt = 4e-12 .*C long"),
    (dict(t_final=1e6, record_every=10**19), r"record_every = 10000000000000000000 .*C long"),
    (dict(record_every=True), r"record_every = True"),
    (dict(record_every=2.0), r"record_every = 2\.0"),
    (dict(bounds={"zz": 1}), r"bounds key = 'zz' .*one of"),
    (dict(bounds={1: 1}), r"bounds key = 1 "),
    (dict(x0=[0.05, "0", 0, 0]), r"x0 = .*real numbers"),
    (dict(x0=[0.05, 1j, 0, 0]), r"x0 = .*complex"),
    (dict(t0=None), r"t0 = None"),
    (dict(dt=1e-2), r"dt = 0\.01 .*fastest mode"),
    (dict(record_every=3), r"record_every = 3 .*divides the 20000 steps"),
    (dict(record_every=0), r"record_every = 0"),
    (dict(x0=[1, 2, 3]), r"x0 = \[1, 2, 3\] .*4 plant states"),
    (dict(bounds={"z": -1.0}), r"bounds\['z'\] = -1\.0"),
    (dict(bounds={"depth": 1.0}), r"'depth' is not allowed: expected one of"),
    (dict(bounds=[("z", 1.0)]), r"bounds = \[.*a dict of state name -> bound"),
])
def test_bad_simulation_options(model, kwargs, match):
    with pytest.raises(hc.ParameterError, match=match):
        model.simulate(hc.Params(), **kwargs)


def test_params_must_be_params(model):
    with pytest.raises(hc.ParameterError, match=r"params = \{\} .*Params"):
        model.simulate({})


# --- the compiled library ---------------------------------------------------------------

@pytest.fixture
def libdir(tmp_path, model):
    d = tmp_path / "gen"
    shutil.copytree(model.directory, d)
    return d


def test_fresh_copy_loads(libdir):
    m = hc.load_compiled(libdir)
    assert m.library_path.parent == libdir


def test_missing_manifest(libdir):
    (libdir / "manifest.json").unlink()
    with pytest.raises(hc.LibraryError, match=r"manifest\.json: no generated code.*`make build`"):
        hc.load_compiled(libdir)


def test_missing_library(libdir):
    (libdir / codegen_info.LIB_NAME).unlink()
    with pytest.raises(hc.LibraryError, match=r"libhssv\.so: no compiled library.*make build"):
        hc.load_compiled(libdir)


def test_edited_c_is_stale(libdir):
    c = libdir / "hssv_gen.c"
    c.write_text(c.read_text() + "\n/* edited */\n")
    with pytest.raises(hc.LibraryError, match=r"hssv_gen\.c: the generated C does not match"):
        hc.load_compiled(libdir)


def _edit_manifest(libdir, **changes):
    m = json.loads((libdir / "manifest.json").read_text())
    m.update(changes)
    (libdir / "manifest.json").write_text(json.dumps(m))


def test_other_casadi_version(libdir):
    _edit_manifest(libdir, casadi_version="3.6.0")
    with pytest.raises(hc.LibraryError, match=r"generated with CasADi 3\.6\.0.*make build"):
        hc.load_compiled(libdir)


def test_changed_graph_is_stale(libdir):
    _edit_manifest(libdir, graph_sha256="0" * 64)
    with pytest.raises(hc.LibraryError, match=r"stale: the model's graph changed"):
        hc.load_compiled(libdir)


def _record_as_linked(lib: Path) -> None:
    """Rewrite lib's build record as `make` would have after linking it (so that the checks
    after dlopen are the ones under test)."""
    rec_path = lib.with_name(lib.name + codegen_info.BUILD_RECORD_SUFFIX)
    rec = json.loads(rec_path.read_text())
    data = lib.read_bytes()
    rec.update(sha256=hashlib.sha256(data).hexdigest(), size=len(data))
    rec_path.write_text(json.dumps(rec))


def test_foreign_library(libdir, tmp_path):
    src = tmp_path / "foreign.c"
    src.write_text('const char *hssv_build_id(void) { return "0123456789abcdef0000"; }\n')
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(libdir / codegen_info.LIB_NAME),
                    str(src)], check=True)
    _record_as_linked(libdir / codegen_info.LIB_NAME)
    with pytest.raises(hc.LibraryError, match=r"foreign or stale library: built from "
                                              r"0123456789abcdef.*make build"):
        hc.load_compiled(libdir)


def test_not_our_library(libdir, tmp_path):
    src = tmp_path / "other.c"
    src.write_text("int something(void) { return 1; }\n")
    subprocess.run(["gcc", "-shared", "-fPIC", "-o", str(libdir / codegen_info.LIB_NAME),
                    str(src)], check=True)
    _record_as_linked(libdir / codegen_info.LIB_NAME)
    with pytest.raises(hc.LibraryError, match=r"not a hssv_casadi library"):
        hc.load_compiled(libdir)


def test_ladrc_order_must_match_library(model):
    with pytest.raises(hc.ParameterError, match=r"Ladrc\.order = 3 .*built for"):
        model.simulate(hc.Params(ladrc=hc.Ladrc(order=3)))


def test_degrees_never_leak_into_params():
    a = hc.Actuators()
    assert a.delta_max == pytest.approx(math.radians(20))
    assert a.rate_max == pytest.approx(math.radians(600))


def test_reference_sinusoid_too_fast_for_the_step(model):
    p = hc.Params(reference=hc.Reference(sin_amp=1.0, sin_omega=500.0))
    with pytest.raises(hc.ParameterError, match=r"dt = 0\.0001 .*dt <= 4e-05 s for the "
                                                r"reference sinusoid of 500 rad/s"):
        model.simulate(p, dt=1e-4)


def test_fast_sinusoid_refused_by_every_run_path(tmp_path, model):
    """One run check (runtime.checks.check_run) for the single run, the batch and the sweep:
    a 500 rad/s reference sinusoid at dt = 1e-4 is refused by each, before any work."""
    from hssv_casadi.runtime import load_batch
    from hssv_casadi.sweeps import RandomUniform, Sweep, run_sweep

    p = hc.Params(reference=hc.Reference(sin_amp=1.0, sin_omega=500.0))
    match = r"dt = 0\.0001 .*reference sinusoid of 500 rad/s"
    with pytest.raises(hc.ParameterError, match=match):
        hc.simulate(p, model=model, dt=1e-4)
    with pytest.raises(hc.ParameterError, match=match):
        load_batch().run([p, p], dt=1e-4)
    sweep = Sweep(base=p, samples=RandomUniform({"vehicle.V": (67.5, 82.5)}, n=4, seed=1),
                  t_final=0.1, dt=1e-4, chunk_size=2)
    with pytest.raises(hc.ParameterError, match=match):
        run_sweep(sweep, tmp_path / "sweep", progress=False)
    assert not list((tmp_path / "sweep").glob("chunks/chunk_*.npz"))  # no chunk finished
