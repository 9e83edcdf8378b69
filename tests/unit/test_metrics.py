"""The final depth error is measured against the depth the loop regulates to (docs/model.md
§9): the LADRC's depth reference, the state feedback's set point, the profile's depth; NaN
where the loop sets no depth. The batch engine reports the same numbers as the single run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import hssv_casadi as hc
from hssv_casadi.control import controllers
from hssv_casadi.runtime.metrics import depth_setpoint
from hssv_casadi.model.params import Reference
from hssv_casadi.model.profiles import Profile
from hssv_casadi.runtime.batch import load_batch
from hssv_casadi.scenarios.paper_runs import STEP_REFERENCE
from hssv_casadi.control.scheduling import schedule_table, trim_x0


def test_ladrc_depth_step_error_is_against_its_reference():
    # Figure 11's 5 cm step of the depth LADRC (Y = z): a run that tracks the step ends near
    # 5 cm, which is its set point, not an error of 5 cm
    p = dataclasses.replace(controllers.by_name("ladrc").params(), reference=STEP_REFERENCE)
    res = hc.simulate(p, x0=(0.0, 0.0, 0.0, 0.0), t_final=4.0)
    s = res.summary
    assert s["final_depth_setpoint_m"] == 0.05
    assert s["final_depth_m"] == pytest.approx(0.05, abs=3e-3)
    assert s["final_depth_error_m"] == s["final_depth_m"] - 0.05
    assert abs(s["final_depth_error_m"]) < 3e-3
    # the batch engine says the same, to the last bit
    b = load_batch().run(p, np.zeros((1, len(res.state_names))), t_final=4.0)
    for k in ("final_depth_m", "final_depth_setpoint_m", "final_depth_error_m"):
        assert b.summary(0)[k] == s[k]
        assert b.columns()[k][0] == s[k]


def test_profile_depth_is_the_setpoint():
    table = schedule_table("lqr-rate", Profile(speed="0:50,5:100", depth="0:0,5:1"),
                           schedule="grid")
    res = hc.simulate(table.params[0], x0=trim_x0(table), t_final=6.0, profile=table)
    s = res.summary
    assert s["final_depth_setpoint_m"] == pytest.approx(1.0, abs=1e-12)
    assert abs(s["final_depth_error_m"]) < 1e-2
    # halfway along the depth ramp, the set point is the ramp's
    assert depth_setpoint(table.params[0].to_vector(), 2.5,
                          (table.times, table.vectors())) == pytest.approx(0.5, abs=1e-12)


def test_no_depth_setpoint_is_nan():
    # a LADRC on another output than the depth alone, with a reference step: the depth the
    # loop ends at is not set by anything, so there is no depth error to report
    p = controllers.by_name("ladrc").params()
    cy = list(p.ladrc.output_row)
    cy[1] = 0.5
    p = dataclasses.replace(p, ladrc=dataclasses.replace(p.ladrc, output_row=tuple(cy)),
                            reference=Reference(step=0.01, step_time=0.5))
    assert math.isnan(depth_setpoint(p.to_vector(), 1.0))
    # without a reference it regulates everything to zero
    p0 = dataclasses.replace(p, reference=Reference())
    assert depth_setpoint(p0.to_vector(), 1.0) == 0.0
    # a state feedback about a set point
    q = dataclasses.replace(controllers.by_name("lqr-rate").params(),
                            x_ref=(0.3, 0, 0, 0, 0, 0))
    assert depth_setpoint(q.to_vector(), 1.0) == 0.3
