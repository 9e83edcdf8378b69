"""Operating points and linearisation (issue 3): trims, exact Jacobians against central
differences at random operating points away from the planing switches."""

import dataclasses
import math

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.analysis.linear.linearize import linearize, linearize_trim, plant_rhs_value
from hssv_casadi.analysis.linear.trim import level_trim, operating_point, planing_trims, trim


def random_params(rng):
    v = hc.Vehicle(V=rng.uniform(50.0, 100.0), sigma=rng.uniform(0.022, 0.034),
                   convention=str(rng.choice(["consistent", "published"])))
    return hc.Params(vehicle=v)


def random_state(rng, params, contact: bool):
    """x with |w| either below 80 % of the planing onset or between 120 % of it and 5 m/s:
    at least 20 % of the onset away from the kink, and (in contact) away from w = 0."""
    onset = params.vehicle.planing_onset_w
    if contact:
        w = rng.uniform(1.2 * onset, max(5.0, 1.5 * onset)) * rng.choice([-1.0, 1.0])
    else:
        w = rng.uniform(-0.8, 0.8) * onset
    return np.array([rng.normal(0, 0.1), w, rng.normal(0, 0.5), rng.normal(0, 0.05)])


def central_differences(params, x, u):
    """(A, B) by central differences, step h_j = 1e-6 max(1, |v_j|): truncation
    h^2 |f'''| / 6 and rounding eps |f| / h are both below 1e-8 of the entries here."""
    n, m = x.size, u.size
    A, B = np.empty((n, n)), np.empty((n, m))
    for j in range(n):
        h = 1e-6 * max(1.0, abs(x[j]))
        e = np.zeros(n)
        e[j] = h
        A[:, j] = (plant_rhs_value(params, x + e, u) - plant_rhs_value(params, x - e, u)) / (2 * h)
    for j in range(m):
        h = 1e-6 * max(1.0, abs(u[j]))
        e = np.zeros(m)
        e[j] = h
        B[:, j] = (plant_rhs_value(params, x, u + e) - plant_rhs_value(params, x, u - e)) / (2 * h)
    return A, B


@pytest.mark.parametrize("contact", [False, True])
def test_linearisation_against_central_differences(contact):
    rng = np.random.default_rng(31 + contact)
    for _ in range(12):
        params = random_params(rng)
        x = random_state(rng, params, contact)
        u = rng.normal(0, 0.05, size=2)
        sys = linearize(params, x, u)
        A_fd, B_fd = central_differences(params, x, u)
        # docs/model.md §10: 1e-6 relative (entries near zero: relative to max(|entry|, 1))
        for M, F in ((sys.A, A_fd), (sys.B, B_fd)):
            scale = np.maximum(np.abs(M), 1.0)
            assert np.max(np.abs(M - F) / scale) < 1e-6
        if contact:                       # in contact the planing slope is in A's w column
            no_contact = linearize(params, np.array([x[0], 0.0, x[2], x[3]]), u)
            assert abs(sys.A[1, 1] - no_contact.A[1, 1]) > 1.0


def test_statespace_names_and_orders():
    sys = linearize(hc.Params(), order="benchmark")
    assert sys.state_labels == ["z", "theta", "w", "q"]
    assert sys.input_labels == ["delta_f", "delta_c"]
    assert sys.output_labels == ["z", "theta", "w", "q"]
    with pytest.raises(hc.ParameterError, match=r"order = 'nose' .*'paper' or 'benchmark'"):
        linearize(hc.Params(), order="nose")


@pytest.mark.parametrize("convention, ref", [("consistent", (1.8412, 5.6910)),
                                             ("published", (7.5322, -5.6910))])
def test_trim_matches_model_md(convention, ref):
    params = hc.Params(vehicle=hc.Vehicle(convention=convention))
    t = trim(params)
    # docs/model.md prints 4 decimals (deg): half a unit of the last digit
    assert math.degrees(t.delta_c) == pytest.approx(ref[0], abs=5e-5)
    assert math.degrees(t.delta_f) == pytest.approx(ref[1], abs=5e-5)
    assert t.within_limits and not t.planing_contact and t.planing_force == 0.0
    assert t.residual <= 1e-12 * 9.81 * 10
    assert level_trim(params) == {"delta_c": t.delta_c, "delta_f": t.delta_f,
                                  "within_limits": True}
    # level flight: f(x, u) = 0 at the trim
    np.testing.assert_allclose(plant_rhs_value(params, t.x, t.u), 0.0, atol=1e-12)


def test_trim_in_planing_contact():
    params = hc.Params()
    t = trim(params, w=3.0)
    assert t.planing_contact and t.immersion > 0
    assert t.planing_force == pytest.approx(-1929.13, abs=0.01)     # docs/model.md §4
    assert t.x[3] == pytest.approx(3.0 / 75.0)                       # theta = w/V
    assert t.residual <= 1e-9
    np.testing.assert_allclose(plant_rhs_value(params, t.x, t.u), 0.0, atol=1e-9)
    sys = linearize_trim(t)
    A_fd, B_fd = central_differences(params, np.asarray(t.x), np.asarray(t.u))
    assert np.max(np.abs(sys.A - A_fd) / np.maximum(np.abs(sys.A), 1)) < 1e-6
    family = planing_trims(params, n=5)
    assert len(family) == 5 and all(p.planing_contact for p in family)
    # sigma = 0.022: the cavity is wider, contact only above 2.78 m/s; at 0.034 from 0.9 m/s
    assert operating_point(75, 0.022, w=2.5).planing_contact is False
    assert operating_point(75, 0.034, w=2.5).planing_contact is True


def test_trim_limits_flag():
    slow = operating_point(V=35.0, sigma=0.03)
    assert not slow.within_limits and slow.limit_margin < 0       # about 26 deg of fin
    assert math.degrees(slow.delta_f) > 20.0
    assert operating_point(V=100.0, sigma=0.03).within_limits
    d = slow.as_dict()
    assert d["within_limits"] is False and d["V"] == 35.0


@pytest.mark.parametrize("call, match", [
    (lambda: operating_point(75.0, 0.04), r"Vehicle\.sigma = 0\.04 .*K2 radicand"),
    (lambda: operating_point(75.0, 0.015), r"Vehicle\.sigma = 0\.015 .*K1"),
    (lambda: operating_point(-5.0, 0.03), r"Vehicle\.V = -5\.0"),
    (lambda: trim(hc.Params(), w=float("nan")), r"w = nan .*finite"),
    (lambda: trim(hc.Params(), w="fast"), r"w = 'fast' .*real number"),
    (lambda: trim(hc.Params(), w=hc.Vehicle().planing_onset_w),
     r"w = .*away from the planing onset 1\.64064"),
    (lambda: trim(hc.Params(vehicle=hc.Vehicle(n=0.0))),
     r"params = .*n = 0\.0.*no trim"),
    (lambda: trim("params"), r"params = 'params' .*Params"),
])
def test_bad_operating_points(call, match):
    with pytest.raises(hc.ParameterError, match=match):
        call()


def test_trim_point_is_frozen():
    t = trim()
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.u = None
    with pytest.raises(ValueError):
        t.u[0] = 1.0
