"""`hssv design`, the robustness study, the operating-point sweep and the report section."""

import json

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.analysis.design import robustness as R
from hssv_casadi.analysis.linear.linearize import plant_jacobians
from hssv_casadi.analysis.design.placement import place_scipy, robust_place
from hssv_casadi.base.paper import PAPER_POLES
from hssv_casadi.cli import main


def test_design_json_feeds_simulate(tmp_path, capsys):
    f = tmp_path / "K.json"
    assert main(["design", "--poles", "-5", "-15", "-58", "-178", "--json",
                 "--out", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert json.loads(f.read_text()) == out
    A, B = plant_jacobians(hc.Params())
    np.testing.assert_allclose(out["K"], robust_place(A, B, PAPER_POLES).K, rtol=1e-12)
    assert out["accepted"] is True
    b = out["baselines"]
    assert out["kappa_F"] <= min(b["scipy YT"]["kappa_F"], b["scipy KNV0"]["kappa_F"],
                                 b["control.place"]["kappa_F"])
    poles = sorted(re for re, im in out["achieved_poles"])
    assert poles == pytest.approx(sorted(PAPER_POLES), rel=1e-8)
    assert out["trim"]["within_limits"] is True
    assert main(["simulate", "--gain-file", str(f), "--actuators", "ideal", "--t-final",
                 "0.2", "--json"]) == 0
    sim = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(np.asarray(sim["K"])[:, :4], out["K"], rtol=1e-15)


def test_design_method_yt_and_complex_poles(capsys):
    assert main(["design", "--method", "YT", "--speed", "90", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    A, B = plant_jacobians(hc.Params(vehicle=hc.Vehicle(V=90.0)))
    np.testing.assert_allclose(out["K"], place_scipy(A, B, PAPER_POLES, "YT")[0], rtol=1e-12)
    assert out["method"] == "YT" and out["vehicle"]["V"] == 90.0
    assert main(["design", "--poles", "-5", "-15", " -20+10j", " -20-10j"]) == 0
    text = capsys.readouterr().out
    assert "Complex poles are not supported by KNV0" in text and "accepted: True" in text


@pytest.mark.parametrize("argv, match", [
    (["design", "--poles", "-5", "-15", " -20+10j"], r"poles = .*n = 4 poles"),
    (["design", "--poles", "-5", "-15", " -20+10j", " -21-10j"], r"closed under complex"),
    (["design", "--sigma", "0.05"], r"Vehicle\.sigma = 0\.05"),
    (["design", "--method", "KNV0", "--poles", "-5", "-15", " -2+1j", " -2-1j"],
     r"--method = 'KNV0'"),
])
def test_design_bad_input(argv, match, capsys):
    assert main(argv) == 2
    assert __import__("re").search(match, capsys.readouterr().err)


def test_batch_jacobians_equal_single_ones():
    samples, vehicles = R.sample_parameters(6, seed=3)
    A, B = R._jacobians_batch(vehicles)
    for i, v in enumerate(vehicles):
        Ai, Bi = plant_jacobians(hc.Params(vehicle=v))
        np.testing.assert_array_equal(A[i], Ai)
        np.testing.assert_array_equal(B[i], Bi)


def test_samples_are_seeded_and_within_the_band():
    s1, _ = R.sample_parameters(100, rel=0.1, seed=5)
    s2, _ = R.sample_parameters(100, rel=0.1, seed=5)
    s3, _ = R.sample_parameters(100, rel=0.1, seed=6)
    np.testing.assert_array_equal(s1.factors, s2.factors)
    assert not np.array_equal(s1.factors, s3.factors)
    assert s1.factors.min() >= 0.9 and s1.factors.max() <= 1.1
    assert s1.parameters == ("m", "L", "n", "Rn", "R", "Cx0", "rho")
    with pytest.raises(hc.ParameterError, match=r"parameters = \('mass',\)"):
        R.sample_parameters(10, parameters=("mass",))
    with pytest.raises(hc.ParameterError, match=r"rel = 1\.5"):
        R.sample_parameters(10, rel=1.5)


def test_perturbation_study_bauer_fike_and_stability():
    A, B = plant_jacobians(hc.Params())
    res = robust_place(A, B, PAPER_POLES)
    study = R.perturbation_study({"robust": res.K, "YT": res.baseline("scipy YT").K},
                                 n_samples=300, seed=1)
    for r in study.values():
        assert r.n_valid >= 290
        assert r.bauer_fike_holds == 1.0       # a theorem: any failure is a bug
        assert np.all(r.shift <= r.bound_2 * (1 + 1e-9))
        assert np.all(r.bound_2 <= r.bound_F)  # kappa_2 <= kappa_F
        assert r.fraction_stable == 1.0        # measured: every +-10 % sample stays stable
        assert r.kappa_2 <= 60
    # the same samples for both gains, and a perturbation that is zero gives zero shift
    assert study["robust"].samples is study["YT"].samples
    zero = R.perturbation_study({"robust": res.K}, n_samples=5, rel=1e-12)
    assert zero["robust"].shift.max() < 1e-6


def test_stability_margins():
    A = np.array([[-1.0, 0.0], [0.0, -3.0]])
    r, w = R.stability_radius(A)
    assert r == pytest.approx(1.0, rel=1e-9) and w == pytest.approx(0.0, abs=1e-9)
    lo, hi = R.gain_margins(np.zeros((1, 1)), np.ones((1, 1)), -np.ones((1, 1)))
    assert lo == 0.0 and hi == float("inf")
    # x' = a x + k b K x with a = 1: stable iff k > 1/2 for K = -2
    lo, hi = R.gain_margins(np.ones((1, 1)), np.ones((1, 1)), -2 * np.ones((1, 1)))
    assert lo == pytest.approx(0.5, rel=1e-9) and hi == float("inf")


def test_operating_point_sweep_reports_failures():
    sw = R.operating_point_sweep(speeds=(50.0, 100.0), sigmas=(0.03, 0.04),
                                 n_random_starts=1)
    assert len(sw.designs) == 2 and len(sw.failures) == 2
    assert all("K2 radicand" in msg for _, _, msg in sw.failures)
    for d in sw.designs:
        assert d.accepted and d.kappa_F <= d.kappa_F_yt
        assert d.max_real == pytest.approx(-5.0, rel=1e-8)
        assert 0 < d.bauer_fike_radius <= d.stability_radius
    rows = sw.rows()
    assert rows[0]["trim_delta_f_deg"] > rows[1]["trim_delta_f_deg"]   # slower: more fin


def test_design_section(tmp_path, model):
    from hssv_casadi.report.design_section import render
    from hssv_casadi.reproduction.design_study import design_study

    md, summary = render(design_study(model, n_samples=200), tmp_path)
    for name in ("design_robustness.png", "design_sweep.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert not list(tmp_path.glob("*.tmp"))
    assert "| robust (this) |" in md and "paper Eq. 32" in md
    assert summary["robust"]["accepted"] is True
    assert summary["paper_K"]["consistent"]["max_real"] > 0
    assert summary["robustness"]["robust"]["bauer_fike_holds"] == 1.0
    assert set(summary["scenarios"]) == {"robust_ideal", "robust_limited", "YT_ideal",
                                         "YT_limited"}
    json.dumps(summary)          # JSON-ready (NaN/inf become null via io.jsonable on write)
