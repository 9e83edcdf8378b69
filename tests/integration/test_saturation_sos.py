"""Quartic (sum-of-squares) certificates with both servo limits and the contraction test
(docs/saturation.md §8-9): the form algebra against direct evaluation, the textbook region,
the strict certificate of sat-lmi's law against its ellipsoid, the numpy re-check (which must
refuse a tampered solution), the simulation check (which must pass, and fail on an inflated
region), the necessary condition, the refusals."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from hssv_casadi.control import controllers
from hssv_casadi.analysis.saturation import saturation_lmi as sat
from hssv_casadi.analysis.saturation import saturation_sos as ss
from hssv_casadi.analysis.saturation.sos import QuarticForms, certified_min_eig
from hssv_casadi.cli import main
from hssv_casadi.base.errors import CertificateBug, LmiSolverFailure, ParameterError
from hssv_casadi.studies import saturation_checks as chk
from hssv_casadi.studies.contraction import contraction_test
from test_saturation import scalar_loop


def _m2(space, z):
    return np.array([np.prod(z ** np.array(a)) for a in space.m2])


def test_form_algebra_against_direct_evaluation():
    rng = np.random.default_rng(0)
    big, small = QuarticForms(5), QuarticForms(3)
    Z = rng.standard_normal((6, 5))
    S, H = (m + m.T for m in rng.standard_normal((2, 5, 5)))
    quad = lambda M: np.einsum("ki,ij,kj->k", Z, M, Z)  # noqa: E731
    tol = 1e-11 * (1 + np.abs(quad(S) * quad(H)).max())
    assert np.allclose(big.evaluate(big.product(S, H), Z), quad(S) * quad(H), atol=tol)
    g = rng.standard_normal(5)
    assert np.allclose(big.evaluate(big.fourth_power(g), Z), (Z @ g) ** 4, rtol=1e-12,
                       atol=1e-10)
    Q = rng.standard_normal((len(big.m2),) * 2)
    Q = Q @ Q.T
    c = big.gram_map() @ Q.flatten(order="F")
    for z in Z:
        assert big.evaluate(c, z[None])[0] == pytest.approx(_m2(big, z) @ Q @ _m2(big, z),
                                                            rel=1e-12)
        G = big.quadratic_square_gram(S)
        assert _m2(big, z) @ G @ _m2(big, z) == pytest.approx((z @ S @ z) ** 2, rel=1e-12)
    # grad p . (F z) against a central difference, and the embedding
    cp_ = rng.standard_normal(small.size)
    F = rng.standard_normal((3, 5))
    D, E = big.gradient_field_map(small, F), big.embed_map(small)
    for z in Z:
        x, h = z[:3], 1e-6
        num = (small.evaluate(cp_, (x + h * F @ z)[None]) -
               small.evaluate(cp_, (x - h * F @ z)[None]))[0] / (2 * h)
        assert big.evaluate(D @ cp_, z[None])[0] == pytest.approx(num, rel=1e-6, abs=1e-6)
        assert big.evaluate(E @ cp_, z[None])[0] == pytest.approx(
            small.evaluate(cp_, x[None])[0], rel=1e-12)
    # the corrected Gram reproduces the polynomial exactly; a non-SOS form is refused
    target = c + 1e-6 * rng.standard_normal(big.size)
    Gc = big.corrected_gram(target, Q)
    assert np.allclose(big.gram_map() @ Gc.flatten(order="F"), target, rtol=0, atol=1e-12)
    assert certified_min_eig(big, c, Q) > 0
    neg = big.fourth_power(np.eye(5)[0]) * -1.0          # -z1^4
    assert certified_min_eig(big, neg, np.zeros_like(Q)) < 0
    with pytest.raises(ParameterError, match="F"):
        big.gradient_field_map(small, np.zeros((2, 5)))
    with pytest.raises(ParameterError, match="N"):
        QuarticForms(0)


@pytest.mark.parametrize("a,b,k", [(1.0, 1.0, -3.0), (0.5, 2.0, -1.0), (2.0, 1.0, -10.0)])
def test_scalar_textbook_region(a, b, k):
    # x' = a x + b sat(k x): the exact region is |x| < b/a and the sector condition is
    # lossless for one state, so the quartic's intercept approaches b/a from below (margin
    # 1e-7 on the Gram matrices, solver tolerance 1e-8: 1e-5 allowed, as for the ellipsoid)
    c = ss.certify_sos(scalar_loop(a, b, k), alpha=0.0, directions={"z": b / a},
                       iterations=0)
    r = c.intercepts()["z"]
    assert b / a * (1 - 1e-5) <= r <= b / a


@pytest.fixture(scope="module")
def strict():
    loop = sat.saturated_loop(controllers.saturation_lmi().params(), name="sat-lmi")
    return loop, ss.certify_sos(loop, alpha=2.0, iterations=0)


def test_strict_quartic_beats_its_ellipsoid(strict):
    loop, c = strict
    # p = V^2 of the start's ellipsoid is feasible: the quartic is at least as large, and
    # measured 0.757 against 0.728 (docs/saturation.md §8)
    assert c.eta > c.ellipsoid_eta * 1.02
    ic = c.intercepts()
    for k, v in c.directions.items():
        assert ic[k] >= c.eta * v * (1 - 1e-9)
    r = c.residuals
    assert r["p_min_eig"] > 0 and r["decrease_min_eig"] > 0 and min(r["inclusion_min_eig"]) > 0
    # gauge: homogeneous of degree one, 0.99 on the boundary samples
    rng = np.random.default_rng(2)
    x = c.x_eq + 0.1 * rng.standard_normal(c.n)
    assert c.gauge(c.x_eq + 3 * (x - c.x_eq))[0] == pytest.approx(3 * c.gauge(x)[0], rel=1e-9)
    assert np.allclose(c.gauge(c.sample(5, rng, boundary=True, scale=0.99)), 0.99, rtol=1e-9)
    assert np.all(c.gauge(c.sample(20, rng)) <= 1.0)
    d = c.as_dict()
    assert d["eta"] == c.eta and len(d["coeffs"]) == len(d["exponents"]) == 126


def test_simulation_check_passes_and_catches_an_inflated_region(strict):
    loop, c = strict
    chk.check(c, loop, n_inside=20, n_boundary=20).require()
    big = dataclasses.replace(c, coeffs=c.coeffs / 81.0)      # 3 x every half-width
    with pytest.raises(CertificateBug):
        chk.check(big, loop, n_inside=0, n_boundary=40).require()


def test_numpy_check_refuses_a_tampered_solution():
    # on the scalar loop (a solve of milliseconds): a solution passes, and each tampering is
    # refused by the condition it breaks
    loop = scalar_loop(1.0, 1.0, -3.0)
    dirs, vecs = sat.direction_vectors(loop, {"z": 1.0})
    base = sat.certify(loop, objective="axes", directions=dirs)
    T = np.linalg.inv(np.linalg.cholesky(base.P).T)
    st = ss._setup(loop, T)
    g = np.vstack([base.G1[0] @ T / loop.u0[0], base.G2[0] @ T / loop.rate_max[0]])
    sol, *_ = ss._solve_sos(st, g, 0.0, [np.linalg.solve(T, v) for v in vecs], 1e-7, None)
    c_p, S, grams = sol
    assert ss.check_sos(st, c_p, S, g, 0.0, grams)["decrease_min_eig"] > 0
    # the region inflated: p, its multipliers and Gram matrices halved consistently, so the
    # form stays positive and decreasing and only the inclusions fail
    half = {"p": grams["p"] / 2, "decrease": grams["decrease"] / 2,
            "inclusion": grams["inclusion"]}
    with pytest.raises(LmiSolverFailure, match="inclusion"):
        ss.check_sos(st, c_p / 2.0, [s / 2 for s in S], g, 0.0, half)
    with pytest.raises(LmiSolverFailure, match="positive definite"):
        ss.check_sos(st, -c_p, S, g, 0.0, grams)                 # p negative
    with pytest.raises(LmiSolverFailure, match="decrease"):
        ss.check_sos(st, c_p, S, g, 3.0, grams)                  # a decay claimed, not shown


def test_contraction_test_bounds_every_strict_region(strict):
    loop, _ = strict
    ct = contraction_test(loop, alpha=2.0, etas=(0.5, 1.5), generations=1)
    assert [r["passed"] for r in ct.rows] == [True, False]
    assert ct.largest_passing == 0.5 and ct.smallest_failing == 1.5
    assert ct.as_dict()["rows"][1]["generations"][0]["not_converged"] > 0
    with pytest.raises(ParameterError, match="etas"):
        contraction_test(loop, etas=())
    with pytest.raises(ParameterError, match="taus"):
        contraction_test(loop, taus=(0.0,))
    with pytest.raises(ParameterError, match="generations"):
        contraction_test(loop, generations=0)
    with pytest.raises(ParameterError, match="alpha"):
        contraction_test(loop, alpha=float("nan"))


def test_refusals(strict):
    loop, _ = strict
    with pytest.raises(ParameterError, match="loop"):
        ss.certify_sos("sat-lmi")
    with pytest.raises(ParameterError, match="alpha"):
        ss.certify_sos(loop, alpha=-1.0)
    for bad in (True, -1, 21, 2.0):
        with pytest.raises(ParameterError, match="iterations"):
            ss.certify_sos(loop, iterations=bad)
    with pytest.raises(ParameterError, match="seed"):
        ss.certify_sos(loop, seed=-3)
    with pytest.raises(ParameterError, match="directions"):
        ss.certify_sos(loop, directions={"depth": 3.0})


def test_cli_sos(capsys):
    rc = main(["design", "--saturation", "--certificate", "sos", "--planing", "sector"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--certificate" in err[0]
    assert main(["roa", "--sos"]) == 2
    assert "--sos" in capsys.readouterr().err
    assert main(["roa", "--limits", "--controller", "pp-slow", "--sos-iterations", "1"]) == 2
    assert "only with --sos" in capsys.readouterr().err
    rc = main(["roa", "--limits", "--controller", "pp-slow", "--sos", "--sos-iterations", "0",
               "--samples", "4", "--grid", "0", "--planing", "slab", "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)["designs"][0]
    q = d["certificates"]["sos"]
    assert q["eta"] >= q["ellipsoid_eta"] and q["intercepts"]["z"] > 0
    assert d["simulation_check"]["sos"]["all_converged"]


def test_the_same_certificate_is_solved_once(strict):
    """certify_sos is a pure function of its inputs: the same loop and settings give the
    same certificate object without a second solve; any other input, a new solve."""
    loop, c = strict
    assert ss.certify_sos(loop, alpha=2.0, iterations=0) is c
    assert ss._cache_key(loop, 2.0, None, 0, 20221115, None) \
        != ss._cache_key(loop, 2.0, None, 1, 20221115, None)
    other = dataclasses.replace(loop, u0=loop.u0 * 0.99)
    assert ss._cache_key(other, 2.0, None, 0, 20221115, None) \
        != ss._cache_key(loop, 2.0, None, 0, 20221115, None)
