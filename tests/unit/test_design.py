"""Robust pole assignment (issue 3): random systems, the gradient, bad inputs, the paper's
problem and its printed gain."""

import math

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.analysis.linear import conditioning as C
from hssv_casadi.analysis.design import optimise as O
from hssv_casadi.analysis.design import placement as P
from hssv_casadi.analysis.linear.linearize import plant_jacobians
from hssv_casadi.analysis.design.placement import robust_place
from hssv_casadi.base.errors import DesignNotAccepted, PlacementError
from hssv_casadi.base.paper import PAPER_K, PAPER_POLES

EPS = np.finfo(float).eps


def random_problem(rng, n, m, n_pairs):
    """A random (A, B) with n_pairs complex pairs and real poles in [-5, -0.5]."""
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    poles = []
    for _ in range(n_pairs):
        a, b = -rng.uniform(0.5, 5.0), rng.uniform(0.5, 5.0)
        poles += [complex(a, b), complex(a, -b)]
    while len(poles) < n:
        poles.append(-rng.uniform(0.5, 5.0))
    return A, B, poles


def real_block_lambda(poles_in_x_order):
    """The real block-diagonal Lambda for X's columns (a pair: [[a, b], [-b, a]])."""
    n = len(poles_in_x_order)
    L = np.zeros((n, n))
    j = 0
    while j < n:
        q = poles_in_x_order[j]
        if q.imag == 0:
            L[j, j] = q.real
            j += 1
        else:
            L[j:j + 2, j:j + 2] = [[q.real, q.imag], [-q.imag, q.real]]
            j += 2
    return L


CASES = [(n, m, k) for n in range(3, 7) for m in range(1, 4) for k in (0, 1) if m <= n]


@pytest.mark.parametrize("n, m, n_pairs", CASES)
def test_random_controllable_systems(n, m, n_pairs):
    rng = np.random.default_rng(1000 * n + 10 * m + n_pairs)
    # Closed-loop poles can be computed to 1e-8 only if kappa eps ||A + B K|| / |lambda| is
    # well below 1e-8: draw (seeded) until YT's kappa_F is below 1e4, which guarantees it.
    for _ in range(50):
        A, B, poles = random_problem(rng, n, m, n_pairs)
        yt = P._baseline("scipy YT", A, B, np.asarray(poles, complex))
        if yt.K is not None and yt.kappa_F < 1e4:
            break
    res = robust_place(A, B, poles, n_random_starts=3, seed=1)
    assert res.accepted, res.reason
    K = np.asarray(res.K)
    assert K.shape == (m, n) and np.isrealobj(K) and np.isrealobj(res.X)
    # independent check of the poles (not the result's own matching)
    lam = np.linalg.eigvals(A + B @ K)
    achieved, err = C.match_poles(lam, poles)
    assert err <= 1e-8, (achieved, poles)
    # X really is an eigenvector matrix of A + B K: (A + B K) X = X Lambda_real
    L = real_block_lambda(list(res.requested_poles))
    resid = np.linalg.norm((A + B @ K) @ res.X - res.X @ L) / (
        np.linalg.norm(A + B @ K) * np.linalg.norm(res.X))
    assert resid < 1e3 * n * EPS * res.kappa_2
    # kappa_F no worse than scipy YT's (kappa_F of the same K: min over column scaling),
    # to the rounding of a condition number computed through an inverse (n eps kappa_2)
    slack = 100 * n * EPS * max(res.kappa_2, yt.kappa_2_unit)
    assert res.kappa_F <= yt.kappa_F * (1 + slack)
    # and the unit-column kappa_F of the robust design is no worse than YT's unit-column one
    assert res.kappa_F_unit <= yt.kappa_F_unit * (1 + slack)
    # the optimum's own kappa_F(X) is the min over scaling of its K's eigenvectors
    assert res.kappa_F == pytest.approx(C.conditioning(A + B @ K).kappa_F, rel=1e-6)


def test_robust_strictly_better_somewhere():
    """With m >= 2 there is freedom beyond scaling; the search must use it (YT is not the
    optimum in general): on the paper's problem it is strictly better."""
    A, B = plant_jacobians(hc.Params())
    res = robust_place(A, B, PAPER_POLES)
    assert res.kappa_F < 0.99 * res.baseline("scipy YT").kappa_F


def test_gradient_against_central_differences():
    rng = np.random.default_rng(7)
    for n, m, pairs in ((5, 2, 1), (4, 3, 2), (6, 2, 0), (4, 1, 1)):
        A, B, poles = random_problem(rng, n, m, pairs)
        prob = P._problem(*P.validate_problem(A, B, poles))
        for _ in range(3):
            theta = rng.standard_normal(prob.n_theta)
            phi, g = P.log_kappa2_and_gradient(prob, theta)
            h = 1e-6 * np.linalg.norm(theta)
            fd = np.empty_like(g)
            for j in range(theta.size):
                e = np.zeros_like(theta)
                e[j] = h
                fd[j] = (P.log_kappa2_and_gradient(prob, theta + e)[0]
                         - P.log_kappa2_and_gradient(prob, theta - e)[0]) / (2 * h)
            # rounding eps |phi| / h ~ 1e-9, truncation h^2 |phi'''| ~ 1e-12: 1e-7 of ||g||
            assert np.max(np.abs(fd - g)) <= 1e-7 * np.linalg.norm(g), (n, m, pairs)
            # phi is invariant under a common scaling of theta: Euler, g . theta = 0
            assert abs(g @ theta) <= 1e-10 * np.linalg.norm(g) * np.linalg.norm(theta)


def test_line_search_and_bfgs_on_a_quadratic():
    rng = np.random.default_rng(3)
    M = rng.standard_normal((5, 5))
    H = M @ M.T + 5 * np.eye(5)
    b = rng.standard_normal(5)
    x_star = np.linalg.solve(H, b)

    def f(x):
        return 0.5 * x @ H @ x - b @ x, H @ x - b

    x0 = np.ones(5)
    phi0, g0 = f(x0)
    d = -g0
    alpha, fa = O.armijo_goldstein(lambda a: f(x0 + a * d)[0], phi0, float(g0 @ d))
    slope = float(g0 @ d)
    assert phi0 + 0.9 * alpha * slope <= fa <= phi0 + 0.1 * alpha * slope   # Goldstein
    res = O.bfgs_minimise(f, x0, gtol=1e-12)
    assert res.converged
    np.testing.assert_allclose(res.theta, x_star, rtol=1e-8, atol=1e-10)


def test_paper_poles_design():
    """docs/model.md §6/10: robust kappa_F <= YT's (YT about 71.2 with unit
    eigenvectors) and the poles to 1e-8."""
    A, B = plant_jacobians(hc.Params())
    res = robust_place(A, B, PAPER_POLES)
    yt = res.baseline("scipy YT")
    assert yt.kappa_F_unit == pytest.approx(71.2147, abs=1e-3)     # the "about 71"
    assert res.kappa_F_unit <= yt.kappa_F_unit
    assert res.kappa_F <= yt.kappa_F
    assert res.pole_error_rel <= 1e-8
    lam = np.sort(np.linalg.eigvals(A + B @ res.K).real)
    np.testing.assert_allclose(lam, sorted(PAPER_POLES), rtol=1e-8)
    # every baseline is on the same problem and places the poles
    for b in res.baselines:
        assert b.places_poles, b
    # control.place is a YT wrapper: the same K
    np.testing.assert_allclose(res.baseline("control.place").K, yt.K, rtol=1e-10)
    assert res.accepted and res.converged
    # reproducible
    res2 = robust_place(A, B, PAPER_POLES)
    np.testing.assert_array_equal(res.K, res2.K)


def test_paper_k_preset_is_as_printed_and_does_not_place_the_poles():
    assert PAPER_K == ((100.1615, -1.2001, -3.2425, -50.02),
                       (-3.4707, 0.4148, 1.0375, 62.8821))
    for conv in ("consistent", "published"):
        A, B = plant_jacobians(hc.Params(vehicle=hc.Vehicle(convention=conv)))
        lam = P.gain_eigenvalues(A, B, PAPER_K)
        _, err = C.match_poles(lam, PAPER_POLES)
        assert err > 0.1                          # nowhere near -5, -15, -58, -178
        assert lam.real.max() > 0.0               # it destabilises (docs/model.md §6)


def test_scenarios_gain_defaults_to_robust():
    from hssv_casadi.control.controllers import pole_placement_gain

    A, B = plant_jacobians(hc.Params())
    K = pole_placement_gain()
    np.testing.assert_array_equal(K, robust_place(A, B, PAPER_POLES).K)
    np.testing.assert_allclose(pole_placement_gain(method="YT"),
                               P.place_scipy(A, B, PAPER_POLES, "YT")[0])
    with pytest.raises(hc.ParameterError, match=r"method = 'LQR' .*robust"):
        pole_placement_gain(method="LQR")


A2 = np.array([[0.0, 1.0], [2.0, -1.0]])
B2 = np.array([[0.0], [1.0]])


@pytest.mark.parametrize("A, B, poles", [
    # the eigenvalue 2 is uncontrollable: requested among the poles, it stays; the rest move
    (np.diag([-1.0, 2.0]), np.array([[1.0], [0.0]]), [-3.0, 2.0]),
    (np.array([[0.0, 1.0, 0.0], [-2.0, -3.0, 0.0], [0.0, 0.0, -0.5]]),
     np.array([[0.0], [1.0], [0.0]]), [-0.5, -4.0, -5.0]),
    (np.array([[1.0, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0],
               [0.0, 0.0, -4.0, 0.0]]),
     np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 0.0]]), [-1.0, -2.0, 2j, -2j]),
])
def test_placement_keeps_a_requested_uncontrollable_mode(A, B, poles):
    """A mode no gain moves, requested among the poles, stays; the others are placed."""
    res = robust_place(A, B, poles, strict=False)
    got = np.sort_complex(np.linalg.eigvals(A + B @ res.K))
    want = np.sort_complex(np.asarray(poles, complex))
    np.testing.assert_allclose(got, want, atol=1e-8)
    assert np.all(np.isfinite(res.K))


@pytest.mark.parametrize("A, B, poles, match", [
    (np.diag([-1.0, 2.0]), np.array([[1.0], [0.0]]), [-1.0, -2.0],
     r"\(A, B\) = 'numerically uncontrollable at tolerance .*: the eigenvalue 2.*a "
     r"controllable pair, or poles that include that eigenvalue"),
    (np.zeros((3, 3)), np.array([[1.0], [0.0], [0.0]]), [-1.0, -2.0, -3.0],
     r"uncontrollable"),
    (np.diag(np.ones(2), 1), np.array([[0.0], [0.0], [1.0]]), [-1.0, -1.0, -2.0],
     r"poles = .*no pole repeated more than rank\(B\) = 1 times \(\(-1\+0j\) is repeated "
     r"2 times\)"),
    (A2, B2, [-1 + 1j, -2.0], r"poles = .*closed under complex conjugation"),
    (A2, B2, [-1 + 1j, -1 + 1j], r"closed under complex conjugation"),
    (A2, B2, [-1.0, -2.0, -3.0], r"poles = .*n = 2 poles"),
    (A2, B2, [[-1.0, -2.0]], r"poles = .*1-D sequence"),
    (A2, B2, [-1.0, float("nan")], r"poles = .*finite"),
    (np.ones((2, 3)), B2, [-1.0, -2.0], r"A = 'array of shape \(2, 3\)'.*square"),
    (A2, np.ones((3, 1)), [-1.0, -2.0], r"B = 'array of shape \(3, 1\)'.*\(2, m\)"),
    (A2, np.zeros((2, 1)), [-1.0, -2.0], r"B = 'a zero matrix'"),
    (A2, [[0.0], ["x"]], [-1.0, -2.0], r"B = .*real matrix"),
    ([[0.0, float("inf")], [0.0, 0.0]], B2, [-1.0, -2.0], r"A = .*finite entries"),
])
def test_bad_inputs(A, B, poles, match):
    with pytest.raises(PlacementError, match=match) as info:
        robust_place(A, B, poles)
    assert isinstance(info.value, ValueError)


def test_rank_deficient_b_is_reduced():
    """B with a repeated column has rank 1: a pole may appear once; the gain acts in B's
    column space and still places the poles."""
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, -2.0, 0.5]])
    b = np.array([[0.0], [0.0], [1.0]])
    B = np.hstack([b, 2 * b])
    res = robust_place(A, B, [-1.0, -2.0, -3.0])
    assert np.sort(np.linalg.eigvals(A + B @ res.K).real) == pytest.approx([-3, -2, -1],
                                                                           rel=1e-8)
    with pytest.raises(PlacementError, match=r"rank\(B\) = 1"):
        robust_place(A, B, [-1.0, -1.0, -3.0])


def test_not_accepted_is_raised_or_flagged():
    """A single-input chain with a tight cluster of poles: the gain is unique and its
    eigenvalues are so ill-conditioned that 1e-8 is out of reach in double precision."""
    n = 6
    A = np.diag(np.ones(n - 1), 1)
    B = np.zeros((n, 1))
    B[-1, 0] = 1.0
    poles = [-1.0, -1.001, -1.002, -1.003, -1.004, -1.005]
    with pytest.raises(DesignNotAccepted, match=r"poles miss the request by .* relative") \
            as info:
        robust_place(A, B, poles)
    assert not info.value.result.accepted
    res = robust_place(A, B, poles, strict=False)
    assert not res.accepted and "miss" in res.reason
    assert isinstance(info.value, RuntimeError)


def test_result_is_frozen_and_serialisable():
    import dataclasses
    import json

    res = robust_place(A2, B2, [-1 + 1j, -1 - 1j])
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.kappa_F = 1.0
    with pytest.raises(ValueError):
        res.K[0, 0] = 1.0                        # read-only array
    d = json.loads(json.dumps(res.as_dict()))
    assert np.asarray(d["K"]).shape == (1, 2)
    assert d["baselines"]["scipy KNV0"]["K"] is None      # KNV0 refuses complex poles
    assert "Complex poles" in d["baselines"]["scipy KNV0"]["note"]
    assert math.isfinite(d["kappa_F"])


@pytest.mark.parametrize("A, B, poles", [
    (np.diag([1.0, 2.0, 3.0]), np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]), [-1, -1, -2]),
    (np.eye(2), np.ones((2, 3)) + np.eye(2, 3), [-1.0, -1.0]),       # m > n
    (np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0],
               [1.0, 0.0, -1.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0],
                                                  [0.0, 1.0]]),
     [-1 + 1j, -1 - 1j, -1 + 1j, -1 - 1j]),                          # a repeated pair
])
def test_repeated_poles_up_to_rank_b(A, B, poles):
    """A pole repeated up to rank(B) times: a non-defective eigenspace of that dimension.
    (For a repeated pole eig's eigenvector basis is arbitrary, so kappa_F is compared on the
    design's own X, an upper bound of its K's best.)"""
    res = robust_place(A, B, poles)
    assert res.accepted, res.reason
    lam = np.linalg.eigvals(np.asarray(A) + np.asarray(B) @ res.K)
    assert C.match_poles(lam, poles)[1] <= 1e-8
    assert res.kappa_F <= res.baseline("scipy YT").kappa_F * (1 + 1e-12)
    assert np.linalg.cond(res.X) < 1e6          # non-defective: X is invertible
