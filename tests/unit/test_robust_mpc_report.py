"""The robust MPC's table in report.html (report/html_report.robust_mpc_html): rendered from
summary["robust_mpc"] alone, a contact cell says when it began and whether the run
diverged, a cell without contact gives the peak |w|; no section without the summary."""

from hssv_casadi.report.html_report import render, robust_mpc_html


def _summary():
    run = {"label": "corner <m+>", "onset": 0.271, "first_contact_s": None,
           "peak_abs_w": 0.185, "diverged_at_s": None}
    hit = dict(run, first_contact_s=0.044, diverged_at_s=0.293)
    return {"robust_mpc": {"onset_lower": 0.27086, "onset_upper": 2.7568,
                           "transom_w_max": {"nominal": 1.4766, "multistage": 0.2438},
                           "runs": {"nominal": [hit], "multistage": [run]},
                           "solve_time_ms": {"nominal": {"p50": 1.2, "p95": 5.6},
                                             "multistage": {"p50": 8.4, "p95": 89.0}}}}


def test_the_robust_mpc_table():
    page = robust_mpc_html(_summary())
    assert "0.2709 to 2.757 m/s" in page
    assert "contact from 0.044 s, diverges at 0.293 s" in page
    assert "none (|w| 0.185 m/s)" in page
    assert "corner &lt;m+&gt;" in page                 # escaped
    assert "multistage p50 8.4 ms, p95 89 ms" in page
    assert robust_mpc_html({}) == ""
    assert "id='robust-mpc'" in render(_summary(), {})
    assert "id='robust-mpc'" not in render({}, {})
