"""The headline table shows where the servo limits change something."""

from hssv_casadi.report.markdown_report import merged_actuator_rows


def test_identical_ideal_and_limited_runs_are_one_row():
    rows = [("lqr-rate", "ideal", "-", "2.57 / 7.8 | 3.2 |"),
            ("lqr-rate", "limited", "-", "2.57 / 7.8 | 3.2 |"),
            ("pp", "ideal", "-", "2.34 / 7.28 | 2.8 |"),
            ("pp", "limited", "-", "20 / 20 | - |"),
            ("pp", "ideal", "pulse", "3.87 / 11.7 | 2.8 |")]
    out = merged_actuator_rows(rows)
    assert out == ["| lqr-rate | ideal = limited | - | 2.57 / 7.8 | 3.2 |",
                   "| pp | ideal | - | 2.34 / 7.28 | 2.8 |",
                   "| pp | limited | - | 20 / 20 | - |",
                   "| pp | ideal | pulse | 3.87 / 11.7 | 2.8 |"]
