"""Property-based guards of issue 20's classes (the short, permanent version of the MPC and
sweep parts of `make fuzz`): MpcOptions builds or refuses cleanly; the MPC's run gives the
rows asked, finite, or refuses with the project's own error (never a servo start beyond the
limit flown); a sweep's pre-check refuses exactly the boxes holding an invalid sample."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

import hssv_casadi as hc
from hssv_casadi import errors, mpc
from hssv_casadi.studies import Grid, LatinHypercube, Sweep
from hssv_casadi.studies.editing import apply_sample

OWN = errors.HssvError
FAST = settings(max_examples=60, deadline=None, database=None, derandomize=True,
                suppress_health_check=list(HealthCheck))
RUNS = settings(max_examples=25, deadline=None, database=None, derandomize=True,
                suppress_health_check=list(HealthCheck))

hostile = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**20, 10**20),
    st.sampled_from([0, -0.0, 1e-320, 1e308, True, False, "0.005", "20", None, 1j, [0.1],
                     {"a": 1}, np.bool_(True), np.float64("nan")]))


def near(lo, hi):
    return st.one_of(st.floats(min_value=lo, max_value=hi), hostile)


OPTIONS = {"horizon": st.one_of(st.integers(-1, 8), st.just(201), hostile),
           "period": st.one_of(st.sampled_from([5e-3, 1e-3, 5.05e-3]), hostile),
           "solver": st.one_of(st.sampled_from(["rti", "fatrop", "ipopt"]), hostile),
           "qp": st.one_of(st.sampled_from(["piqp", "osqp", "hpipm"]), hostile),
           "cascade": st.one_of(st.booleans(), hostile), "z_ref": near(-1, 1),
           "estimator_gain": near(0, 1), "max_depth_error": near(0, 1),
           "offset_free": st.one_of(st.booleans(), hostile)}
NOT_A_NUMBER = (str, bytes, bool, np.bool_, type(None), complex, list, dict)


@FAST
@given(st.fixed_dictionaries({}, optional=OPTIONS))
def test_mpc_options_build_or_refuse_cleanly(kw):
    try:
        o = mpc.MpcOptions(**kw)
    except OWN:
        return
    for k in ("horizon", "period", "z_ref", "estimator_gain", "max_depth_error"):
        if k in kw:
            assert not isinstance(kw[k], NOT_A_NUMBER), (k, kw[k])
            assert math.isfinite(float(getattr(o, k))) or k == "max_depth_error"
    for k in ("cascade", "offset_free"):
        if k in kw:
            assert isinstance(kw[k], (bool, np.bool_)), (k, kw[k])


SERVO = st.floats(-1.2, 1.2)
RUN = {"t_final": st.one_of(st.sampled_from([0.01, 0.02]),
                            st.sampled_from([0, -1, 1e6, 1e15, float("nan"), True, "0.1"])),
       "dt": st.one_of(st.sampled_from([1e-4, 5e-4, 5e-3]), hostile),
       "record_every": st.one_of(st.integers(1, 12), st.just(10**19), hostile),
       "x0": st.one_of(st.lists(st.floats(-0.1, 0.1), min_size=4, max_size=4),
                       st.tuples(st.floats(-0.1, 0.1), st.floats(-0.3, 0.3), st.just(0.0),
                                 st.just(0.0), SERVO, SERVO, st.just(0.0), st.just(0.0),
                                 st.just(0.0)).map(list), hostile)}


@RUNS
@given(st.fixed_dictionaries({}, optional=RUN), st.sampled_from(["rti", "fatrop", "ipopt"]),
       st.sampled_from(["limited", "ideal"]))
def test_the_mpc_run_is_correct_or_refused(model, kw, solver, mode):
    params = hc.Params(actuators=hc.Actuators(mode=mode))
    try:
        res = mpc.simulate_mpc(params, mpc.MpcOptions(horizon=4, solver=solver), model=model,
                               **{"t_final": 0.01, **kw})
    except OWN:
        return
    x0 = kw.get("x0")
    if isinstance(x0, list) and len(x0) == 9:
        assert max(abs(x0[4]), abs(x0[5])) <= params.actuators.delta_max, x0
    assert np.all(np.isfinite(res.states)) and np.all(np.isfinite(res.signals))
    n = int(round(kw.get("t_final", 0.01) / kw.get("dt", 1e-4))) // kw.get("record_every", 1)
    assert res.states.shape[0] == n + 1


BASE = hc.Params(actuators=hc.Actuators(mode="ideal"))


@FAST
@given(st.floats(1.0, 2.4), st.floats(0.0, 0.6), st.floats(0.02, 0.036), st.floats(0.0, 0.01),
       st.sampled_from(["grid", "lhs"]), st.integers(1, 4))
def test_the_sweep_precheck_refuses_exactly_the_invalid_samples(L, dL, s, ds, kind, n):
    """Over boxes of (L, sigma), many with a corner and no end outside the valid set: the
    pre-check run_sweep makes before its first write refuses the sweep iff some sample is
    not a valid vehicle (what a worker would have found mid-sweep)."""
    ranges = {"vehicle.L": (L, L + dL + 1e-6), "vehicle.sigma": (s, s + ds + 1e-6)}
    samples = (Grid({k: list(np.linspace(*v, n)) for k, v in ranges.items()})
               if kind == "grid" else LatinHypercube(ranges, n=n * n, seed=1))
    try:
        sw = Sweep(base=BASE, samples=samples, t_final=0.01)
    except OWN:        # an end of a range alone: refused when the Sweep is made
        return
    invalid = []
    for row in sw.sample_values():
        try:
            apply_sample(BASE, np.zeros(9), sw.samples.names, row)
        except OWN:
            invalid.append(row)
    try:
        sw.check_samples()
        refused = False
    except errors.ParameterError as exc:
        refused = True
        assert exc.name.startswith("sample ")
    assert refused == bool(invalid)
