"""Saturation certificates (docs/saturation.md): a textbook case with a closed-form region,
the exactness of the loop's decomposition, the numpy re-check, the simulation check on a small
sample, the synthesis against the prototype, and the refusals."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.analysis.saturation import saturation_lmi as sat
from hssv_casadi.analysis.saturation import saturation_synthesis as syn
from hssv_casadi.analysis.linear.trim import trim
from hssv_casadi.cli import main
from hssv_casadi.studies import saturation_checks as chk
from hssv_casadi.base.errors import (CertificateBug, LmiInfeasible, LmiSolverFailure,
                                     NotStabilising, ParameterError)


def scalar_loop(a, b, k, u0=1.0):
    """x' = a x + b sat(k x) in the form of SaturatedLoop: the 'servo angle' is x itself
    (E = 1), omega = b, A = a + b k, B1 = -b; no planing; a rate limit never reached."""
    f = lambda *v: np.array(v, float)  # noqa: E731
    return sat.SaturatedLoop(
        state_names=("z",), x_eq=f(0.0), A=np.array([[a + b * k]]), Kv=np.array([[k]]),
        B_cmd=np.array([[b]]), E=np.array([[1.0]]), omega=f(b), u0=f(u0), angle_lo=f(-u0),
        angle_hi=f(u0), rate_max=f(1e3), B_planing=f(0.0), C=f(0.0), w_eq=0.0,
        w_onset_margin=1.0, params=hc.Params(), trim_u=f(0.0), name="scalar")


@pytest.mark.parametrize("a,b,k", [(1.0, 1.0, -3.0), (0.5, 2.0, -1.0), (2.0, 1.0, -10.0)])
def test_scalar_textbook_region(a, b, k):
    # x' = a x + b sat(kx), a > 0, bk < -a: the equilibria x = +-b/a bound the exact region
    # of attraction |x| < b/a. The generalized sector condition is lossless for one state, so
    # the certified intercept approaches b/a from below; the LMI's strictness margin
    # (LMI_MARGIN = 1e-7 on W and the decrease matrix) costs a relative O(1e-7), the solver's
    # tolerance (1e-8) less: 1e-5 is two orders above both.
    loop = scalar_loop(a, b, k)
    c = sat.certify(loop, objective="logdet")
    r = c.intercepts()["z"]
    exact = b / a
    assert r <= exact
    assert r >= exact * (1 - 1e-5)
    # the rate "limit" (1e3) is never used: its inclusion is slack
    assert max(c.residuals["rate_inclusion_use"]) < 1.0


@pytest.fixture(scope="module")
def loops():
    out = {}
    for name in ("pp-slow", "lqr-rate", "ladrc"):
        c = controllers.by_name(name)
        out[name] = sat.saturated_loop(c.params(), name=c.name)
    return out


def test_decomposition_is_exact(loops):
    # dx' = A dx + B1 phi1 + B2 phi2 + B3 psi against the symbolic closed loop with both limits,
    # at random states deep into both saturations and into planing (|w| up to ~6 m/s)
    rng = np.random.default_rng(3)
    for loop in loops.values():
        sc = np.array([3, 3, 5, 0.3, 0.4, 0.4, 3, 3, 30])[:loop.n]
        dx = rng.standard_normal((40, loop.n)) * sc
        assert loop.decomposition_residual(dx) < 1e-12
        v = dx @ loop.Kv.T
        assert np.any(v > loop.angle_hi) and np.any(np.abs(dx[:, 1]) > 1.7)


def test_trim_and_asymmetric_margin(loops):
    loop = loops["lqr-rate"]
    t = trim(hc.Params())
    assert np.allclose(loop.trim_u, t.u)
    dmax = hc.Actuators().delta_max
    assert np.allclose(loop.u0, dmax - np.abs(t.u), rtol=0, atol=1e-12)
    assert np.allclose(loop.params.delta_ff, t.u)
    assert np.allclose(loop.x_eq[4:6], t.u, atol=1e-12)


def test_numpy_check_rejects_a_wrong_certificate(loops):
    loop = loops["lqr-rate"]
    c = sat.certify(loop, objective="logdet")
    assert c.residuals["decrease_max_eig_scaled"] < 0
    # the same multipliers with a decay rate the loop does not have: the check must refuse
    with pytest.raises(LmiSolverFailure, match="not negative definite"):
        sat.check_certificate(loop, c.P, c.Kv, c.G1, c.G2, c.T1, c.T2, c.tau, c.beta,
                              c.y_max, 50.0)


def test_simulation_check_small_sample(loops):
    loop = loops["lqr-rate"]
    c = sat.certify(loop, objective="logdet")
    ck = chk.check(c, loop, n_inside=32, n_boundary=32, seed=1)
    assert ck.counts()["inside"]["converged"] == 32
    assert ck.counts()["boundary"]["converged"] == 32
    ck.require()
    # an ellipsoid 8x larger than certified is not a region of attraction: the check sees it
    big = dataclasses.replace(c, P=c.P / 64.0)
    bad = chk.check(big, loop, n_inside=0, n_boundary=32, seed=1)
    assert not bad.passed
    with pytest.raises(CertificateBug):
        bad.require()


def test_ladrc_certificate_and_sector(loops):
    loop = loops["ladrc"]
    c = sat.certify(loop, objective="axes")
    assert len(c.state_names) == 9 and c.residuals["decrease_max_eig_scaled"] < 0
    # the planing sector reaches beyond the onset in w (here for lqr-rate, logdet)
    s = sat.certify(loops["lqr-rate"], planing="sector", y_max=1.8, objective="logdet")
    assert s.beta > 0 and s.y_max == 1.8


def test_synthesis_beats_prototype():
    # the prototype (docs/saturation.md): 2.1 m, 1.18 m/s, 3.3 deg at alpha = 2 (strict)
    r = syn.synthesize(alpha=2.0, objective="box")
    ic = r.certificate.intercepts()
    assert ic["z"] > 2.1 and ic["w"] > 1.18 and math.degrees(ic["theta"]) > 3.3
    assert np.max(r.loop.poles.real) < -2.0
    assert r.certificate.residuals["decrease_max_eig_scaled"] < 0


def test_refusals(loops):
    with pytest.raises(NotStabilising, match="does not stabilise"):
        sat.certify(sat.saturated_loop(hc.Params(K=np.zeros((2, 4)))))
    loop = loops["pp-slow"]
    with pytest.raises(NotStabilising):
        sat.certify(loop, alpha=6.0)       # slowest pole -5 1/s
    with pytest.raises(ParameterError, match="objective"):
        sat.certify(loop, objective="volume")
    with pytest.raises(ParameterError, match="alpha"):
        sat.certify(loop, alpha=-1.0)
    with pytest.raises(ParameterError, match="directions"):
        sat.certify(loop, objective="axes", directions={"depth": 1.0})
    with pytest.raises(ParameterError, match="planing"):
        sat.certify(loop, planing="none")
    with pytest.raises(ParameterError, match="y_max"):
        sat.certify(loop, planing="slab", y_max=3.0)   # beyond the onset: not a slab
    with pytest.raises(LmiInfeasible, match="circle criterion"):
        sat.certify(loop, planing="sector", y_max=3.0)   # beta = 643 N s/m: too much planing
    with pytest.raises(ParameterError, match="pole_radius"):
        syn.synthesize(alpha=2.0, pole_radius=1.0)
    with pytest.raises(ParameterError, match="trim"):
        sat.saturated_loop(hc.Params(actuators=hc.Actuators(delta_max=math.radians(3.0))))


def test_cli_design_roa_simulate_roundtrip(tmp_path, capsys):
    k = tmp_path / "K.json"
    assert main(["design", "--saturation", "--decay", "2", "--check-samples", "8",
                 "--out", str(k), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d) >= {"K", "delta_ff", "x_ref", "certificate", "simulation_check"}
    assert d["simulation_check"]["all_converged"]
    assert d["certificate"]["residuals"]["decrease_max_eig_scaled"] < 0
    # the gain file is a law about the trim: simulate flies it with its feed-forward
    assert main(["simulate", "--gain-file", str(k), "--z0", "1.0", "--t-final", "4",
                 "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["diverged_at_s"] is None and abs(s["final_depth_error_m"]) < 1e-2
    assert main(["roa", "--limits", "--gain-file", str(k), "--samples", "8", "--grid", "0",
                 "--planing", "slab", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    c = r["designs"][0]
    assert c["simulation_check"]["slab"]["all_converged"]
    assert c["law"]["delta_ff"] == pytest.approx(d["delta_ff"])
    # refusals: one line, exit 2
    assert main(["roa", "--limits", "--controller", "nope"]) == 2
    assert "--controller" in capsys.readouterr().err
    assert main(["roa", "--objective", "box"]) == 2


def test_anti_windup_synthesis_certified_and_checked(loops):
    p = controllers.by_name("ladrc").params()
    r = syn.synthesize_anti_windup(p, objective="box")
    # bounded by |b| (docs/saturation.md §6), and at least as large a certified box
    assert np.max(np.abs(r.aw)) <= abs(p.ladrc.b) * (1 + 1e-6)
    assert r.with_aw.objective_value >= r.without.objective_value
    # the compiled loop with the anti-windup is exactly the LMI's model
    rng = np.random.default_rng(5)
    dx = rng.standard_normal((30, r.loop.n)) * np.array([3, 3, 5, 0.3, 0.4, 0.4, 3, 3, 30])
    assert r.loop.decomposition_residual(dx) < 1e-12
    assert np.any(r.loop.B1 != loops["ladrc"].B1)
    ck = chk.check(r.with_aw, r.loop, n_inside=32, n_boundary=32, seed=2)
    ck.require("the anti-windup certificate")


def test_anti_windup_refusals():
    with pytest.raises(ParameterError, match="anti_windup"):
        hc.Params(anti_windup=((1.0, 2.0), (3.0, 4.0)))
    with pytest.raises(ParameterError, match="anti_windup"):
        sat.saturated_loop(hc.Params(K=controllers.by_name("lqr-rate").K,
                                     anti_windup=((1.0,) * 4, (0.0,) * 4)))
    with pytest.raises(ParameterError, match="LADRC"):
        syn.synthesize_anti_windup(controllers.by_name("lqr-rate").params())


def test_gain_file_operating_point(tmp_path, capsys):
    # a law written by hssv design records its operating point; analysed at another speed its
    # trim feed-forward is refused with both operating points named, and the JSON of an
    # analysis at the design point records the point it was made about
    # (designed for 15 deg, 400 deg/s: the file records those limits and roa --limits
    # certifies the law with them; tests/integration/test_cli_servo_options.py flies them)
    k = tmp_path / "K.json"
    assert main(["design", "--saturation", "--check-samples", "0", "--out", str(k),
                 "--delta-max-deg", "15", "--rate-max-deg-s", "400"]) == 0
    capsys.readouterr()
    assert json.loads(k.read_text())["limits"] == pytest.approx(
        {"delta_max_deg": 15.0, "rate_max_deg_s": 400.0, "servo_omega_rad_s": 300.0})
    assert main(["roa", "--limits", "--gain-file", str(k), "--speed", "60", "--samples", "0",
                 "--grid", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "designed at V = 75 m/s" in err[0] and "V = 60 m/s" in err[0]
    assert main(["roa", "--limits", "--gain-file", str(k), "--samples", "0", "--grid", "0",
                 "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["limits"]["delta_max_deg"] == pytest.approx(15.0)
    op = data["operating_point"]
    assert op["V_m_s"] == 75.0 and op["trim_deflections_deg"][1] == pytest.approx(5.691, abs=1e-3)
