"""The reproduce pipeline end to end (``make reproduce``'s own code), at the quick size."""

import json

def test_reproduce_writes_every_figure_and_the_headline(tmp_path, model, capsys):
    from hssv_casadi.report import reproduce
    from hssv_casadi.report.markdown_report import SECTIONS
    from hssv_casadi.reproduction.sizes import QUICK

    report = reproduce(tmp_path, model, progress=True, size=QUICK).read_text()
    err = capsys.readouterr().err  # the progress bar names each section as it runs
    for key in ["headline"] + [k for k, _ in SECTIONS]:
        assert f"reproduce: {key}" in err, key
    for n in (2, 3, 4, 10, 11, 12, 13, 14, 15, 16, 17, 18):
        assert list(tmp_path.glob(f"fig{n:02d}_*.png")), n
    # the summary first (verdicts, then the claims), then the headline and the choices
    assert report.index("## Summary") < report.index("### The paper's claims") \
        < report.index("## Headline") < report.index("## Choices made")
    assert "| **ladrc-depth** | works |" in report and "| **pp** | diverges |" in report
    # the interactive report, rendered from summary.json and report_data.npz
    page = (tmp_path / "report.html").read_text()
    assert page.count("Plotly.newPlot") >= 7 and "ladrc-depth_dist_limited" in page
    assert "MPC solve times" not in page              # no MPC in this summary
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["b_study"]["b_paper"]["max_real_part"] > 100.0
    assert summary["headline"]["pp_limited"]["diverged_at_s"] is not None
    assert summary["headline"]["ladrc-depth_dist_limited"]["diverged_at_s"] is None
    # the saturation section: every certificate's simulated starts converged, figures written
    assert list(tmp_path.glob("fig_sat_roa_*.png")) and (tmp_path / "fig_sat_tradeoff.png").exists()
    for d in summary["saturation"]["designs"]:
        assert d["simulation_check"] and all(c["all_converged"]
                                             for c in d["simulation_check"].values())
    assert summary["headline"]["sat-lmi_limited"]["diverged_at_s"] is None
    sos = summary["saturation"]["sos"]
    assert [r["alpha"] for r in sos["rows"]] == [2.0] and sos["rows"][0]["check"]["all_converged"]
    assert sos["rows"][0]["certificate"]["eta"] > sos["rows"][0]["certificate"]["ellipsoid_eta"]
    assert sos["contraction"]["largest_passing_eta"] >= 0.9 and "A quartic certificate" in report
    # the MPC joins the headline (never at a limit) and has its own section
    mpc = summary["headline"]["mpc_dist_limited"]
    assert mpc["diverged_at_s"] is None and mpc["mpc"]["failed_solves"] == 0
    assert all(mpc[u][f"time_at_{k}_limit_s"] == 0.0 for u in ("delta_c", "delta_f")
               for k in ("angle", "rate"))
    # the MPC never asks beyond a limit: its ideal and limited runs are one row
    assert "| mpc | ideal = limited | pulse |" in report and "## Constrained nonlinear MPC" in report
    assert summary["mpc"]["monte_carlo"]["mpc"]["n"] == QUICK.mpc_mc_runs
    assert summary["study_size"] == "quick" and "**Study size: quick.**" in report
    # the worst-case search: its section, and its columns in the headline's robustness table
    assert "## Worst-case search over the +-10 % box" in report
    assert "| worst vehicle found (+-10 % box, docs/falsification.md) | Monte Carlo diverged" \
        in report
    fz = summary["falsification"]
    assert set(fz) == set(QUICK.falsify_designs)
    assert fz["ladrc"]["monte_carlo"]["n"] == QUICK.falsify_mc
    assert fz["ladrc"]["search"]["n_runs"] == QUICK.falsify_budget
    assert "Worst-case search" in page and "falsification-history" in page
