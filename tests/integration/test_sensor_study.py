"""The sensor-suite study of ``make reproduce`` at a tiny size, and its section rendered
(docs/estimation.md §7)."""

from __future__ import annotations

from hssv_casadi.report.sensor_section import FIGURE, section
from hssv_casadi.reproduction.sensor_study import sensor_study


def test_sensor_study_finds_what_each_design_needs(model, tmp_path):
    """Two suites at 1 kHz: depth alone leaves lqr-rate diverging in the nonlinear run (its
    filter's w sigma, 1.1 m/s, about the planing margin), depth + pitch + gyro suffices."""
    st = sensor_study(model, designs=("lqr-rate",), suites=("depth", "depth+pitch+q"),
                      rates=(1000.0,), levels=(1.0,), cert_cases=())
    lin_d = st.linear[("lqr-rate", "depth", 1000.0, 1.0)]
    lin_f = st.linear[("lqr-rate", "depth+pitch+q", 1000.0, 1.0)]
    assert lin_d["sigma_w_m_s"] > 5 * lin_f["sigma_w_m_s"]
    assert st.needs["lqr-rate"] == ("depth+pitch+q", 1000.0)
    run = st.runs[("lqr-rate", "depth+pitch+q", 1000.0)]
    assert run["planing_time_s"] == 0.0 and abs(run["final_depth_error_m"]) < 0.05
    md, summary = section(st, tmp_path)
    assert (tmp_path / FIGURE).is_file()
    assert "depth+pitch+q at 1000 Hz" in md
    assert summary["needs"]["lqr-rate"] == ["depth+pitch+q", 1000.0]


def test_the_figure_draws_a_design_unstable_everywhere(model, tmp_path):
    """paper-k's sampled loop is unstable at every cell: its panel says so (no log axis of
    nothing)."""
    st = sensor_study(model, designs=("paper-k",), suites=("depth",), rates=(1000.0,),
                      levels=(1.0,), run_cases=(), cert_cases=())
    assert not st.linear[("paper-k", "depth", 1000.0, 1.0)]["stable"]
    assert st.needs["paper-k"] is None
    md, _ = section(st, tmp_path)
    assert "no suite of the grid" in md and (tmp_path / FIGURE).is_file()
