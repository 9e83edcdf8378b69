"""The rate-bounded LMI proved on the whole parameter interval (docs/envelope.md §2), and the
interval arithmetic on CasADi graphs it rests on (analysis/interval.py)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import hssv_casadi as hc
from hssv_casadi.analysis.lpv.interval import enclose
from hssv_casadi.analysis.lpv.lpv_stability import rate_bounded_lyapunov
from hssv_casadi.analysis.lpv.lpv_proof import family_from_expression, loop_family, prove_rate_bounded
from hssv_casadi.base.errors import NoEnclosure, ParameterError
from hssv_casadi.model.profiles import Profile
from hssv_casadi.control.scheduling import design_grid, design_params_at


# --- interval arithmetic ------------------------------------------------------------------
def test_enclosures_contain_every_sampled_value():
    x = ca.SX.sym("x", 2)
    outs = ca.vertcat(x[0] ** 2 - x[0] * x[1], ca.sin(3 * x[0]) * ca.cos(x[1]),
                      ca.exp(-x[0]) / (1 + x[1] ** 2), ca.sqrt(x[0] + 3) ** 1.5,
                      ca.log(x[1] + 5), x[0] ** 3, 1 / (x[1] + 4), ca.fabs(x[0] - 7),
                      ca.if_else(x[0] < 5, x[1], -x[1]), ca.fmax(x[0], 9.0))
    f = ca.Function("f", [x], [outs])
    rng = np.random.default_rng(1)
    lo = rng.uniform(-2.0, 1.5, size=(60, 2))
    hi = lo + rng.uniform(0.0, 1.5, size=(60, 2))
    (L, H), = enclose(f, lo, hi)
    for k in range(60):
        pts = rng.uniform(lo[k], hi[k], size=(300, 2))
        pts[:4] = [lo[k], hi[k], [lo[k, 0], hi[k, 1]], [hi[k, 0], lo[k, 1]]]
        v = np.array(f(pts.T)).T
        assert np.all(v >= L[k]) and np.all(v <= H[k]), k


def test_enclosures_are_exact_where_they_should_be():
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [ca.vertcat(x ** 2, ca.sin(x), ca.cos(x), 2 * x + 1)])
    (L, H), = enclose(f, [[-1.0]], [[2.0]])
    # x^2 on [-1, 2] is [0, 4]; sin reaches 1 at pi/2; cos reaches 1 at 0: up to a few ulps
    np.testing.assert_allclose(L[0], [0.0, np.sin(-1.0), np.cos(2.0), -1.0], atol=1e-14)
    np.testing.assert_allclose(H[0], [4.0, 1.0, 1.0, 5.0], atol=1e-14)
    assert np.all(L[0] <= [0.0, np.sin(-1.0), np.cos(2.0), -1.0])
    assert np.all(H[0] >= [4.0, 1.0, 1.0, 5.0])


@pytest.mark.parametrize("expr, why", [
    (lambda x: 1 / x, "containing 0"),
    (lambda x: ca.if_else(x < 0.5, x, 2 * x), "not decided"),
    (lambda x: ca.fmax(x, 0.5), "not decided"),
    (lambda x: ca.sqrt(x), "reaching 0"),
    (lambda x: ca.fabs(x - 0.5), "not smooth"),
])
def test_no_enclosure_where_not_smooth_or_unbounded(expr, why):
    x = ca.SX.sym("x")
    with pytest.raises(NoEnclosure, match=why):
        enclose(ca.Function("f", [x], [expr(x)]), [[0.0]], [[1.0]])


def test_bad_box_refused():
    x = ca.SX.sym("x")
    with pytest.raises(ParameterError, match="box"):
        enclose(ca.Function("f", [x], [x]), [[1.0]], [[0.0]])


# --- hand-built families ------------------------------------------------------------------
def _bumpy(gain):
    """2x2 family on V in [0, 2]: eigenvalues a(V) +- j, a = -1 + gain g(V)^2 with
    g = V (V - 1) (V - 2): a = -1 at the grid speeds 0, 1, 2 and up to -1 + 0.148 gain
    between them (at V = 0.42 and 1.58)."""
    V = ca.SX.sym("V")
    g = V * (V - 1) * (V - 2)
    a = -1 + gain * g ** 2
    A = ca.vertcat(ca.horzcat(a, 1.0), ca.horzcat(-1.0, a))
    return V, A, family_from_expression(V, A, [0.0, 2.0])


def test_gridded_passes_but_the_family_is_unstable_between_grid_points():
    V, A, fam = _bumpy(20.0)    # a = +1.96 at V = 0.42: unstable there even frozen
    grid = [0.0, 1.0, 2.0]
    As = [np.array(ca.Function("A", [V], [A])(v)) for v in grid]
    assert np.linalg.eigvals(np.array(ca.Function("A", [V], [A])(0.42))).real.max() > 1.0
    old = rate_bounded_lyapunov(As, grid, 0.1)
    assert old["feasible"]                   # the gridded test wrongly passes
    new = prove_rate_bounded(fam, 0.1, 0.0, grid)
    assert new["gridded_feasible"] and not new["proved"]
    assert new["not_proved"] and "no solution" in new["reason"]
    # the refusal names where: the cells around the unstable speeds
    bad = new["not_proved"]
    assert any(a <= 0.42 <= b for a, b in bad) and any(a <= 1.58 <= b for a, b in bad)


def test_a_family_stable_between_grid_points_is_proved_after_refinement():
    _, _, fam = _bumpy(5.0)     # a >= -0.26 everywhere
    v = prove_rate_bounded(fam, 0.1, 0.0, [0.0, 1.0, 2.0])
    assert v["proved"] and v["not_proved"] == [] and v["n_cells"] > 2
    assert v["tightest"] < 1.0
    # a decay beyond what the loosest point allows (0.26) is refused
    assert not prove_rate_bounded(fam, 0.1, 0.3, [0.0, 1.0, 2.0])["proved"]


@pytest.mark.parametrize("gain, stable", [(6.65, True), (7.0, False)])
def test_the_proof_is_sharp_on_the_bump(gain, stable):
    """max a(V) = -1 + gain 4/27 (at V = 1 -+ 1/sqrt 3): -0.015 (stable everywhere) is
    proved, +0.037 (unstable at two speeds between the grid points) refused."""
    v = prove_rate_bounded(_bumpy(gain)[2], 0.1, 0.0, [0.0, 1.0, 2.0])
    assert v["proved"] is stable
    if not stable:
        assert all(any(a <= x <= b for a, b in v["not_proved"])
                   for x in (1 - 1 / np.sqrt(3), 1 + 1 / np.sqrt(3)))


def test_markus_yamabe_refused_at_its_rate_proved_frozen():
    """Frozen eigenvalues -0.25 +- 0.66j at every phi, growing solutions at phi' = 1."""
    phi = ca.SX.sym("phi")
    c, s = ca.cos(phi), ca.sin(phi)
    A = ca.vertcat(ca.horzcat(-1 + 1.5 * c * c, 1 - 1.5 * s * c),
                   ca.horzcat(-1 - 1.5 * s * c, -1 + 1.5 * s * s))
    fam = family_from_expression(phi, A, [0.0, np.pi / 4])
    grid = np.linspace(0.0, np.pi / 4, 9)
    assert prove_rate_bounded(fam, 0.0, 0.05, grid)["proved"]
    v = prove_rate_bounded(fam, 1.0, 0.0, grid)
    assert not v["proved"] and v["not_proved"] == [[0.0, np.pi / 4]]


def test_bad_arguments_refused():
    _, _, fam = _bumpy(5.0)
    with pytest.raises(ParameterError, match="rate"):
        prove_rate_bounded(fam, -1.0)
    with pytest.raises(ParameterError, match="speeds"):
        prove_rate_bounded(fam, 1.0, 0.0, [0.0, 3.0])
    V = ca.SX.sym("V")
    with pytest.raises(ParameterError, match="breaks"):
        family_from_expression(V, ca.SX.eye(2) * V, [1.0, 1.0])


# --- the shipped scheduled loop -----------------------------------------------------------
@pytest.fixture(scope="module")
def pp_family():
    veh = hc.Vehicle()
    grid = design_grid("pp", veh, Profile(speed="0:50,5:100"))
    return grid, loop_family(design_params_at("pp", veh, grid=grid), grid.V_nodes)


def test_the_family_must_know_the_schedule_kinks():
    veh = hc.Vehicle()
    grid = design_grid("pp", veh, Profile(speed="0:50,5:100"))
    with pytest.raises(ParameterError, match="not affine in V"):
        loop_family(design_params_at("pp", veh, grid=grid), [50.0, 100.0])


def test_scheduled_pp_proved_on_the_interval_and_holds_along_the_loop(pp_family):
    """pp scheduled on 50..100 m/s, |V'| <= 10 m/s^2, decay 4.5 (its frozen eigenvalues are
    at most -4.99): proved on the whole interval; along V = 50 + 10 t, with A(V) the exact
    Jacobian of the family (not an interpolation), x' P(V(t)) x decays as certified."""
    grid, fam = pp_family
    speeds = np.linspace(50.0, 100.0, 9)
    v = prove_rate_bounded(fam, 10.0, 4.5, speeds)
    assert v["proved"], v["reason"]
    assert v["not_proved"] == [] and v["interval"] == (50.0, 100.0) and v["tightest"] < 1.0
    # the frozen design cannot reach 4.5 (its frozen eigenvalues reach -3.30): refused
    fro = loop_family(design_params_at("pp", hc.Vehicle(), frozen_at=75.0), [50.0, 100.0])
    assert not prove_rate_bounded(fro, 10.0, 4.5, speeds)["proved"]

    n = fam.n
    P0, P1 = v["P0"], v["P1"]

    def A_of(V):
        k = int(min(np.searchsorted(fam.breaks, V, side="right") - 1, len(fam.pieces) - 1))
        return np.array(fam.pieces[k](V)[0]).reshape(n, n, order="F")

    rng = np.random.default_rng(3)
    x0 = rng.normal(size=n)
    sol = solve_ivp(lambda t, x: A_of(50.0 + 10.0 * t) @ x, (0.0, 5.0), x0, rtol=1e-10,
                    atol=1e-12, dense_output=True, method="DOP853")
    ts = np.linspace(0.0, 5.0, 101)
    w = np.array([sol.sol(t) @ (P0 + (10.0 * t - 25.0) / 25.0 * P1) @ sol.sol(t) for t in ts])
    assert np.all(w > 0)
    assert np.all(w[1:] <= w[0] * np.exp(-2.0 * 4.5 * ts[1:]) * (1.0 + 1e-6))


def test_report_states_proved_or_where_not():
    from hssv_casadi.report.envelope_section import lmi_markdown
    base = {"max_frozen_real_part": -3.0, "decay_pdlf_rate10": 2.5, "decay_common_P": 1.0,
            "proved_on": [50.0, 100.0], "proof_cells": 40}
    md = lmi_markdown({("pp", "grid"): {**base, "decay_proved_rate10": 2.4,
                                        "not_proved_on": []},
                       ("pp", "frozen75"): {**base, "decay_proved_rate10": 0.0,
                                            "not_proved_on": [[50.0, 62.5]]}})
    rows = md.splitlines()[2:]
    assert "| 2.400 | [50, 100] | 40 |" in rows[0]
    assert "| 0.000 | not proved on [50, 62.5] |" in rows[1]
