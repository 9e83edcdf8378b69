"""Hull-of-ellipsoids certificates with both servo limits (docs/saturation.md §7): the textbook
region, the gauge, the numpy re-check, the targets at alpha = 2 with the linear-loop reading,
the simulation check (which must pass, and fail on an inflated certificate), the refusals."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from hssv_casadi.control import controllers
from hssv_casadi.analysis.saturation import saturation_lmi as sat
from hssv_casadi.analysis.saturation import saturation_hull as sh
from hssv_casadi.cli import main
from hssv_casadi.base.errors import (CertificateBug, LmiSolverFailure, NotStabilising,
                                     ParameterError)
from hssv_casadi.studies import saturation_checks as chk
from test_saturation import scalar_loop

TARGETS = {"z": 3.0, "w": 1.5, "theta": math.radians(5.0)}


@pytest.mark.parametrize("a,b,k", [(1.0, 1.0, -3.0), (2.0, 1.0, -10.0)])
def test_scalar_textbook_region(a, b, k):
    # one state: the hull of one interval is the interval; the exact region is |x| < b/a and
    # the generalized sector condition is lossless there, so the hull's intercept approaches
    # b/a from below (strictness margin 1e-7 and solver tolerance 1e-8: 1e-5 allowed)
    c = sh.certify_hull(scalar_loop(a, b, k), directions={"z": b / a}, lams=(0.0,))
    r = c.intercepts()["z"]
    assert b / a * (1 - 1e-5) <= r <= b / a
    assert c.eta == pytest.approx(r / (b / a), rel=1e-9)


@pytest.fixture(scope="module")
def relaxed():
    # the linear loop's poles left of -2 1/s, the region certified at 0.25 1/s
    return sh.synthesize_hull(alpha=2.0, alpha_region=0.25, factors=(1.0 / 3.0,), lams=(10.0,))


def test_hull_meets_targets_with_linear_decay_floor(relaxed):
    c = relaxed.certificate
    ic = c.intercepts()
    assert c.eta >= 1.0
    for k, v in TARGETS.items():
        assert ic[k] >= v
    assert relaxed.linear["max_real_pole"] < -2.0 and relaxed.linear["certified"]
    # every solve was re-checked in numpy: each H_j negative definite
    assert max(c.residuals["decrease_max_eig_scaled"]) < 0
    # the hull is at least as large as each of its ellipsoids along every axis
    for e in c.ellipsoid_intercepts():
        for s in c.state_names:
            assert ic[s] >= e[s] * (1 - 1e-6)


def test_gauge(relaxed):
    c = relaxed.certificate
    rng = np.random.default_rng(1)
    # points of each ellipsoid and their convex combinations are inside the hull
    pts = []
    for P in c.P:
        u = rng.standard_normal((4, c.n))
        u /= np.sqrt(np.einsum("ij,jk,ik->i", u, P, u))[:, None]
        pts.append(u)
    combo = 0.3 * pts[0] + 0.7 * pts[1]
    g = c.gauge(c.x_eq + np.vstack(pts + [combo]))
    assert np.all(g <= 1 + 1e-6)
    # homogeneous of degree one, and a single ellipsoid's gauge is its quadratic norm
    x = c.x_eq + rng.standard_normal(c.n) * 0.1
    assert c.gauge(c.x_eq + 2 * (x - c.x_eq))[0] == pytest.approx(2 * c.gauge(x)[0], rel=1e-6)
    one = dataclasses.replace(c, P=c.P[:1], axis_intercepts={})
    d = x - c.x_eq
    assert one.gauge(x)[0] == pytest.approx(math.sqrt(d @ c.P[0] @ d), rel=1e-6)
    # samples on 0.99 x the boundary have gauge 0.99
    b = c.sample(5, rng, boundary=True, scale=0.99)
    assert np.allclose(c.gauge(b), 0.99, rtol=1e-6)


def test_strict_hull_at_least_the_quadratic_box():
    loop = sat.saturated_loop(controllers.saturation_lmi().params(), name="sat-lmi")
    q = sat.certify(loop, objective="box", alpha=2.0)
    ratio = min(q.intercepts()[k] / v for k, v in TARGETS.items())
    h = sh.certify_hull(loop, alpha=2.0, lams=(1.0,))
    assert h.eta >= ratio * (1 - 1e-6)


def test_numpy_check_refuses_a_tampered_solution():
    loop = sat.saturated_loop(controllers.saturation_lmi().params(), name="sat-lmi")
    vecs = sat.direction_vectors(loop, None)[1]
    sol, *_ = sh._solve(loop, 2.0, 1.0, vecs, loop.w_onset_margin, sat.LMI_MARGIN, None)
    res = sh.check_hull(loop, *sol, 2.0, 1.0, loop.w_onset_margin)
    assert max(res["decrease_max_eig_scaled"]) < 0
    W, Y1, Y2, s1, s2 = sol
    bad = [W[0] * 4.0] + list(W[1:])          # one ellipsoid inflated, its multipliers not
    with pytest.raises(LmiSolverFailure):
        sh.check_hull(loop, bad, Y1, Y2, s1, s2, 2.0, 1.0, loop.w_onset_margin)


def test_simulation_check_passes_and_catches_an_inflated_hull(relaxed):
    c, loop = relaxed.certificate, relaxed.result.loop
    chk.check(c, loop, n_inside=20, n_boundary=20).require()
    big = dataclasses.replace(c, P=c.P / 16.0, axis_intercepts={})   # 4 x every half-width
    with pytest.raises(CertificateBug):
        chk.check(big, loop, n_inside=0, n_boundary=40).require()


def test_refusals():
    loop = sat.saturated_loop(controllers.saturation_lmi().params(), name="sat-lmi")
    with pytest.raises(ParameterError, match="directions"):
        sh.certify_hull(loop, directions={"depth": 3.0})
    with pytest.raises(ParameterError, match="directions"):
        sh.certify_hull(loop, directions={"z": -1.0})
    # one check of the directions for the hull and the ellipsoid: none, or a bool, refused
    for certify in (sh.certify_hull, lambda lp, **kw: sat.certify(lp, objective="axes", **kw)):
        with pytest.raises(ParameterError, match="directions"):
            certify(loop, directions={})
        with pytest.raises(ParameterError, match="directions"):
            certify(loop, directions={"z": True})
    with pytest.raises(ParameterError, match="alpha"):
        sh.certify_hull(loop, alpha=-1.0)
    with pytest.raises(ParameterError, match="lams"):
        sh.certify_hull(loop, lams=())
    with pytest.raises(ParameterError, match="lams"):
        sh.certify_hull(loop, lams=(-1.0,))
    with pytest.raises(NotStabilising):
        sh.certify_hull(loop, alpha=50.0)
    with pytest.raises(ParameterError, match="factors"):
        sh.synthesize_hull(factors=(0.0,))


def test_cli_hull_design(tmp_path, capsys):
    out = tmp_path / "K.json"
    rc = main(["design", "--saturation", "--certificate", "hull", "--region-decay", "0.25",
               "--check-samples", "4", "--out", str(out), "--json"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["certificate"]["eta"] >= 1.0
    assert data["simulation_check"]["all_converged"]
    assert data["design"]["linear_decay"]["max_real_pole"] < -2.0
    assert json.loads(capsys.readouterr().out)["K"] == data["K"]
    rc = main(["design", "--saturation", "--certificate", "hull", "--planing", "sector"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--certificate" in err[0]


def test_cli_roa_limits_hull(capsys):
    rc = main(["roa", "--limits", "--controller", "lqr-rate", "--hull", "--samples", "4",
               "--grid", "0", "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)["designs"][0]
    h = d["certificates"]["hull"]
    assert h["eta"] > 0 and h["intercepts"]["z"] > 0
    assert d["simulation_check"]["hull"]["all_converged"]
    assert main(["roa", "--hull"]) == 2
    assert "--hull" in capsys.readouterr().err
