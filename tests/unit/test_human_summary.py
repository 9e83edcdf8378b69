"""``hssv simulate``'s lines for people (jobs.simulate_job.human_summary): the verdict, the
servos against their limits, the planing, from the run's summary."""

import math

from hssv_casadi.jobs.simulate_job import human_summary

BASE = {"controller": "pp", "vehicle": {"V": 75.0, "sigma": 0.03}, "actuator_mode": "limited",
        "delta_max_deg": 15.0, "rate_max_deg_s": 400.0, "t_final_s": 2.0, "dt_s": 1e-4,
        "diverged_at_s": None, "settling_time_s": 0.5, "final_depth_error_m": 0.01,
        "final_depth_setpoint_m": 0.0, "time_in_planing_s": 0.0, "peak_planing_force_N": 0.0,
        "peak_abs_w_m_s": 0.2,
        "delta_c": {"peak_deg": 15.0, "peak_rate_deg_s": 400.0, "time_at_angle_limit_s": 0.1,
                    "time_at_rate_limit_s": 0.05},
        "delta_f": {"peak_deg": 3.0, "peak_rate_deg_s": 50.0, "time_at_angle_limit_s": 0.0,
                    "time_at_rate_limit_s": 0.0}}


def test_a_bounded_run_says_its_limits_peaks_and_settling():
    text = human_summary(BASE)
    assert "limits 15 deg and 400 deg/s" in text and "settled (2 %) at 0.5 s" in text
    assert "cavitator: peak 15 deg, peak rate 400 deg/s; at the angle limit 0.1 s" in text
    assert "planing: no contact" in text


def test_a_diverged_run_says_so_and_when():
    text = human_summary({**BASE, "diverged_at_s": 0.2888, "time_in_planing_s": 0.2,
                          "peak_planing_force_N": 3e5, "peak_abs_w_m_s": 997.0})
    assert "verdict: DIVERGED at t = 0.2888 s" in text and "0.2 s in contact" in text


def test_a_run_not_settled_and_ideal_servos_say_so():
    text = human_summary({**BASE, "settling_time_s": math.nan, "actuator_mode": "ideal"})
    assert "not settled by the end of the run" in text and "no limits flown" in text
