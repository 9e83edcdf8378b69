"""Property-based guards (hypothesis): every public constructor, given anything, builds a
correct object or refuses cleanly with the project's own error naming the field; never
another exception, never a non-finite value stored, never a string, bool or complex number
coerced into a number."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import hssv_casadi as hc
from hssv_casadi.base import errors, validation

OWN = getattr(errors, "HssvError", (errors.ParameterError, errors.LibraryError,
                                     errors.SimulationDiverged))

PROFILE = settings(max_examples=150, deadline=None, database=None, derandomize=True,
                   suppress_health_check=list(HealthCheck))

# Values a hostile or careless user passes where a number is expected.
hostile = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10**30, max_value=10**30),
    st.sampled_from([0, -0.0, 1e-320, 5e-324, 1e-13, 1e12, 1.0000001e12, 1e308, -1e308,
                     10**19, 2**63, 2**64, 10**400, True, False, np.float64("nan"),
                     np.int64(7), np.float32(3.5), np.bool_(True), 1j, 2 + 0j, np.complex128(1)]),
    st.sampled_from(["80", "1e3", " 2 ", "nan", "0x10"]), st.text(max_size=5), st.binary(max_size=3), st.none(), st.just([1.0, 2.0]),
    st.just({"a": 1}), st.just(()),
)
NOT_A_NUMBER = (str, bytes, bool, np.bool_, type(None), complex, np.complexfloating, list,
                dict, tuple)


def near(lo, hi):
    return st.one_of(st.floats(min_value=lo, max_value=hi), hostile)


SPECS = {
    hc.Vehicle: {"g": near(0, 20), "m": near(0.5, 4), "L": near(0.5, 4), "n": near(0, 1),
                 "Rn": near(0.005, 0.05), "R": near(0.02, 0.1), "V": near(20, 200),
                 "sigma": near(0.01, 0.1), "Cx0": near(0.5, 1), "rho": near(500, 1500),
                 "convention": st.one_of(st.sampled_from(["consistent", "published"]),
                                         hostile)},
    hc.Actuators: {"mode": st.one_of(st.sampled_from(["limited", "ideal", "no_lag"]), hostile),
                   "omega": near(10, 1000), "delta_max": near(0.01, 1),
                   "rate_max": near(0.1, 30)},
    hc.Ladrc: {"enabled": st.one_of(st.booleans(), hostile),
               "order": st.one_of(st.integers(-2, 8), hostile),
               "b": near(-20, 20), "omega_c": near(0.1, 50), "omega_o": near(0.1, 100),
               "output_row": st.one_of(st.lists(st.floats(-2, 2), min_size=6, max_size=6),
                                       st.lists(hostile, max_size=7), hostile),
               "input_row": st.one_of(st.lists(st.floats(-2, 2), min_size=2, max_size=2),
                                      st.lists(hostile, max_size=3), hostile)},
    hc.Reference: {"step": near(-1, 1), "step_time": near(0, 2), "sin_amp": near(-1, 1),
                   "sin_omega": near(0, 1e6)},
    hc.Disturbance: {"amplitude": near(-50, 50), "start": near(0, 2), "width": near(0, 1)},
}
STRING_FIELDS = {"convention", "mode"}
FLAG_FIELDS = {"enabled"}


def _flat(v):
    if isinstance(v, (list, tuple)):
        return [x for e in v for x in _flat(e)]
    if isinstance(v, np.ndarray):
        return list(v.ravel())
    return [v]


def assert_clean_refusal(exc: BaseException, prefix: str) -> None:
    assert isinstance(exc, OWN), f"{type(exc).__name__}: {exc}"
    if isinstance(exc, errors.ParameterError):
        assert exc.name.startswith(prefix), (exc.name, prefix, str(exc))
        assert "is not allowed: expected" in str(exc)


def assert_stored_real_finite(obj) -> None:
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if f.name in STRING_FIELDS | FLAG_FIELDS or dataclasses.is_dataclass(v):
            continue
        for x in _flat(v):
            assert not isinstance(x, NOT_A_NUMBER), f"{f.name}={v!r} accepted as a number"
            assert math.isfinite(float(x)) and abs(float(x)) <= validation.MAX_MAGNITUDE, \
                f"{f.name}={v!r}"


def _check_constructor(cls, kw):
    try:
        obj = cls(**kw)
    except Exception as exc:  # noqa: BLE001 - the property is about which exceptions
        assert_clean_refusal(exc, f"{cls.__name__}.")
        return
    assert_stored_real_finite(obj)
    for k, v in kw.items():
        if k in FLAG_FIELDS:
            assert isinstance(v, (bool, np.bool_))
        elif k not in STRING_FIELDS:
            assert not any(isinstance(x, NOT_A_NUMBER) for x in _flat(v)), (k, v)
    if cls is hc.Vehicle:  # every derived quantity the model uses is a finite number
        for prop in ("mass", "inertia_cg", "C", "C_cav", "cavity_radius",
                     "cavity_radius_rate", "planing_onset_w"):
            assert math.isfinite(getattr(obj, prop)), prop


@pytest.mark.parametrize("cls", list(SPECS), ids=lambda c: c.__name__)
def test_constructor_builds_or_refuses_cleanly(cls):
    @PROFILE
    @given(st.fixed_dictionaries({}, optional=SPECS[cls]))
    def prop(kw):
        _check_constructor(cls, kw)
    prop()


matrix_entries = st.one_of(st.floats(-100, 100), hostile)
GAIN = st.one_of(
    st.lists(st.lists(st.floats(-100, 100), min_size=4, max_size=4), min_size=2, max_size=2),
    st.lists(st.lists(st.floats(-100, 100), min_size=6, max_size=6), min_size=2, max_size=2),
    st.lists(st.lists(matrix_entries, min_size=4, max_size=6), min_size=1, max_size=3),
    st.lists(st.lists(hostile, max_size=6), max_size=3), hostile,
    st.just(np.zeros((2, 4), dtype=complex)), st.just(np.ones((2, 4), dtype=bool)),
    st.just(np.full((2, 6), 1e308)), st.just([[1j, 0, 0, 0], [0, 0, 0, 0]]),
)
ROW = lambda n: st.one_of(st.lists(st.floats(-1, 1), min_size=n, max_size=n),  # noqa: E731
                          st.lists(matrix_entries, max_size=n + 1), hostile)


@PROFILE
@given(GAIN, st.one_of(st.none(), ROW(2)), st.one_of(st.none(), ROW(4), ROW(6)),
       st.one_of(st.none(), st.sampled_from(["limited", "ideal", "no_lag"])),
       st.one_of(st.none(), hostile))
def test_params_builds_or_refuses_cleanly(K, ff, xr, mode, part):
    kw = {"K": K}
    if ff is not None:
        kw["delta_ff"] = ff
    if xr is not None:
        kw["x_ref"] = xr
    if mode is not None:
        kw["actuators"] = hc.Actuators(mode=mode)
    if part is not None:
        kw["vehicle"] = part       # anything that is not a Vehicle
    try:
        p = hc.Params(**kw)
    except Exception as exc:  # noqa: BLE001
        assert_clean_refusal(exc, "")
        assert exc.name.split(".")[0] in ("Params", "Ladrc"), exc.name
        return
    assert part is None
    v = p.to_vector()
    assert v.dtype == float and np.all(np.isfinite(v))
    assert np.all(np.abs(v) <= validation.MAX_MAGNITUDE)
    assert p.gain.shape == (2, 6) and len(p.x_ref) == 6 and len(p.delta_ff) == 2
    for x in _flat(K):
        assert not isinstance(x, NOT_A_NUMBER)
    # a stored Params goes through dataclasses.replace (sweeps) unchanged
    assert dataclasses.replace(p) == p


@PROFILE
@given(st.one_of(st.integers(-3, 10), hostile), st.one_of(st.integers(-3, 10**4), hostile))
def test_build_options_builds_or_refuses_cleanly(order, chunk):
    try:
        o = hc.BuildOptions(ladrc_order=order, sim_chunk=chunk)
    except Exception as exc:  # noqa: BLE001
        assert isinstance(exc, (OWN, ValueError)), f"{type(exc).__name__}: {exc}"
        return
    assert o.ladrc_order == 2 and not isinstance(o.ladrc_order, bool)
    assert isinstance(o.sim_chunk, int) and o.sim_chunk >= 1


# --- the validation layer itself ----------------------------------------------------------

@PROFILE
@given(hostile)
def test_real_accepts_only_finite_real_numbers(v):
    try:
        out = validation.real("x", v)
    except errors.ParameterError as exc:
        assert exc.name == "x"
        return
    assert not isinstance(v, NOT_A_NUMBER)
    assert isinstance(out, float) and math.isfinite(out)
    assert abs(out) <= validation.MAX_MAGNITUDE


@PROFILE
@given(st.one_of(st.integers(-10**25, 10**25), hostile))
def test_integer_fits_the_c_long(v):
    try:
        out = validation.integer("n", v, lo=1)
    except errors.ParameterError as exc:
        assert exc.name == "n"
        return
    assert type(out) is int and 1 <= out <= validation.C_LONG_MAX
    assert not isinstance(v, (bool, np.bool_, float))


def test_named_refusals():
    """The messages the issue quotes name the field the user set."""
    with pytest.raises(hc.ParameterError, match=r"^Vehicle\.L = 10 "):
        hc.Vehicle(L=10)
    with pytest.raises(hc.ParameterError, match=r"^Vehicle\.V = '80' .*not str"):
        hc.Vehicle(V="80")
    with pytest.raises(hc.ParameterError, match=r"^Vehicle\.V = 1e\+308 "):
        hc.Vehicle(V=1e308)
    with pytest.raises(hc.ParameterError, match=r"^Reference\.step = False .*not bool"):
        hc.Reference(step=False)
    with pytest.raises(hc.ParameterError, match=r"^Actuators\.omega = '300'"):
        hc.Actuators(omega="300")
    with pytest.raises(hc.ParameterError, match=r"^Params\.K .*complex"):
        hc.Params(K=[[1j, 0, 0, 0], [0, 0, 0, 0]])
    # a joint condition names the field that differs from its default
    with pytest.raises(hc.ParameterError, match=r"^Vehicle\.Rn = "):
        hc.Vehicle(Rn=0.2)
    with pytest.raises(hc.ParameterError, match=r"^Vehicle\.sigma = 0\.015 "):
        hc.Vehicle(sigma=0.015)
    # an unhashable value where a name belongs (found by make fuzz: a TypeError)
    with pytest.raises(hc.ParameterError, match=r"^Vehicle\.convention = \{"):
        hc.Vehicle(convention={"a": 1})
    with pytest.raises(hc.ParameterError, match=r"^Actuators\.mode = \["):
        hc.Actuators(mode=["ideal"])


@PROFILE
@given(st.fixed_dictionaries({}, optional=SPECS[hc.Vehicle]),
       st.fixed_dictionaries({}, optional=SPECS[hc.Actuators]),
       st.integers(0, 54), st.one_of(st.floats(allow_nan=True, allow_infinity=True), hostile))
def test_raw_vectors_follow_the_constructors(vkw, akw, j, value):
    """params.check_vectors accepts every Params.to_vector row, and refuses by row and entry
    (a ParameterError, nothing else) any edit of one entry that it does not accept."""
    from hssv_casadi.model.params import check_vectors

    try:
        p = hc.Params(vehicle=hc.Vehicle(**vkw), actuators=hc.Actuators(**akw))
    except errors.ParameterError:
        return
    v = np.vstack([hc.Params().to_vector(), p.to_vector()])
    check_vectors(v)
    try:
        v[1, j] = value
    except (TypeError, ValueError, OverflowError):
        return
    try:
        check_vectors(v)
    except errors.ParameterError as exc:
        assert exc.name.startswith("params[1, "), exc.name
        return
    assert np.all(np.isfinite(v))


# --- entry points: simulate, the batch, the CLI --------------------------------------------

ENTRY = settings(max_examples=60, deadline=None, database=None, derandomize=True,
                 suppress_health_check=list(HealthCheck))
SIM_KW = {
    "t_final": st.one_of(st.floats(0.001, 0.05), hostile, st.just(1e15), st.just(1e11)),
    "dt": st.one_of(st.sampled_from([1e-4, 5e-4, 1e-3]), hostile, st.just(1e-9)),
    "record_every": st.one_of(st.integers(1, 20), hostile, st.just(10**19), st.just(2**63)),
    "t0": st.one_of(st.just(0.0), st.floats(-1, 1), hostile),
    "x0": st.one_of(st.lists(st.floats(-0.1, 0.1), min_size=4, max_size=4), hostile,
                    st.lists(hostile, max_size=10)),
    "bounds": st.one_of(st.none(), st.just({"zz": 1}), st.just({"z": -1}), st.just({1: 2}),
                        st.dictionaries(st.sampled_from(["z", "w", "q"]), hostile), hostile),
}


def _expected_rows(kw):
    t_final, dt = float(kw.get("t_final", 0.02)), float(kw.get("dt", 1e-4))
    t0, r = float(kw.get("t0", 0.0)), int(kw.get("record_every", 1))
    return int(round((t_final - t0) / dt)) // r + 1


@ENTRY
@given(st.fixed_dictionaries({}, optional=SIM_KW),
       st.fixed_dictionaries({}, optional=SPECS[hc.Reference]),
       st.sampled_from(["limited", "ideal"]), st.sampled_from([0.0, 1.0, 1e6, 1e12]))
def test_simulate_gives_a_correct_result_or_refuses(model, kw, ref, mode, kscale):
    try:
        params = hc.Params(K=np.array(_K_OK) * max(kscale, 1.0) if kscale else _K_OK,
                           actuators=hc.Actuators(mode=mode), reference=hc.Reference(**ref))
        res = model.simulate(params, **{"t_final": 0.02, **kw})
    except errors.SimulationDiverged as exc:
        if exc.partial is not None:
            assert np.all(np.isfinite(exc.partial.states))
            assert np.all(np.isfinite(exc.partial.signals))
        return
    except Exception as exc:  # noqa: BLE001
        assert_clean_refusal(exc, "")
        return
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.signals))
    assert np.all(np.isfinite(res.time))
    assert res.states.shape[0] == _expected_rows({"t_final": 0.02, **kw})
    for k in ("t_final", "dt", "t0"):
        assert not isinstance(kw.get(k, 0.0), NOT_A_NUMBER)


_K_OK = ((-0.3682192, 0.15815238, 0.73784075, 8.3081817),
         (-1.84877315, 0.42037327, 3.06363331, 40.43076286))   # scipy YT at the paper's poles


@ENTRY
@given(st.one_of(st.just("list"), st.just("one"), st.just("raw"), hostile),
       st.one_of(st.none(), hostile,
                 st.lists(st.lists(st.floats(-0.1, 0.1), min_size=4, max_size=4),
                          min_size=1, max_size=3)),
       st.fixed_dictionaries({}, optional={
           "t_final": st.one_of(st.floats(0.001, 0.02), hostile, st.just(1e15)),
           "dt": st.one_of(st.sampled_from([1e-4, 1e-3]), hostile),
           "threads": st.one_of(st.integers(0, 3), hostile),
           "settling": st.one_of(st.booleans(), hostile),
           "engine": st.one_of(st.sampled_from(["auto", "scalar", "simd4"]), hostile),
           "bounds": st.one_of(st.none(), st.just({"z": 10.0}), hostile)}),
       st.fixed_dictionaries({}, optional=SPECS[hc.Reference]),
       st.integers(0, 54), st.one_of(st.floats(-100, 100), hostile))
def test_batch_gives_a_correct_result_or_refuses(kind, x0s, kw, ref, j, value):
    from hssv_casadi.runtime.batch import load_batch

    batch = load_batch()
    try:
        p = hc.Params(K=_K_OK, reference=hc.Reference(**ref))
        if kind == "list":
            params = [p]
        elif kind == "one":
            params = p
        elif kind == "raw":
            params = p.to_vector()[None, :].copy()
            params[0, j] = value
        else:
            params = kind
        args = (params,) if x0s is None else (params, x0s)
        res = batch.run(*args, **{"t_final": 0.01, **kw})
    except Exception as exc:  # noqa: BLE001
        assert_clean_refusal(exc, "")
        return
    assert np.all(np.isfinite(res.x_final))
    assert np.all(res.metric("n_rows") >= 1)
    assert res.n_steps >= 1
    # what ran, the single-run path accepts too (one check for both paths)
    i = 0
    if res.params is not None and not res.diverged[i]:
        tr = res.trajectory(i)
        np.testing.assert_array_equal(tr.states[-1], res.x_final[i])


CLI_TOKENS = st.lists(st.sampled_from(
    ["simulate", "linearize", "design", "roa", "--gain", "abc", "[[1,2],[3]]", "--gain-file",
     "/nonexistent.json", "/tmp", "--t-final", "abc", "1e15", "-1", "0.01", "--dt", "0",
     "5e-324", "--record-every", "0", "10000000000000000000", "--speed", "1e308", "nan",
     "--sigma", "2", "--x0", "1", "0", "--actuators", "ideal", "--seed", "--json",
     "--poles", "--starts", "--controller", "lqr-rate"]), min_size=1, max_size=6)


@settings(max_examples=40, deadline=None, database=None, derandomize=True,
          suppress_health_check=list(HealthCheck))
@given(CLI_TOKENS)
def test_cli_exits_cleanly(argv):
    """Any argv: exit 0 (ran), 2 (refused with one line) or 3 (diverged); no traceback."""
    import contextlib
    import io

    from hssv_casadi.cli import main

    if argv[0] in ("design", "roa") and len(argv) == 1:
        return  # the full default runs: minutes, and not what this test is about
    if argv[0] == "roa" or ("design" in argv[:1] and "--seed" not in argv):
        return
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    assert code in (0, 2, 3), (argv, code, err.getvalue()[-500:])
    assert "Traceback" not in err.getvalue(), argv
    if code == 2:
        assert "error" in err.getvalue().strip().splitlines()[-1], err.getvalue()
